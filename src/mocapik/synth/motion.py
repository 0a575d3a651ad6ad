"""Synthetic reaches: the seed study's targets, paths, and the true joint angles.

Per trial (all times in [s]): a rest of ``REST_PRE_S`` (plus up to 0.1 s), the head starts, the
hand starts ``lead`` later (50-150 ms: the head leads), the hand moves for ``T_m`` (0.8 s for the
nearest to 1.5 s for the farthest hand travel) along a slightly curved path (a bow of 1-4 cm,
upward and outward) with an asymmetric bell-shaped speed (a regularised incomplete beta profile,
peak at 40 % of the movement), then rests ``REST_POST_S``. The gaze moves to the target along a
minimum-jerk image path lasting 60-80 % of ``T_m``. The joint angles come from the engine:
``coordinated`` truth = Eq. 9 with the subject's alpha and trial weights (which depend on the
target's height and eccentricity, and vary by subject and trial); ``noncoordinated`` truth = the
sequential law (the manual law drives torso and arm; neck and head alone track the target).
Neither equals a model the pipeline tests: their weights are estimated from the data, and they
are driven by the measured (noisy) paths.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import betainc

from mocapik.engine.integrate import simulate
from mocapik.engine.params import EngineParams, Model, SimulationBatch
from mocapik.jacobians import task_jacobians
from mocapik.linkage import stack_geometry
from mocapik.synth.population import Subject, trial_weights
from mocapik.trajectories import minimum_jerk

FloatArray = NDArray[np.float64]

AZIMUTHS_DEG = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
HEIGHTS = ("eye", "low")
DISTANCES_CM = (60.0, 95.0)
LOW_DROP_M = 0.50
HOME_DISTANCE_M = 1.5
RATE_HZ = 100.0
REST_PRE_S = 0.30
REST_POST_S = 0.40
SPEED_SHAPE = (2.2, 2.8)  # beta(a, b): peak speed at (a-1)/(a+b-2) = 40 % of the movement
BOW_M = (0.01, 0.04)
LEAD_S = (0.05, 0.15)
HEAD_FRACTION = (0.6, 0.8)


@dataclass(frozen=True)
class TrialSpec:
    """One trial of the schedule."""

    subject_id: str
    trial_id: str
    azimuth_deg: float
    height: str
    distance_cm: float
    repetition: int


def eye_height_m(subject: Subject) -> float:
    """Height of the eye above the H-point at the zero posture [m]."""
    a = subject.anthropometry
    return float(a.torso_m + a.neck_m + a.eye_from_hnj_m[2])


def target_in_L(subject: Subject, spec: TrialSpec) -> FloatArray:
    """The target [m] in ``L``: azimuth positive to the right, distance horizontal from HPT."""
    az = np.deg2rad(spec.azimuth_deg)
    d = spec.distance_cm / 100.0
    z = eye_height_m(subject) - (LOW_DROP_M if spec.height == "low" else 0.0)
    return np.array([d * np.cos(az), -d * np.sin(az), z])


def home_target_in_L(subject: Subject) -> FloatArray:
    """The home target [m]: mid-sagittal plane, eye level, straight ahead."""
    return np.array([HOME_DISTANCE_M, 0.0, eye_height_m(subject)])


def schedule(
    subjects: list[Subject], repetitions: int, rng: np.random.Generator
) -> list[TrialSpec]:
    """28 targets x ``repetitions`` per subject, in random order per subject."""
    specs = []
    for subject in subjects:
        cells = [
            (az, h, d, r)
            for r in range(1, repetitions + 1)
            for az in AZIMUTHS_DEG
            for h in HEIGHTS
            for d in DISTANCES_CM
        ]
        order = rng.permutation(len(cells))
        for k, idx in enumerate(order):
            az, h, d, r = cells[idx]
            specs.append(TrialSpec(subject.subject_id, f"T{k + 1:03d}", az, h, d, r))
    return specs


def _bell(tau: FloatArray) -> FloatArray:
    return np.asarray(betainc(SPEED_SHAPE[0], SPEED_SHAPE[1], np.clip(tau, 0.0, 1.0)))


@dataclass(frozen=True, eq=False)
class TrueMotion:
    """The generated truth of a batch of trials, padded to T samples.

    Attributes:
        q_rad: (n, T, 14); n_samples: (n,); time_s: (T,) from 0 at 100 Hz;
        onset_s, offset_s: hand movement start and end, (n,); target_m: (n, 3) in ``L``;
        flags: engine flags per trial; ft_error_end_m, gaze_error_end: (n,).
    """

    q_rad: FloatArray
    n_samples: NDArray[np.int64]
    time_s: FloatArray
    onset_s: FloatArray
    offset_s: FloatArray
    target_m: FloatArray
    flags: NDArray[np.int64]
    ft_error_end_m: FloatArray
    gaze_error_end: FloatArray


def generate_motion(
    subjects: list[Subject],
    specs: list[TrialSpec],
    rng: np.random.Generator,
    *,
    coordinated: bool,
    params: EngineParams | None = None,
    exact: bool = False,
) -> TrueMotion:
    """True joint angles of every trial (one engine call per subject: alpha is per subject)."""
    params = params if params is not None else EngineParams()
    by_id = {s.subject_id: s for s in subjects}
    n = len(specs)
    dt = 1.0 / RATE_HZ
    lead = rng.uniform(*LEAD_S, n)
    rest_pre = REST_PRE_S + rng.uniform(0.0, 0.1, n)
    head_frac = rng.uniform(*HEAD_FRACTION, n)
    bow = rng.uniform(*BOW_M, n)
    mt_noise = rng.normal(0.0, 0.04, n)
    end_scatter = rng.normal(0.0, 0.0015, (n, 3))
    q0 = np.empty((n, 14))
    targets = np.empty((n, 3))
    weights = np.empty((n, 14))
    for i, spec in enumerate(specs):
        subject = by_id[spec.subject_id]
        q0[i] = subject.start_q_rad + np.deg2rad(rng.normal(0.0, 1.0, 14)) * (np.arange(14) < 9)
        targets[i] = target_in_L(subject, spec)
        weights[i] = trial_weights(
            subject, low=spec.height == "low", eccentricity=spec.azimuth_deg / 90.0, rng=rng,
            exact=exact,
        )
    geom = stack_geometry([by_id[s.subject_id].linkage for s in specs])
    ft0, _, image0, _ = task_jacobians(geom, q0, targets)
    travel = np.linalg.norm(targets - ft0, axis=-1)
    move_s = 0.8 + 0.7 * np.clip((travel - 0.35) / 0.6, 0.0, 1.0) + mt_noise
    onset = rest_pre + lead
    offset = onset + move_s
    n_samples = np.ceil((offset + REST_POST_S) / dt).astype(np.int64) + 1
    t_max = int(n_samples.max())
    time_s = np.arange(t_max, dtype=np.float64) * dt
    # Fingertip path: straight line + bow, asymmetric bell speed.
    tau = (time_s[None, :] - onset[:, None]) / move_s[:, None]
    s = _bell(tau)
    end = targets + end_scatter
    line = end - ft0
    up = np.array([0.0, 0.0, 1.0])
    normal = up - (line @ up)[:, None] * line / np.sum(line * line, axis=-1, keepdims=True)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    ft_des = (
        ft0[:, None]
        + s[..., None] * line[:, None]
        + (bow[:, None, None] * np.sin(np.pi * s)[..., None] * normal[:, None])
    )
    # Gaze path: starts `lead` before the hand, minimum jerk in image space.
    head_on = rest_pre
    head_s = head_frac * move_s
    tau_h = np.clip((time_s[None, :] - head_on[:, None]) / head_s[:, None], 0.0, 1.0)
    sh = tau_h**3 * (10.0 - 15.0 * tau_h + 6.0 * tau_h**2)
    image_des = image0[:, None] * (1.0 - sh[..., None])
    q = np.empty((n, t_max, 14))
    flags = np.zeros(n, dtype=np.int64)
    for subject in subjects:
        rows = np.array([i for i, sp in enumerate(specs) if sp.subject_id == subject.subject_id])
        if rows.size == 0:
            continue
        batch = SimulationBatch(
            q0_rad=q0[rows],
            ft_des_m=ft_des[rows],
            image_des=image_des[rows],
            target_m=targets[rows],
            dt_s=np.full(rows.size, dt),
            n_samples=n_samples[rows],
            weights=weights[rows],
            joint_offset_m=geom.joint_offset_m[rows],
            landmark_offset_m=geom.landmark_offset_m[rows],
            limits_rad=np.repeat(subject.linkage.limits_rad[None], rows.size, axis=0),
        )
        model: Model = "coordinated" if coordinated else "sequential"
        p = EngineParams(**{**params.__dict__, "alpha": subject.alpha if coordinated else 1.0})
        result = simulate(batch, model, p)
        q[rows] = result.q_rad
        flags[rows] = result.flags
    last = n_samples - 1
    q_end = q[np.arange(n), last]
    ft_end, _, image_end, _ = task_jacobians(geom, q_end, targets)
    return TrueMotion(
        q_rad=q,
        n_samples=n_samples,
        time_s=time_s,
        onset_s=onset,
        offset_s=offset,
        target_m=targets,
        flags=flags,
        ft_error_end_m=np.linalg.norm(ft_end - targets, axis=-1),
        gaze_error_end=np.linalg.norm(image_end, axis=-1),
    )


__all__ = ["TrialSpec", "TrueMotion", "generate_motion", "minimum_jerk", "schedule"]
