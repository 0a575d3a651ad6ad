"""What the later stages need of the measurement: one table row and one slice per trial.

Built by the reconstruct stage; arrays are the concatenation of every usable trial's samples.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.ingest.landmarks import FT
from mocapik.ingest.trial import IngestedTrial
from mocapik.linkage import Linkage

if TYPE_CHECKING:  # the solver (numba) is not needed to hold its results
    from mocapik.reconstruct.solve import Reconstruction

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

TRIAL_COLUMNS = (
    "subject_id", "trial_id", "file", "target_azimuth_deg", "target_height",
    "target_distance_cm", "repetition", "target_x_m", "target_y_m", "target_z_m",
    "onset_s", "offset_s", "onset_index", "offset_index",
)  # fmt: skip


class TrialSamples:
    """Where each trial's samples are, from ``table`` and ``trial_start`` (a mix-in).

    For :class:`MeasuredTrials` and its stored form, whose samples are one after another.
    """

    table: pd.DataFrame
    trial_start: IntArray

    def rows(self, i: int) -> slice:
        """The samples of trial ``i``."""
        return slice(int(self.trial_start[i]), int(self.trial_start[i + 1]))

    def movement(self, i: int) -> slice:
        """The samples of trial ``i`` from onset to offset (inclusive)."""
        start, stop = self.movement_bounds
        return slice(int(start[i]), int(stop[i]))

    @cached_property
    def movement_bounds(self) -> tuple[IntArray, IntArray]:
        """(n,) first and one-past-last sample of each trial's movement.

        Computed once: a table row lookup per trial cost 0.1 ms, and the later stages ask
        for every trial several times.
        """
        start = self.trial_start[:-1] + self.table["onset_index"].to_numpy(np.int64)
        stop = self.trial_start[:-1] + self.table["offset_index"].to_numpy(np.int64) + 1
        return start, stop


@dataclass(frozen=True, eq=False)
class MeasuredTrials(TrialSamples):
    """Reconstructed trials (SI, ``L``).

    Attributes:
        table: one row per trial (:data:`TRIAL_COLUMNS`; indices are into the trial's samples).
        time_s: (N,) sample times [s].
        q_rad: (N, 14) reconstructed angles [rad].
        fingertip_m: (N, 3) measured fingertip (FT landmark) path [m].
        residual_rms_mm, residual_max_mm: (N,) IK residual, RMS and largest landmark [mm].
        trial_start: (n + 1,) first sample of each trial.
        linkages: each subject's linkage.
        sampling_hz: the uniform sample rate [Hz].
        residual_landmark_mm: (N, 10) each landmark's residual [mm] (every landmark but HPT,
            in :data:`mocapik.joints.LANDMARKS` order); None where not computed.
    """

    table: pd.DataFrame
    time_s: FloatArray
    q_rad: FloatArray
    fingertip_m: FloatArray
    residual_rms_mm: FloatArray
    residual_max_mm: FloatArray
    trial_start: IntArray
    linkages: dict[str, Linkage]
    sampling_hz: float
    residual_landmark_mm: NDArray[np.float32] | None = None

    def part(self, start: int, stop: int) -> MeasuredTrials:
        """Trials ``[start, stop)`` (:func:`trial_range`)."""
        return trial_range(self, start, stop)

    def times(self, start: int, stop: int) -> FloatArray:
        """(samples,) the sample times [s] of trials ``[start, stop)``, one after another."""
        return self.time_s[int(self.trial_start[start]) : int(self.trial_start[stop])]

    def angles(self, i: int) -> tuple[FloatArray, FloatArray]:
        """Trial ``i``'s (k,) sample times [s] and (k, 14) angles [rad]."""
        return self.time_s[self.rows(i)], self.q_rad[self.rows(i)]

    def select(self, keep: NDArray[np.bool_]) -> MeasuredTrials:
        """The trials ``keep`` marks (:func:`select_trials`)."""
        return select_trials(self, keep)

    def in_memory(self) -> MeasuredTrials:
        """Itself (a stored one reads its files)."""
        return self

    @cached_property
    def peak_speed_rad_s(self) -> FloatArray:
        """(n, 14) peak |dq/dt| [rad/s] of every trial and joint over its movement (read-only).

        Computed once: the weight fit and the report's weight figure both use it.
        """
        out = np.empty((len(self.table), 14))
        for i in range(len(self.table)):
            sl = self.movement(i)
            q, t = self.q_rad[sl], self.time_s[sl]
            out[i] = np.abs(np.gradient(q, t, axis=0)).max(axis=0) if len(t) >= 2 else np.nan
        out.flags.writeable = False
        return out


def measured_trials(
    trials: list[IngestedTrial], rec: Reconstruction, sampling_hz: float
) -> MeasuredTrials:
    """Bundle ingest and reconstruction results for the later stages."""
    rows = []
    for t in trials:
        time = t.poses.time_s
        on = int(np.clip(np.searchsorted(time, t.onset_s - 1e-9), 0, len(time) - 1))
        off = int(np.clip(np.searchsorted(time, t.offset_s - 1e-9), on, len(time) - 1))
        info = t.info
        rows.append((t.subject_id, t.trial_id, str(info["file"]), float(info["target_azimuth_deg"]),
                     str(info["target_height"]), float(info["target_distance_cm"]),
                     int(info["repetition"]), float(info["target_x_m"]), float(info["target_y_m"]),
                     float(info["target_z_m"]), float(time[on]), float(time[off]), on,
                     off))  # fmt: skip
    return MeasuredTrials(
        table=pd.DataFrame(rows, columns=list(TRIAL_COLUMNS)),
        time_s=np.concatenate([t.poses.time_s for t in trials]) if trials else np.empty(0),
        q_rad=rec.q_rad,
        fingertip_m=np.concatenate([t.landmarks_m[:, FT] for t in trials])
        if trials
        else np.empty((0, 3)),
        residual_rms_mm=rec.residual_rms_mm,
        residual_max_mm=rec.residual_max_mm,
        trial_start=rec.trial_start,
        linkages=rec.linkages,
        sampling_hz=float(sampling_hz),
        residual_landmark_mm=rec.residual_landmark_mm,
    )


