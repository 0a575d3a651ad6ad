"""The stages as functions of their inputs' results and their parameters.

Each returns a picklable result (the cache stores it); :mod:`mocapik.pipeline.outputs` turns
results into the files CONTRACT.md names.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from mocapik.anthropometry import Anthropometry
from mocapik.engine.params import Flag
from mocapik.evaluate import trial_errors
from mocapik.ingest import IngestManifest, Problem, ingest_to_folder
from mocapik.ingest.load import read_subject_trials
from mocapik.ingest.metadata import DatasetSpec
from mocapik.joints import MANUAL, VISUAL
from mocapik.measured import MeasuredTrials, concat_measured, measured_trials
from mocapik.parallel import Execution, map_ordered
from mocapik.pipeline.config import StageParams
from mocapik.reconstruct import ReconstructParams, reconstruct
from mocapik.simulation import SimulatedTrials, flag_table, simulate_trials
from mocapik.statistics import anova_table, mixed_model_sensitivity, paper_table
from mocapik.weights import SpeedModel, fit_speed_model, trial_weights, weights_table

Progress = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class IngestSummary:
    """What later stages need of ingest (the trials' bird poses are not carried on)."""

    problems: list[Problem]
    n_trials_listed: int
    n_subjects: int


def summarise(ing: IngestManifest) -> IngestSummary:
    """The ingest result without its poses."""
    return IngestSummary(list(ing.problems), ing.dataset.n_trials_listed, len(ing.anthropometry))


@dataclass(frozen=True, eq=False)
class ReconstructResult:
    """Measured trials for later stages (``joint_angles.parquet`` is written from them)."""

    measured: MeasuredTrials
    dataset_name: str
    n_subjects: int
    ingest: IngestSummary


@dataclass(frozen=True, eq=False)
class WeightsResult:
    """The speed regression, each trial's W and the two weight tables."""

    model: SpeedModel
    weights: np.ndarray
    visual_table: pd.DataFrame
    manual_table: pd.DataFrame
    manual_fit: pd.DataFrame = field(default_factory=pd.DataFrame)


@dataclass(frozen=True, eq=False)
class SimulateResult:
    """Simulated trials and their flags (``simulated.parquet`` is written from them)."""

    sim: SimulatedTrials
    flags: pd.DataFrame
    problems: list[Problem] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class StatisticsResult:
    """The ANOVA table and the paper's Tables 2 and 3."""

    anova: pd.DataFrame
    table2: pd.DataFrame
    table3: pd.DataFrame
    n_trials_used: int
    sensitivity: pd.DataFrame


def run_ingest(root: Path, folder: Path, params: StageParams, progress: Progress | None,
               execution: Execution | None = None,
               while_waiting: Callable[[], None] | None = None) -> IngestManifest:  # fmt: skip
    """Stage 1: each subject's trials to ``folder`` (in worker processes as ``execution`` says).

    ``while_waiting``: as in :func:`mocapik.parallel.map_ordered`.
    """
    return ingest_to_folder(root, folder, params.ingest, progress, execution, while_waiting)


@dataclass(frozen=True, eq=False)
class _SubjectWork:
    """What a reconstruct task needs of one subject (small: sent to a worker)."""

    path: Path
    subject_id: str
    anthropometry: Anthropometry
    birds: dict[int, str]
    sampling_hz: float
    params: ReconstructParams


def _subject_work(path: Path, subject_id: str, anthropometry: Anthropometry, spec: DatasetSpec,
                  params: StageParams) -> _SubjectWork:  # fmt: skip
    return _SubjectWork(path, subject_id, anthropometry, dict(spec.birds), spec.sampling_hz,
                        params.reconstruct)  # fmt: skip


def _reconstruct_subject(work: _SubjectWork) -> MeasuredTrials:
    """Reconstruct one subject read from the ingest folder; runs in a worker process."""
    trials = read_subject_trials(work.path)
    rec = reconstruct(trials, {work.subject_id: work.anthropometry}, work.birds, work.params)
    return measured_trials(trials, rec, work.sampling_hz)


def run_reconstruct(ing: IngestManifest, folder: Path, params: StageParams,
                    execution: Execution | None = None, progress: Progress | None = None,
                    while_waiting: Callable[[], None] | None = None,
                    ) -> ReconstructResult:  # fmt: skip
    """Stage 2: one task per subject, each reading its trials from the ingest ``folder``.

    Every executor runs the same kernel on each subject, so the result does not depend on it;
    only the subject's angles, fingertip path and residuals come back. ``while_waiting``: as
    in :func:`mocapik.parallel.map_ordered`.
    """
    execution = execution if execution is not None else Execution()
    spec = ing.dataset.spec
    tasks = [_subject_work(Path(folder) / file, sid, ing.anthropometry[sid], spec, params)
             for sid, file in ing.files.items()]  # fmt: skip
    results = map_ordered(_reconstruct_subject, tasks, execution, progress, while_waiting)
    measured = concat_measured(results, spec.sampling_hz)
    return ReconstructResult(measured, spec.name, len(ing.anthropometry), summarise(ing))


def run_weights(rec: ReconstructResult, params: StageParams) -> WeightsResult:
    """Stage 3."""
    model = fit_speed_model(rec.measured, params.weights)
    w = trial_weights(rec.measured, model, params.weights)
    fit_table = pd.DataFrame()
    if params.weights.manual == "fit":
        from mocapik.simulation import movement_batch
        from mocapik.weight_fit import fit_manual_weights, group_weights

        batch = movement_batch(rec.measured, w, params.simulate)
        fits, fit_table = fit_manual_weights(rec.measured, batch, params.simulate)
        for s, idx in rec.measured.table.groupby("subject_id", sort=True).indices.items():
            w[idx] = group_weights(w[idx], fits[str(s)])
    return WeightsResult(model, w, weights_table(model, tuple(VISUAL)),
                         weights_table(model, tuple(MANUAL)), fit_table)  # fmt: skip


def run_simulate(rec: ReconstructResult, wts: WeightsResult, params: StageParams,
                 execution: Execution | None = None) -> SimulateResult:  # fmt: skip
    """Stage 4; trials a model failed on are reported (stage ``simulate``) and kept flagged."""
    sim = simulate_trials(rec.measured, wts.weights, params.simulate,
                          threads=(execution or Execution()).workers)  # fmt: skip
    flags = flag_table(rec.measured, sim, params.simulate)
    table = rec.measured.table
    files = dict(zip(zip(table["subject_id"], table["trial_id"], strict=True), table["file"],
                     strict=True))  # fmt: skip
    problems = []
    for row in flags[flags["failed"]].itertuples(index=False):
        file = files[(row.subject_id, row.trial_id)]
        problems.append(Problem(str(file), f"the {row.model} model failed ({row.flag_names}; "
                                f"largest fingertip error {row.max_fingertip_error_mm:.1f} mm): "
                                "the trial is left out of the statistics",
                                subject_id=row.subject_id,
                                trial_id=row.trial_id, stage="simulate"))  # fmt: skip
    return SimulateResult(sim, flags, problems)


def run_evaluate(rec: ReconstructResult, simr: SimulateResult) -> pd.DataFrame:
    """Stage 5a: trial errors, with a ``failed`` column (any model failed on the trial)."""
    errors = trial_errors(rec.measured, simr.sim)
    failed = simr.flags.groupby(["subject_id", "trial_id"])["failed"].any()
    key = pd.MultiIndex.from_frame(errors[["subject_id", "trial_id"]])
    errors["failed"] = failed.reindex(key).to_numpy()
    return errors


def run_statistics(errors: pd.DataFrame) -> StatisticsResult:
    """Stage 5b on the trials no model failed on."""
    used = errors[~errors["failed"]]
    anova = anova_table(used)
    return StatisticsResult(
        anova,
        paper_table(used, anova, "rms"),
        paper_table(used, anova, "end_error"),
        int(used[["subject_id", "trial_id"]].drop_duplicates().shape[0]),
        mixed_model_sensitivity(used, anova),
    )


def flagged_counts(simr: SimulateResult) -> dict[str, dict[str, int]]:
    """Per model: trials flagged with each flag."""
    out: dict[str, dict[str, int]] = {}
    for model, group in simr.flags.groupby("model", sort=False):
        out[str(model)] = {f.name or "": int(np.sum(group["flags"].to_numpy() & int(f) != 0))
                           for f in Flag}  # fmt: skip
        out[str(model)]["failed"] = int(group["failed"].sum())
    return out
