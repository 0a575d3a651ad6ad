"""The ingest stage's I/O shell: a dataset directory in, cleaned trials and problems out."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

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
from mocapik.ingest.metadata import Dataset, read_dataset
from mocapik.ingest.problems import Problem
from mocapik.ingest.raw import CleaningParams, TrialError, TrialPoses, clean_records, read_records

FloatArray = NDArray[np.float64]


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


def ingest(
    root: Path,
    params: CleaningParams | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> IngestResult:
    """Read, validate and clean a dataset; one bad trial is set aside, never fatal.

    Raises:
        IngestError: the dataset as a whole cannot be used (listing every fatal problem).
    """
    p = params if params is not None else CleaningParams()
    ds = read_dataset(Path(root))
    problems = list(ds.problems)
    birds = tuple(sorted(ds.spec.birds))
    lm_tables = {
        sid: landmark_table_arrays(tab, birds, ds.spec.hip_point_m)
        for sid, tab in ds.landmarks.groupby("subject_id", sort=True)
    }
    kept: list[IngestedTrial] = []
    total = len(ds.trials)
    for i, row in enumerate(ds.trials.itertuples(index=False)):
        sid, tid, file = str(row.subject_id), str(row.trial_id), str(row.file)
        try:
            rows, notes = read_records(ds.spec.root / file, ds.spec)
            poses = clean_records(rows, ds.spec, p, notes)
            index, offset = lm_tables[sid]
            paths = landmark_paths(poses, index, offset)
            onset, offset_s = float(row.onset_s), float(row.offset_s)
            if not (np.isfinite(onset) and np.isfinite(offset_s)):
                onset, offset_s = movement_window(poses.time_s, paths[:, FT], p.onset_fraction)
            if offset_s - onset < 10.0 / ds.spec.sampling_hz:
                raise TrialError(f"movement from {onset:.3f} s to {offset_s:.3f} s is shorter "
                                 "than 10 samples")  # fmt: skip
            kept.append(IngestedTrial(sid, tid, poses, paths, onset, offset_s,
                                      ds.trials.iloc[i]))  # fmt: skip
        except TrialError as exc:
            problems.append(Problem(file, str(exc), subject_id=sid, trial_id=tid))
        except (OSError, ValueError, KeyError, IndexError, FloatingPointError) as exc:
            problems.append(Problem(file, f"unexpected problem ({type(exc).__name__}: {exc})",
                                    subject_id=sid, trial_id=tid))  # fmt: skip
        if progress is not None:
            progress(i + 1, total)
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
