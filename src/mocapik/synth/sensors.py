"""Synthetic Flock-of-Birds records from true joint angles.

Five birds, as the data contract's example: 1 torso (on the back), 2 head (on top), 3 upper arm
(lateral), 4 forearm (near the wrist), 5 hand (dorsum). Birds are sampled one after another,
2 ms apart, at 100 Hz. Noise at the level the Flock of Birds specifies: 1.8 mm RMS position and
0.5 degree RMS orientation (vector norms; per axis divided by sqrt 3). Records are in the
transmitter frame (``p_L = R_tx_to_L p_tx + t``), with ``R_tx_bird = Rz(azimuth) Ry(elevation)
Rx(roll)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mocapik.body import SEGMENT_JOINT
from mocapik.joints import LANDMARKS
from mocapik.linkage import LANDMARK_PARENT, Linkage, joint_frames, landmark_frames_from_joints
from mocapik.synth.options import DIGITISING_SD_M

FloatArray = NDArray[np.float64]

BIRDS = {1: "torso", 2: "head", 3: "upper_arm", 4: "forearm", 5: "hand"}
LANDMARK_BIRD = {
    "HPT": None, "T1": 1, "SC": 1, "GH": 3, "EJC": 3, "WJC": 4, "FT": 5,
    "HNJ": 2, "EYE": 2, "TRL": 2, "TRR": 2,
}  # fmt: skip
BIRD_DELAY_S = 0.002
POSITION_NOISE_RMS_M = 0.0018
ORIENTATION_NOISE_RMS_DEG = 0.5
TRANSMITTER_ROT_TO_L = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
TRANSMITTER_POS_IN_L_M = np.array([-0.40, -0.60, 0.30])


@dataclass(frozen=True, eq=False)
class Mounting:
    """Where each bird sits on its segment: position [m] and rotation in the segment frame."""

    pos_in_segment_m: dict[int, FloatArray]
    rot_bird_to_segment: dict[int, FloatArray]


def draw_mounting(linkage: Linkage, rng: np.random.Generator, *, backward_torso: bool,
                  square: bool = False) -> Mounting:  # fmt: skip
    """Bird placements for one subject (a few cm and degrees of variation).

    ``backward_torso`` mounts the torso bird facing backward, so its azimuth sits near
    +-180 degrees and wraps: what a real back-mounted sensor does. ``square`` turns every
    bird so that its frame is the transmitter's at the zero posture: a static trial held there
    reads every angle near 0 (the same draws are made either way).
    """
    a = linkage.anthropometry
    nominal = {
        1: np.array([-0.12, 0.0, 0.75 * a.torso_m]),
        2: np.array([0.0, 0.0, 0.13 * a.stature_m / 1.75]),
        3: np.array([0.0, -0.05, -0.45 * a.upper_arm_m]),
        4: np.array([0.0, -0.02, -0.80 * a.forearm_m]),
        5: np.array([0.03, 0.0, -(a.forearm_m + 0.35 * a.hand_m)]),
    }
    pos = {b: p + rng.normal(0.0, 0.01, 3) for b, p in nominal.items()}
    rots = {}
    for bird in BIRDS:
        tilt = Rotation.from_rotvec(np.deg2rad(rng.normal(0.0, 8.0, 3)))
        if bird == 1 and backward_torso:
            tilt = tilt * Rotation.from_euler("z", 180.0, degrees=True)
        rots[bird] = tilt.as_matrix()
    if square:
        _, rot_zero = joint_frames(linkage, np.zeros(14))
        rots = {b: rot_zero[SEGMENT_JOINT[seg]].T @ TRANSMITTER_ROT_TO_L
                for b, seg in BIRDS.items()}  # fmt: skip
    return Mounting(pos, rots)


def landmark_table(
    linkage: Linkage,
    mounting: Mounting,
    rng: np.random.Generator,
    digitising_sd_m: float = DIGITISING_SD_M,
) -> list[tuple[str, int | None, FloatArray]]:
    """Each landmark in its bird's frame [m], digitised with ``digitising_sd_m`` of error."""
    rows: list[tuple[str, int | None, FloatArray]] = []
    for i, name in enumerate(LANDMARKS):
        bird = LANDMARK_BIRD[name]
        if bird is None:
            rows.append((name, None, np.zeros(3)))
            continue
        seg_joint = SEGMENT_JOINT[BIRDS[bird]]
        parent = int(LANDMARK_PARENT[i])
        in_parent = linkage.landmark_offset_m[i]
        if parent != seg_joint:
            # GH and HNJ are joint centres: fixed in the distal segment at the joint's origin;
            # EJC likewise belongs to the upper arm frame.
            in_parent = _landmark_in_joint_frame(linkage, name, seg_joint)
        local = mounting.rot_bird_to_segment[bird].T @ (in_parent - mounting.pos_in_segment_m[bird])
        rows.append((name, bird, local + rng.normal(0.0, digitising_sd_m, 3)))
    return rows


