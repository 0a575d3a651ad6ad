"""Stages 1 and 2 as one task per subject: ingest it, then reconstruct it, in the same worker.

Every executor (in-process, a process pool, Dask) runs :func:`run_subject` on the same
:class:`SubjectWork` items, so the results do not depend on which ran them. A task carries what the
stages still to compute need: ingest only (``mocapik run --until ingest``), both, or
reconstruction only, reading the subject's cleaned trials from the cached ingest folder.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.process import BaseProcess
from pathlib import Path

import numpy as np
import pandas as pd

from mocapik.anthropometry import Anthropometry
from mocapik.ingest.load import (
    IngestManifest,
    SubjectIngest,
    SubjectTask,
    clean_subject,
    manifest,
    read_subject_trials,
    store_subject,
    subject_tasks,
    trials_progress,
)
from mocapik.ingest.problems import Problem
from mocapik.measured import MeasuredFile, MeasuredTrials, measured_trials, save_measured
from mocapik.pipeline.config import StageParams
from mocapik.pipeline.record import TaskMap
from mocapik.reconstruct.params import ReconstructParams
from mocapik.reconstruct.quality import assess
from mocapik.reconstruct.solve import reconstruct

Progress = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class ReconstructInputs:
    """What reconstructing one subject needs besides its trials.

    Attributes:
        birds: bird number -> segment (dataset.toml [birds]).
        sampling_hz: the uniform sample rate [Hz].
        params: the reconstruct stage's parameters.
        anthropometry: the subject's segment lengths; None to take them from its ingest.
    """

    birds: dict[int, str]
    sampling_hz: float
    params: ReconstructParams
    anthropometry: Anthropometry | None = None


@dataclass(frozen=True, eq=False)
class SubjectWork:
    """One subject's task.

    Attributes:
        subject_id: its id.
        trials_path: its cleaned trials in the ingest folder (written there by ``ingest``).
        ingest: its ingest task; None when ingest is cached (the trials are read back).
        reconstruct: None when reconstruction is not asked for.
        measured_path: where to write its measured trials' arrays (None: hand them back).
    """

    subject_id: str
    trials_path: Path
    ingest: SubjectTask | None
    reconstruct: ReconstructInputs | None
    measured_path: Path | None = None


@dataclass(frozen=True, eq=False)
class SubjectOutcome:
    """What a task hands back: its ingest (if it ran) and its measured trials (if asked).

    Attributes:
        ingest: the subject's ingest, if it ran here.
        measured: the trials that passed the reconstruction's quality gate (None: none did,
            or reconstruction was not asked for).
        problems: the trials the quality gate set aside, and why.
        joint_limits: per reconstructed trial and joint, the shares of samples at a limit.
        stored: the measured trials written to the task's ``measured_path`` (``measured`` is
            None then): the parent reads them into the whole study's one at a time.
    """

    ingest: SubjectIngest | None
    measured: MeasuredTrials | None
    problems: list[Problem] = field(default_factory=list)
    joint_limits: pd.DataFrame | None = None
    stored: MeasuredFile | None = None


def run_subject(work: SubjectWork) -> SubjectOutcome:
    """Ingest and / or reconstruct one subject (runs in a worker)."""
    part, trials = None, None
    if work.ingest is not None:
        cleaned = clean_subject(work.ingest)
        part, trials = store_subject(cleaned, work.ingest.path), cleaned.trials
    if work.reconstruct is None:
        return SubjectOutcome(part, None)
    anthropometry = part.anthropometry if part is not None else work.reconstruct.anthropometry
    if anthropometry is None:  # every trial of the subject was set aside
        return SubjectOutcome(part, None)
    r = work.reconstruct
    if trials is None:  # ingest was cached
        trials = read_subject_trials(work.trials_path)
    rec = reconstruct(trials, {work.subject_id: anthropometry}, r.birds, r.params)
    limits = np.deg2rad(np.asarray(r.params.limits_deg, dtype=np.float64))
    keep, problems, table = assess(trials, rec, limits, r.params.max_residual_mm)
    if not keep.any():
        return SubjectOutcome(part, None, problems, table)
    measured = measured_trials([t for t, k in zip(trials, keep, strict=True) if k],
                               rec.select(keep), r.sampling_hz)  # fmt: skip
    pinned: dict[str, list[str]] = {}
    for tid, name in table.loc[table["flagged"], ["trial_id", "name"]].itertuples(index=False):
        pinned.setdefault(str(tid), []).append(str(name))
    measured.table["joints_at_limit"] = [" ".join(pinned.get(str(t), []))
                                         for t in measured.table["trial_id"]]  # fmt: skip
    if work.measured_path is not None:
        return SubjectOutcome(part, None, problems, table, save_measured(measured,
                                                                         work.measured_path))
    return SubjectOutcome(part, measured, problems, table)


HELPER_TIMEOUT_S = 300.0  # a compiling helper that takes longer is stopped (this one compiles)


def warm_up_reconstruction() -> BaseProcess | None:
    """Load the solver's compiled code here, once, so that forked workers inherit it.

    On a first run after install (numba's cache empty) compiling is most of the run: the
    simulation's kernels then compile in a second process meanwhile, into numba's cache,
    where the simulation loads them, while this process compiles the solver and its helpers
    (bench/README.md has the first run's figure). Returns that process, still compiling
    perhaps: :func:`join_compiler` it before the simulation, after the subjects' work,
    which need not wait for it.
    """
    from mocapik.engine.kernel import prepare_numba
    from mocapik.reconstruct import kernel

    prepare_numba()
    helper = _compiling_helper() if _uncached(kernel.solve_trials) else None
    try:
        kernel.prepare(helpers=False)
        kernel.prepare(solver=False)
    except BaseException:
        join_compiler(helper)
        raise
    return helper


def join_compiler(helper: BaseProcess | None) -> None:
    """Wait for :func:`warm_up_reconstruction`'s compiling process (stopped if it hangs)."""
    if helper is not None:
        helper.join(HELPER_TIMEOUT_S)
        if helper.is_alive():
            helper.terminate()


def _uncached(dispatcher: object) -> bool:
    """Whether numba's cache has no entry for this compiled function (False if unknown)."""
    index = getattr(getattr(getattr(dispatcher, "_cache", None), "_cache_file", None),
                    "_index_path", None)  # fmt: skip
    return isinstance(index, str) and not Path(index).exists()


def _compiling_helper() -> BaseProcess | None:
    """A forked process compiling the engine's kernels.

    None where processes cannot fork.
    """
    import multiprocessing

    if "fork" not in multiprocessing.get_all_start_methods():
        return None
    helper = multiprocessing.get_context("fork").Process(target=_compile_helpers, daemon=True)
    helper.start()
    return helper


def _compile_helpers() -> None:
    from mocapik.engine.integrate import compile_kernels

    compile_kernels()


def ingest_and_reconstruct(
    dataset: Path, folder: Path, params: StageParams, run_tasks: TaskMap,
    progress: Progress | None = None, *, reconstruct_too: bool = True,
    measured_folder: Path | None = None,
) -> tuple[IngestManifest, list[SubjectOutcome]]:  # fmt: skip
    """Ingest every subject into ``folder`` (and reconstruct each, with ``reconstruct_too``).

    Returns the ingest manifest and every subject's outcome (by subject id).
    ``progress``: (trials done, trials). ``measured_folder``: where each task writes its
    measured trials (emptied first), rather than handing them back.
    """
    work = subject_tasks(dataset, params.ingest, folder)
    spec = work.dataset.spec
    recon = params.reconstruct.for_recording(markers=spec.birds_are_technical_clusters)
    inputs = (ReconstructInputs(dict(spec.birds), spec.sampling_hz, recon)
              if reconstruct_too else None)  # fmt: skip
    paths = _measured_paths(measured_folder, len(work.tasks))
    tasks = [SubjectWork(str(task.rows["subject_id"].iloc[0]), Path(folder) / file, task,
                         inputs, path)
             for file, task, path in zip(work.files, work.tasks, paths, strict=True)]  # fmt: skip
    helper = warm_up_reconstruction() if reconstruct_too else None
    try:
        outcomes = run_tasks(run_subject, tasks, trials_progress(work, progress))
    finally:
        join_compiler(helper)
    parts = [o.ingest for o in outcomes if o.ingest is not None]
    ing = manifest(work.dataset, list(zip(work.files, parts, strict=True)),
                   list(work.dataset.problems))  # fmt: skip
    return ing, outcomes


def reconstruct_ingested(ing: IngestManifest, folder: Path, params: StageParams,
                         run_tasks: TaskMap, progress: Progress | None = None,
                         measured_folder: Path | None = None,
                         ) -> list[SubjectOutcome]:  # fmt: skip
    """Reconstruct every subject of a cached ingest (its trials read from ``folder``).

    ``measured_folder``: as :func:`ingest_and_reconstruct`'s.
    """
    spec = ing.dataset.spec
    paths = _measured_paths(measured_folder, len(ing.files))
    recon = params.reconstruct.for_recording(markers=spec.birds_are_technical_clusters)
    tasks = [SubjectWork(sid, Path(folder) / file, None,
                         ReconstructInputs(dict(spec.birds), spec.sampling_hz,
                                           recon, ing.anthropometry[sid]), path)
             for (sid, file), path in zip(ing.files.items(), paths, strict=True)]  # fmt: skip
    helper = warm_up_reconstruction()
    try:
        return run_tasks(run_subject, tasks, progress)
    finally:
        join_compiler(helper)



def _measured_paths(folder: Path | None, n: int) -> list[Path | None]:
    """Each task's file in ``folder``, emptied first (what a killed run left); None for none."""
    if folder is None:
        return [None] * n
    shutil.rmtree(folder, ignore_errors=True)
    return [Path(folder) / f"subject{i:05d}.npz" for i in range(n)]
