"""Ready-made batches of reaches: for the engine's tests, its benchmark and the demo.

Each trial starts from a seated posture (hand near the lap, gaze on a home target ahead at eye
level), and asks the fingertip to follow a minimum-jerk path to a target of the seed study's
layout (azimuth 0-90 degrees right, eye level or 50 cm lower, 60 or 95 cm from the H-point,
pulled inside the subject's reach) while the target's image moves to the centre of view.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapik.engine.params import SimulationBatch
from mocapik.jacobians import task_jacobians
from mocapik.joints import N_JOINTS, joint_index
from mocapik.linkage import Linkage, build_linkage, stack_geometry
from mocapik.trajectories import minimum_jerk

FloatArray = NDArray[np.float64]

SEATED_START_DEG = {
    "torso_extension": -5.0,
    "shoulder_flexion": 25.0,
    "shoulder_abduction": 10.0,
    "upperarm_axial_rotation": 20.0,
    "elbow_flexion": 80.0,
}


def seated_start_posture() -> FloatArray:
    """The start posture of the scenarios [rad], (14,)."""
    q = np.zeros(N_JOINTS)
    for name, deg in SEATED_START_DEG.items():
        q[joint_index(name)] = np.deg2rad(deg)
    return q


def reach_target(
    linkage: Linkage, *, azimuth_deg: float, low: bool, distance_m: float
) -> FloatArray:
    """A target of the seed layout in ``L`` [m] (azimuth positive to the subject's right)."""
    eye_height = linkage.anthropometry.torso_m + linkage.anthropometry.neck_m
    eye_height += linkage.anthropometry.eye_from_hnj_m[2]
    az = np.deg2rad(azimuth_deg)
    z = eye_height - (0.5 if low else 0.0)
    return np.array([distance_m * np.cos(az), -distance_m * np.sin(az), z])


def reach_batch(
    n_trials: int,
    *,
    seed: int = 0,
    duration_s: float = 1.0,
    rate_hz: float = 100.0,
    reach_fraction: float = 0.85,
) -> tuple[SimulationBatch, list[Linkage]]:
    """``n_trials`` reaches by subjects of random stature to random seed-layout targets.

    Targets farther from the shoulder than ``reach_fraction`` of the arm's length are pulled
    in along the shoulder-target line, so every trial is reachable.
    """
    rng = np.random.default_rng(seed)
    n_samples = round(duration_s * rate_hz) + 1
    statures = rng.uniform(1.55, 1.90, n_trials)
    linkages = [build_linkage(stature_m=s) for s in statures]
    q0 = np.repeat(seated_start_posture()[None], n_trials, axis=0)
    q0 += rng.normal(0.0, np.deg2rad(2.0), q0.shape)
    targets = np.empty((n_trials, 3))
    for i, lk in enumerate(linkages):
        target = reach_target(
            lk,
            azimuth_deg=15.0 * rng.integers(0, 7),
            low=bool(rng.integers(0, 2)),
            distance_m=float(rng.choice([0.60, 0.95])),
        )
        a = lk.anthropometry
        gh = np.array([0.0, 0.0, a.torso_m]) + np.asarray(a.sc_from_t1_m) + a.gh_from_sc_m
        reach = reach_fraction * (a.upper_arm_m + a.forearm_m + a.hand_m)
        offset = target - gh
        if np.linalg.norm(offset) > reach:
            target = gh + offset * reach / np.linalg.norm(offset)
        targets[i] = target
    geom = stack_geometry(linkages)
    ft0, _, image0, _ = task_jacobians(geom, q0, targets)
    ft_des = minimum_jerk(ft0, targets, n_samples)
    image_des = minimum_jerk(image0, np.zeros_like(image0), n_samples)
    rng_w = rng.uniform(0.5, 2.0, (n_trials, N_JOINTS))
    batch = SimulationBatch(
        q0_rad=q0,
        ft_des_m=ft_des,
        image_des=image_des,
        target_m=targets,
        dt_s=np.full(n_trials, 1.0 / rate_hz),
        n_samples=np.full(n_trials, n_samples),
        weights=rng_w,
        joint_offset_m=geom.joint_offset_m,
        landmark_offset_m=geom.landmark_offset_m,
        limits_rad=np.stack([lk.limits_rad for lk in linkages]),
        joint_axis=geom.joint_axis,
    )
    return batch, linkages