def _landmark_in_joint_frame(linkage: Linkage, name: str, joint: int) -> FloatArray:
    """A landmark's (constant) position in joint ``joint``'s frame, from the zero posture."""
    q = np.zeros(14)
    pos_j, rot_j = joint_frames(linkage, q)
    pos_l, _ = landmark_frames_from_joints(linkage, pos_j, rot_j)
    return np.asarray(rot_j[joint].T @ (pos_l[LANDMARKS.index(name)] - pos_j[joint]))


def bird_poses(
    linkage: Linkage, mounting: Mounting, q_rad: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """True bird poses in ``L`` for angles (T, 14): positions (T, 5, 3), rotations (T, 5, 3, 3)."""
    pos_j, rot_j = joint_frames(linkage, q_rad)
    pos = np.empty((q_rad.shape[0], len(BIRDS), 3))
    rot = np.empty((q_rad.shape[0], len(BIRDS), 3, 3))
    for k, bird in enumerate(BIRDS):
        j = SEGMENT_JOINT[BIRDS[bird]]
        pos[:, k] = pos_j[:, j] + rot_j[:, j] @ mounting.pos_in_segment_m[bird]
        rot[:, k] = rot_j[:, j] @ mounting.rot_bird_to_segment[bird]
    return pos, rot


def interpolate_q(time_s: FloatArray, q_rad: FloatArray, at_s: FloatArray) -> FloatArray:
    """Joint angles (T, 14) sampled at ``time_s`` linearly interpolated at ``at_s`` (M,)."""
    idx = np.clip(np.searchsorted(time_s, at_s) - 1, 0, len(time_s) - 2)
    frac = np.clip((at_s - time_s[idx]) / (time_s[idx + 1] - time_s[idx]), 0.0, 1.0)
    return q_rad[idx] + frac[:, None] * (q_rad[idx + 1] - q_rad[idx])


def records(
    linkage: Linkage,
    mounting: Mounting,
    time_s: FloatArray,
    q_rad: FloatArray,
    rng: np.random.Generator,
    *,
    noise: float = 1.0,
) -> FloatArray:
    """Raw rows ``(time_s, bird, x, y, z [m], azimuth, elevation, roll [rad])``, (T*5, 8).

    ``noise``: the tracker noise's scale (1: :data:`POSITION_NOISE_RMS_M` and
    :data:`ORIENTATION_NOISE_RMS_DEG`; 0: none).

    Bird b is sampled ``(b - 1) * BIRD_DELAY_S`` after the frame's nominal time; the true
    angles are interpolated to that instant. Positions and angles in the transmitter frame.
    """
    n_t, n_b = len(time_s), len(BIRDS)
    times = (time_s[:, None] + BIRD_DELAY_S * np.arange(n_b)[None]).reshape(-1)
    q_at = interpolate_q(time_s, q_rad, np.minimum(times, time_s[-1]))
    pos, rot = bird_poses(linkage, mounting, q_at)
    order = np.tile(np.arange(n_b), n_t)
    pos = pos[np.arange(len(times)), order]
    rot = rot[np.arange(len(times)), order]
    if noise:
        pos = pos + rng.normal(0.0, POSITION_NOISE_RMS_M * noise / np.sqrt(3), pos.shape)
        delta = Rotation.from_rotvec(
            np.deg2rad(rng.normal(0.0, ORIENTATION_NOISE_RMS_DEG * noise / np.sqrt(3),
                                  pos.shape))
        )
        rot = np.einsum("nij,njk->nik", rot, delta.as_matrix())
    pos_tx = (pos - TRANSMITTER_POS_IN_L_M) @ TRANSMITTER_ROT_TO_L  # R^T (p - t), row-wise
    rot_tx = np.einsum("ji,njk->nik", TRANSMITTER_ROT_TO_L, rot)
    euler = Rotation.from_matrix(rot_tx).as_euler("ZYX")  # azimuth, elevation, roll
    out = np.empty((len(times), 8))
    out[:, 0] = times
    out[:, 1] = order + 1
    out[:, 2:5] = pos_tx
    out[:, 5:8] = euler
    return out
