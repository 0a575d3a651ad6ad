"""The ingest stage's I/O shell: a dataset directory in, cleaned trials and problems out."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.anthropometry import Anthropometry, AnthropometryError
from mocapik.ingest.landmarks import (
    FT,
    landmark_paths,
    landmark_table_arrays,
    measured_anthropometry,
    movement_window,
)
from mocapik.ingest.metadata import Dataset, DatasetSpec, read_dataset
from mocapik.ingest.problems import Problem
from mocapik.ingest.raw import CleaningParams, TrialError, TrialPoses, clean_records, read_records
from mocapik.parallel import Execution, chunked, map_ordered

FloatArray = NDArray[np.float64]
MIN_TRIALS_PER_CHUNK = 40  # smaller chunks cost more in process start-up than they save


@dataclass(frozen=True, eq=False)
class IngestedTrial:
    """One usable trial after ingest (SI units, ``L`` frame).

    Attributes:
        subject_id, trial_id: its ids.
        poses: bird poses on the uniform time base.
        landmarks_m: (T, 11, 3) landmark paths.
        onset_s, offset_s: the movement window [s] (given or detected).
        info: the trial's row of trials.csv.
    """

    subject_id: str
    trial_id: str
    poses: TrialPoses
    landmarks_m: FloatArray
    onset_s: float
    offset_s: float
    info: pd.Series


@dataclass(frozen=True, eq=False)
class IngestResult:
    """What ingest hands on: the metadata, every usable trial, every problem found."""

    dataset: Dataset
    trials: list[IngestedTrial]
    anthropometry: dict[str, Anthropometry]
    problems: list[Problem] = field(default_factory=list)


def _ingest_chunk(
    task: tuple[DatasetSpec, CleaningParams, dict[str, tuple[Any, Any]], pd.DataFrame],
) -> tuple[list[IngestedTrial], list[Problem]]:
    """Ingest some trials (rows of trials.csv); runs in a worker process."""
    spec, p, lm_tables, trials = task
    kept: list[IngestedTrial] = []
    problems: list[Problem] = []
    for i, row in enumerate(trials.itertuples(index=False)):
        sid, tid, file = str(row.subject_id), str(row.trial_id), str(row.file)
        try:
            rows, notes = read_records(spec.root / file, spec)
            poses = clean_records(rows, spec, p, notes)
            index, offset = lm_tables[sid]
            paths = landmark_paths(poses, index, offset)
            onset, offset_s = float(row.onset_s), float(row.offset_s)
            if not (np.isfinite(onset) and np.isfinite(offset_s)):
                onset, offset_s = movement_window(poses.time_s, paths[:, FT], p.onset_fraction)
            if offset_s - onset < 10.0 / spec.sampling_hz:
                raise TrialError(f"movement from {onset:.3f} s to {offset_s:.3f} s is shorter "
                                 "than 10 samples")  # fmt: skip
            end = int(np.clip(np.searchsorted(poses.time_s, offset_s), 0, len(paths) - 1))
            target = np.array([row.target_x_m, row.target_y_m, row.target_z_m])
            miss = float(np.linalg.norm(paths[end, FT] - target))
            if miss > p.max_target_miss_m:
                raise TrialError(f"the fingertip ends {miss:.2f} m from the listed target (more "
                                 f"than {p.max_target_miss_m} m): the target is out of the "
                                 "subject's reach or its coordinates in trials.csv are "
                                 "wrong")  # fmt: skip
            kept.append(IngestedTrial(sid, tid, poses, paths, onset, offset_s, trials.iloc[i]))
        except TrialError as exc:
            problems.append(Problem(file, str(exc), subject_id=sid, trial_id=tid))
        except (OSError, ValueError, KeyError, IndexError, FloatingPointError) as exc:
            problems.append(Problem(file, f"unexpected problem ({type(exc).__name__}: {exc})",
                                    subject_id=sid, trial_id=tid))  # fmt: skip
    return kept, problems


def ingest(
    root: Path,
    params: CleaningParams | None = None,
    progress: Callable[[int, int], None] | None = None,
    execution: Execution | None = None,
) -> IngestResult:
    """Read, validate and clean a dataset; one bad trial is set aside, never fatal.

    Trials are cleaned in chunks, in worker processes when ``execution`` says so; the result
    does not depend on it. ``progress`` is called with (trials done, trials).

    Raises:
        IngestError: the dataset as a whole cannot be used (listing every fatal problem).
    """
    p = params if params is not None else CleaningParams()
    execution = execution if execution is not None else Execution()
    ds = read_dataset(Path(root))
    problems = list(ds.problems)
    birds = tuple(sorted(ds.spec.birds))
    lm_tables = {
        sid: landmark_table_arrays(tab, birds, ds.spec.hip_point_m)
        for sid, tab in ds.landmarks.groupby("subject_id", sort=True)
        if sid in set(ds.trials["subject_id"])  # subjects with bad landmarks have no trials left
    }
    positions = list(range(len(ds.trials)))
    if execution.workers <= 1 and not execution.scheduler:
        n_chunks = min(len(positions), 50)  # serial: chunks only pace the progress bar
    else:
        n_chunks = max(1, min(len(positions) // MIN_TRIALS_PER_CHUNK, 4 * execution.workers))
    parts = chunked(positions, n_chunks)
    chunks = [(ds.spec, p, lm_tables, ds.trials.iloc[c]) for c in parts]
    done_trials = np.cumsum([len(c) for c in parts])

    def trials_done(done: int, _total: int) -> None:
        if progress is not None:
            progress(int(done_trials[done - 1]), len(positions))

    kept: list[IngestedTrial] = []
    for part_kept, part_problems in map_ordered(_ingest_chunk, chunks, execution, trials_done):
        kept.extend(part_kept)
        problems.extend(part_problems)
    anthropometry: dict[str, Anthropometry] = {}
    stature = dict(zip(ds.subjects["subject_id"], ds.subjects["stature_m"], strict=True))
    for sid in sorted({t.subject_id for t in kept}):
        mine = [t for t in kept if t.subject_id == sid]
        try:
            anthropometry[sid] = measured_anthropometry(
                float(stature[sid]), [t.landmarks_m for t in mine], ds.spec.length_unit
            )
        except (TrialError, AnthropometryError) as exc:
            for t in mine:
                problems.append(Problem(str(t.info["file"]), f"subject {sid}: {exc}",
                                        subject_id=sid, trial_id=t.trial_id))  # fmt: skip
    kept = [t for t in kept if t.subject_id in anthropometry]
    return IngestResult(ds, kept, anthropometry, problems)
