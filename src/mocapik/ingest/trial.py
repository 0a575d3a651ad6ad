"""What ingest hands the reconstruction: one usable trial, its poses and landmark paths."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.cleaning import TrialPoses

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class IngestedTrial:
    """One usable trial after ingest (SI units, ``L`` frame).

    Attributes:
        subject_id, trial_id: its ids.
        poses: bird poses on the uniform time base.
        landmarks_m: (T, 11, 3) landmark paths.
        onset_s, offset_s: the movement window [s] (given or detected).
        info: the trial's row of trials.csv, column -> value (a dict, not a pandas row:
            a subject's 84 rows as Series took 30 ms of a reconstruct task to unpickle).
    """

    subject_id: str
    trial_id: str
    poses: TrialPoses
    landmarks_m: FloatArray
    onset_s: float
    offset_s: float
    info: dict[str, Any]

    @property
    def end_sample(self) -> int:
        """The sample where the movement ends: the first at or after ``offset_s`` (the last)."""
        return end_sample(self.poses.time_s, self.offset_s)


def end_sample(time_s: FloatArray, offset_s: float) -> int:
    """The first sample of ``time_s`` (T,) [s] at or after ``offset_s`` [s], else the last."""
    return int(np.clip(np.searchsorted(time_s, offset_s), 0, len(time_s) - 1))