def concat_measured(parts: list[MeasuredTrials], sampling_hz: float) -> MeasuredTrials:
    """Several subjects' :class:`MeasuredTrials` as one, in the order given."""
    if not parts:
        return MeasuredTrials(pd.DataFrame(columns=list(TRIAL_COLUMNS)), np.empty(0),
                              np.empty((0, 14)), np.empty((0, 3)), np.empty(0), np.empty(0),
                              np.zeros(1, dtype=np.int64), {}, float(sampling_hz))  # fmt: skip
    lengths = np.concatenate([np.diff(m.trial_start) for m in parts])
    linkages: dict[str, Linkage] = {}
    for m in parts:
        linkages.update(m.linkages)
    return MeasuredTrials(
        table=pd.concat([m.table for m in parts], ignore_index=True),
        time_s=np.concatenate([m.time_s for m in parts]),
        q_rad=np.concatenate([m.q_rad for m in parts]),
        fingertip_m=np.concatenate([m.fingertip_m for m in parts]),
        residual_rms_mm=np.concatenate([m.residual_rms_mm for m in parts]),
        residual_max_mm=np.concatenate([m.residual_max_mm for m in parts]),
        trial_start=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        linkages=linkages,
        sampling_hz=float(sampling_hz),
        residual_landmark_mm=None if any(m.residual_landmark_mm is None for m in parts)
        else np.concatenate([m.residual_landmark_mm for m in parts
                             if m.residual_landmark_mm is not None]),
    )


def select_trials(m: MeasuredTrials, keep: NDArray[np.bool_]) -> MeasuredTrials:
    """The trials ``keep`` marks, (n,) booleans, in their order (``m`` itself if all)."""
    if keep.all():
        return m
    index = np.flatnonzero(keep)
    rows = np.concatenate([np.arange(m.trial_start[i], m.trial_start[i + 1]) for i in index]
                          ) if len(index) else np.zeros(0, dtype=np.int64)  # fmt: skip
    lengths = np.diff(m.trial_start)[index]
    return MeasuredTrials(
        table=m.table.iloc[index].reset_index(drop=True), time_s=m.time_s[rows],
        q_rad=m.q_rad[rows], fingertip_m=m.fingertip_m[rows],
        residual_rms_mm=m.residual_rms_mm[rows], residual_max_mm=m.residual_max_mm[rows],
        trial_start=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        linkages={s: m.linkages[s] for s in m.table["subject_id"].iloc[index].unique()},
        sampling_hz=m.sampling_hz,
        residual_landmark_mm=None if m.residual_landmark_mm is None
        else m.residual_landmark_mm[rows],
    )  # fmt: skip


def trial_range(m: MeasuredTrials, start: int, stop: int) -> MeasuredTrials:
    """Trials ``[start, stop)`` (their samples are views, not copies; the linkages shared)."""
    rows = slice(int(m.trial_start[start]), int(m.trial_start[stop]))
    table = m.table.iloc[start:stop].reset_index(drop=True)
    return MeasuredTrials(
        table=table, time_s=m.time_s[rows], q_rad=m.q_rad[rows], fingertip_m=m.fingertip_m[rows],
        residual_rms_mm=m.residual_rms_mm[rows], residual_max_mm=m.residual_max_mm[rows],
        trial_start=m.trial_start[start : stop + 1] - m.trial_start[start],
        linkages=m.linkages,
        sampling_hz=m.sampling_hz,
        residual_landmark_mm=None if m.residual_landmark_mm is None
        else m.residual_landmark_mm[rows],
    )  # fmt: skip


def has_target(table: pd.DataFrame) -> NDArray[np.bool_]:
    """(n,) the trials that have a target (the models need one; the others: angles only)."""
    targets = table[["target_x_m", "target_y_m", "target_z_m"]].to_numpy(np.float64)
    found: NDArray[np.bool_] = np.isfinite(targets).all(axis=1)
    return found


SAMPLE_ARRAYS = ("time_s", "q_rad", "fingertip_m", "residual_rms_mm", "residual_max_mm",
                 "residual_landmark_mm")  # per sample, first axis N  # fmt: skip


@dataclass(frozen=True, eq=False)
class MeasuredFile:
    """One subject's :class:`MeasuredTrials`, its per-sample arrays in a ``.npz`` file.

    Attributes:
        path: the file (:data:`SAMPLE_ARRAYS` by name; no ``residual_landmark_mm`` if None).
        table, trial_start, linkages: as MeasuredTrials's.
    """

    path: Path
    table: pd.DataFrame
    trial_start: IntArray
    linkages: dict[str, Linkage]


def save_measured(m: MeasuredTrials, path: Path) -> MeasuredFile:
    """Write ``m``'s per-sample arrays to ``path`` (a ``.npz``); what else it holds, returned."""
    arrays = {name: getattr(m, name) for name in SAMPLE_ARRAYS if getattr(m, name) is not None}
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as fh:
        np.savez(fh, **arrays)
    return MeasuredFile(path, m.table, m.trial_start, m.linkages)
