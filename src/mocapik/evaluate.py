"""Stage 5a, evaluate: per trial, model and joint, the RMS and end-posture errors [deg].

RMS error: prediction minus measurement over the movement, both time-normalised to
``N_NORMALISED`` points (linear interpolation on normalised time). End-posture error: the
signed difference at movement offset. ``noncoordinated`` combines the manual model's q1-q3 and
qm4-qm9 with the visual model's qv4-qv8 (data_schema/contract.json).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.joints import JOINT_IDS, MANUAL, VISUAL
from mocapik.measured import MeasuredTrials
from mocapik.measured_store import Measured
from mocapik.sim_store import Simulation, parts
from mocapik.simulation import SimulatedTrials

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

N_NORMALISED = 101
ERROR_COLUMNS = (
    "subject_id", "trial_id", "target_azimuth_deg", "target_height", "target_distance_cm",
    "repetition", "model", "joint", "rms_deg", "end_error_deg",
)  # fmt: skip
VISUAL_ONLY = tuple(j for j in VISUAL if j not in MANUAL)


def normalise_time(q: FloatArray, n_points: int = N_NORMALISED) -> FloatArray:
    """Paths (..., T, J) resampled to ``n_points`` equally spaced instants of their duration.

    The arithmetic is ``np.interp``'s, to the bit, for every path at once.
    """
    below, above, offset, span, at_knot = _knots(q.shape[-2], n_points)
    lo, hi = q[..., below, :], q[..., above, :]
    out: FloatArray = (hi - lo) / span[:, None] * offset[:, None] + lo
    out[..., at_knot, :] = lo[..., at_knot, :]
    return out


@cache
def _knots(n_old: int, n_points: int) -> tuple[IntArray, IntArray, FloatArray, FloatArray,
                                               NDArray[np.bool_]]:  # fmt: skip
    """Where each new instant falls among the old samples.

    Per new instant: the old samples either side, its distance past the first, their spacing,
    and whether it falls on an old sample (where ``np.interp`` takes that sample as it is).
    """
    u_old = np.linspace(0.0, 1.0, n_old)
    u_new = np.linspace(0.0, 1.0, n_points)
    below = np.clip(np.searchsorted(u_old, u_new, side="right") - 1, 0, n_old - 1)
    above = np.minimum(below + 1, n_old - 1)
    at_knot = (below == n_old - 1) | (u_old[below] == u_new)
    span = np.where(at_knot, 1.0, u_old[above] - u_old[below])
    return below, above, u_new - u_old[below], span, at_knot


def error_arrays(measured: MeasuredTrials, sim: SimulatedTrials) -> tuple[FloatArray, FloatArray]:
    """RMS and end errors [rad], each (3, n, 14) in the order of ``sim.models``.

    Trials of equal movement length are done together (a few hundred lengths, not n trials).
    """
    n = len(measured.table)
    rms = np.empty((len(sim.models), n, 14))
    end = np.empty((len(sim.models), n, 14))
    onset_index = measured.table["onset_index"].to_numpy(np.int64)
    lengths = measured.table["offset_index"].to_numpy(np.int64) - onset_index + 1
    onset = measured.trial_start[:-1] + onset_index
    for k in np.unique(lengths):
        group = np.flatnonzero(lengths == k)
        meas = measured.q_rad[onset[group, None] + np.arange(k)]  # (g, k, 14)
        pred = sim.q_rad[:, group, :k]  # (3, g, k, 14)
        diff = normalise_time(pred) - normalise_time(meas)[None]
        rms[:, group] = np.sqrt(np.mean(diff**2, axis=-2))
        end[:, group] = pred[:, :, -1] - meas[None, :, -1]
    return rms, end


def trial_errors(measured: Measured, sim: Simulation) -> pd.DataFrame:
    """``tables/trial_errors.csv``: one row per trial x model x joint (four models).

    ``sim`` in memory or stored, read a run of trials at a time.
    """
    runs = [error_arrays(measured.part(a, b), part) for a, b, part in parts(sim)]
    rms = np.concatenate([r for r, _ in runs], axis=1)
    end = np.concatenate([e for _, e in runs], axis=1)
    models = list(sim.models)
    if "visual" not in models:  # the manual model alone: it predicts the torso and arm only
        frame = _frame(measured, models, rms, end)
        return frame[frame["joint"].isin(MANUAL_IDS)].reset_index(drop=True)
    combo_rms = rms[models.index("manual")].copy()
    combo_end = end[models.index("manual")].copy()
    combo_rms[:, list(VISUAL_ONLY)] = rms[models.index("visual")][:, list(VISUAL_ONLY)]
    combo_end[:, list(VISUAL_ONLY)] = end[models.index("visual")][:, list(VISUAL_ONLY)]
    all_rms = np.concatenate([rms, combo_rms[None]])
    all_end = np.concatenate([end, combo_end[None]])
    return _frame(measured, [*models, "noncoordinated"], all_rms, all_end)


MANUAL_IDS = [JOINT_IDS[j] for j in MANUAL]


def _frame(measured: Measured, names: list[str], all_rms: FloatArray,
           all_end: FloatArray) -> pd.DataFrame:  # fmt: skip
    """One row per trial x model (``names``, the first axis of the errors) x joint."""
    table = measured.table
    n = len(table)
    n_m = len(names)
    frame = pd.DataFrame({
        "subject_id": np.tile(np.repeat(table["subject_id"].to_numpy(), 14), n_m),
        "trial_id": np.tile(np.repeat(table["trial_id"].to_numpy(), 14), n_m),
        "target_azimuth_deg": np.tile(np.repeat(table["target_azimuth_deg"].to_numpy(), 14), n_m),
        "target_height": np.tile(np.repeat(table["target_height"].to_numpy(), 14), n_m),
        "target_distance_cm": np.tile(np.repeat(table["target_distance_cm"].to_numpy(), 14), n_m),
        "repetition": np.tile(np.repeat(table["repetition"].to_numpy(), 14), n_m),
        "model": np.repeat(names, n * 14),
        "joint": np.tile(np.array(JOINT_IDS), n * n_m),
        "rms_deg": np.rad2deg(all_rms).reshape(-1),
        "end_error_deg": np.rad2deg(all_end).reshape(-1),
    })  # fmt: skip
    return frame
