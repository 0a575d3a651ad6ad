"""Stage 5a, evaluate: per trial, model and joint, the RMS and end-posture errors [deg].

RMS error: prediction minus measurement over the movement, both time-normalised to
``N_NORMALISED`` points (linear interpolation on normalised time). End-posture error: the
signed difference at movement offset. ``noncoordinated`` combines the manual model's q1-q3 and
qm4-qm9 with the visual model's qv4-qv8 (CONTRACT.md).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.joints import JOINT_IDS, MANUAL, VISUAL
from mocapik.measured import MeasuredTrials
from mocapik.simulation import SimulatedTrials

FloatArray = NDArray[np.float64]

N_NORMALISED = 101
ERROR_COLUMNS = (
    "subject_id", "trial_id", "target_azimuth_deg", "target_height", "target_distance_cm",
    "repetition", "model", "joint", "rms_deg", "end_error_deg",
)  # fmt: skip
VISUAL_ONLY = tuple(j for j in VISUAL if j not in MANUAL)


def normalise_time(q: FloatArray, n_points: int = N_NORMALISED) -> FloatArray:
    """A path (T, J) resampled to ``n_points`` equally spaced instants of its duration."""
    u_old = np.linspace(0.0, 1.0, len(q))
    u_new = np.linspace(0.0, 1.0, n_points)
    return np.stack([np.interp(u_new, u_old, q[:, j]) for j in range(q.shape[1])], axis=1)


def error_arrays(measured: MeasuredTrials, sim: SimulatedTrials) -> tuple[FloatArray, FloatArray]:
    """RMS and end errors [rad], each (3, n, 14) in the order of ``sim.models``."""
    n = len(measured.table)
    rms = np.empty((len(sim.models), n, 14))
    end = np.empty((len(sim.models), n, 14))
    for i in range(n):
        meas = measured.q_rad[measured.movement(i)]
        k = len(meas)
        meas_n = normalise_time(meas)
        for m in range(len(sim.models)):
            pred = sim.q_rad[m, i, :k]
            diff = normalise_time(pred) - meas_n
            rms[m, i] = np.sqrt(np.mean(diff**2, axis=0))
            end[m, i] = pred[-1] - meas[-1]
    return rms, end


def trial_errors(measured: MeasuredTrials, sim: SimulatedTrials) -> pd.DataFrame:
    """``tables/trial_errors.csv``: one row per trial x model x joint (four models)."""
    rms, end = error_arrays(measured, sim)
    models = list(sim.models)
    combo_rms = rms[models.index("manual")].copy()
    combo_end = end[models.index("manual")].copy()
    combo_rms[:, list(VISUAL_ONLY)] = rms[models.index("visual")][:, list(VISUAL_ONLY)]
    combo_end[:, list(VISUAL_ONLY)] = end[models.index("visual")][:, list(VISUAL_ONLY)]
    all_rms = np.concatenate([rms, combo_rms[None]])
    all_end = np.concatenate([end, combo_end[None]])
    names = [*models, "noncoordinated"]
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
