"""``mocapik predict``: a reach to a target nobody measured, for one measured subject.

The subject's linkage and start posture (the median of its reconstructed postures at movement
onset) come from the reconstruction; W from the peak-speed regression at the new target (the
fit on all subjects); the movement time from a regression of the measured movement times on
hand travel; the hand follows a minimum-jerk path to the target and the gaze a minimum-jerk
path in image space to the target, over the same time. Angles in [rad] inside, [deg] in files.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.engine.integrate import simulate
from mocapik.engine.params import EngineParams, Model, SimulationBatch
from mocapik.errors import MocapikError
from mocapik.jacobians import task_jacobians
from mocapik.joints import JOINT_NAMES
from mocapik.linkage import EYE, forward_kinematics
from mocapik.measured import MeasuredTrials
from mocapik.trajectories import minimum_jerk
from mocapik.weights import SpeedModel, design

FloatArray = NDArray[np.float64]
LOW_DROP_M = 0.5  # "low" targets of the design are 50 cm below eye level


class PredictError(MocapikError):
    """The prediction cannot be made (unknown subject, target out of reach)."""


@dataclass(frozen=True, eq=False)
class Prediction:
    """A predicted reach: time [s] (T,), angles [rad] (T, 14), the target [m] and its factors."""

    time_s: FloatArray
    q_rad: FloatArray
    target_m: FloatArray
    azimuth_deg: float
    low: float
    far: float
    movement_time_s: float
    flags: int
    fingertip_error_end_m: float


def target_factors(target_m: FloatArray, eye_height_m: float) -> tuple[float, float, float]:
    """The regression's factors at a target in ``L``: azimuth [deg, + right], low, far in 0..1."""
    x, y, z = (float(v) for v in target_m)
    azimuth = float(np.degrees(np.arctan2(-y, x)))
    low = float(np.clip((eye_height_m - z) / LOW_DROP_M, 0.0, 1.0))
    far = float(np.clip((np.hypot(x, y) - 0.60) / 0.35, 0.0, 1.0))
    return azimuth, low, far


def predict_reach(
    measured: MeasuredTrials,
    speed_model: SpeedModel,
    subject_id: str,
    target_m: FloatArray,
    model: Model = "coordinated",
    params: EngineParams | None = None,
) -> Prediction:
    """Simulate ``subject_id`` reaching to ``target_m`` with ``model``."""
    p = params if params is not None else EngineParams()
    table = measured.table
    mine = np.flatnonzero(table["subject_id"].to_numpy() == subject_id)
    if mine.size == 0:
        known = ", ".join(sorted(table["subject_id"].unique()))
        raise PredictError(f"no reconstructed trials of subject {subject_id!r} (known: {known})")
    linkage = measured.linkages[subject_id]
    onsets = np.array([measured.q_rad[measured.movement(int(i)).start] for i in mine])
    q0 = np.median(onsets, axis=0)
    target = np.asarray(target_m, dtype=np.float64)
    ft0, _, image0, _ = task_jacobians(linkage, q0, target)
    eye_z = float(forward_kinematics(linkage, np.zeros(14))[0][EYE, 2])
    azimuth, low, far = target_factors(target, eye_z)
    # Movement time: least squares of the measured durations on hand travel.
    travel, duration = [], []
    for i in range(len(table)):
        sl = measured.movement(i)
        ft = measured.fingertip_m[sl]
        travel.append(np.linalg.norm(ft[-1] - ft[0]))
        duration.append(measured.time_s[sl.stop - 1] - measured.time_s[sl.start])
    coef = np.polyfit(np.asarray(travel), np.asarray(duration), 1)
    reach = float(np.linalg.norm(target - ft0))
    move_s = float(np.clip(np.polyval(coef, reach), 0.3, 3.0))
    dt = 1.0 / measured.sampling_hz
    n = round(move_s / dt) + 1
    weights = speed_model.weights(design(np.array([azimuth]), np.array([low]), np.array([far])))
    batch = SimulationBatch(
        q0_rad=q0[None], ft_des_m=minimum_jerk(ft0, target, n)[None],
        image_des=minimum_jerk(image0, np.zeros(2), n)[None], target_m=target[None],
        dt_s=np.array([dt]), n_samples=np.array([n]), weights=weights,
        joint_offset_m=linkage.joint_offset_m[None],
        landmark_offset_m=linkage.landmark_offset_m[None], limits_rad=linkage.limits_rad[None],
        joint_axis=linkage.joint_axis[None],
    )  # fmt: skip
    result = simulate(batch, model, p)
    q = result.q_rad[0, :n]
    ft_end = task_jacobians(linkage, q[-1], target)[0]
    return Prediction(np.arange(n, dtype=np.float64) * dt, q, target, azimuth, low, far, move_s,
                      int(result.flags[0]), float(np.linalg.norm(ft_end - target)))  # fmt: skip


def prediction_frame(pred: Prediction) -> pd.DataFrame:
    """The predicted angles as a table: time_s and the 14 joints in degrees (``*_deg``)."""
    frame = pd.DataFrame(np.rad2deg(pred.q_rad), columns=[f"{n}_deg" for n in JOINT_NAMES])
    frame.insert(0, "time_s", pred.time_s)
    return frame
