"""The 14-DOF torso-arm-neck-head linkage and its batched forward kinematics.

Conventions (used by every module):
- Lab frame ``L``: origin at the H-point (HPT), x forward, y left, z up, right-handed.
- Each joint has a frame; at the zero posture every joint frame is parallel to ``L``.
  ``rot_joint_to_L[..., j]`` maps vectors in joint j's frame (after its rotation) to ``L``;
  ``pos_joint_in_L_m[..., j]`` is the joint's origin (a point on its axis) in ``L``.
- A joint rotates about a fixed unit axis of its parent's frame, by the right-hand rule,
  ``R_j = R_parent @ Rot(axis_j, q_j)`` (``Linkage.joint_axis``). The template's axes are signed
  coordinate axes (:data:`TEMPLATE_AXES`); a subject's axial rotations turn about its own
  segments' long axes (:func:`segment_axes`), so a subject whose arm hangs off vertical turns
  the upper arm about GH-EJC, not about the template's vertical.
- The eye frame looks along its +z axis, x to the subject's right, y down (the camera
  convention of visual servoing, Hashimoto 1999): at the zero posture z_eye = +x_L,
  x_eye = -y_L, y_eye = -z_L.
- Shapes: ``q`` is ``(..., 14)`` in [rad], any leading batch shape; positions come out as
  ``(..., 11, 3)`` in [m] and rotations as ``(..., 11, 3, 3)``, landmark order
  :data:`mocapik.joints.LANDMARKS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from mocapik.anthropometry import Anthropometry, from_stature
from mocapik.errors import MocapikError
from mocapik.joints import JOINT_NAMES, LANDMARKS, LIMITS_RAD, N_JOINTS

FloatArray = NDArray[np.float64]

BASE = -1  # parent index of joints and landmarks fixed in L

# Parent joint of each joint, and its rotation axis in the parent's frame: (coordinate, sign).
JOINT_PARENT = np.array([BASE, 0, 1, 2, 3, 4, 5, 6, 7, 2, 9, 10, 11, 12])
JOINT_AXIS = np.array([1, 0, 2, 2, 0, 1, 0, 2, 1, 1, 2, 1, 0, 2])
JOINT_AXIS_SIGN = np.array([-1.0, -1, 1, 1, -1, -1, -1, 1, -1, -1, 1, -1, -1, 1])
# Joint frame each landmark is fixed to (HPT is fixed in L).
LANDMARK_PARENT = np.array([BASE, 2, 2, 4, 7, 8, 8, 10, 13, 13, 13])
# Signed unit axis of each joint in its parent's frame (= L at the zero posture), (14, 3).
TEMPLATE_AXES = np.zeros((N_JOINTS, 3))
TEMPLATE_AXES[np.arange(N_JOINTS), JOINT_AXIS] = JOINT_AXIS_SIGN
TEMPLATE_AXES.setflags(write=False)
# The axial rotations whose segment two landmarks span (from, to): the axis is the unit vector
# from -> to at the zero posture (the template's own segments lie along its coordinate axes, so
# there the two agree). head_axial_rotation keeps the template's vertical: no two landmarks
# span the head's long axis (HNJ to the vertex); neck_horizontal is named, as the contract
# names it, by the plane the gaze turns in, not by the neck's axis.
LONG_AXIS_JOINTS: dict[int, tuple[str, str]] = {
    2: ("HPT", "T1"),  # torso_axial_rotation: the trunk, hip point to T1
    7: ("EJC", "GH"),  # upperarm_axial_rotation: the humerus (ISB: about GH-elbow centre)
}
ROT_EYE_TO_HEAD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

EYE = LANDMARKS.index("EYE")
FT = LANDMARKS.index("FT")
# The landmark at each joint's origin (joints 0-2 pivot at HPT, the neck at T1, ...).
JOINT_ORIGIN_LANDMARK = np.array(
    [LANDMARKS.index(n) for n in ("HPT", "HPT", "HPT", "SC", "SC", "GH", "GH", "GH", "EJC",
                                  "T1", "T1", "HNJ", "HNJ", "HNJ")])  # fmt: skip


class LinkageError(MocapikError):
    """Bad input to the linkage: wrong shape of q, unknown landmark, bad limits."""


class HasGeometry(Protocol):
    """Anything with a linkage's geometry arrays; leading batch axes allowed (one per trial)."""

    @property
    def joint_offset_m(self) -> FloatArray:
        """Joint origins in their parents' frames [m], (..., 14, 3)."""

    @property
    def landmark_offset_m(self) -> FloatArray:
        """Landmarks in their parent joints' frames [m], (..., 11, 3)."""

    @property
    def landmark_rot_to_parent(self) -> FloatArray:
        """Landmark frame rotations in their parents' frames, (..., 11, 3, 3)."""

    @property
    def joint_axis(self) -> FloatArray:
        """Unit rotation axes in the parents' frames, (..., 14, 3)."""


class Geometry(NamedTuple):
    """Geometry arrays of one or many linkages (batched: one subject per trial)."""

    joint_offset_m: FloatArray
    landmark_offset_m: FloatArray
    landmark_rot_to_parent: FloatArray
    joint_axis: FloatArray


def stack_geometry(linkages: list[Linkage]) -> Geometry:
    """The geometry of several linkages stacked along a new axis 0."""
    return Geometry(
        np.stack([lk.joint_offset_m for lk in linkages]),
        np.stack([lk.landmark_offset_m for lk in linkages]),
        np.stack([lk.landmark_rot_to_parent for lk in linkages]),
        np.stack([lk.joint_axis for lk in linkages]),
    )


@dataclass(frozen=True, eq=False)
class Linkage:
    """One subject's linkage: geometry in [m], limits in [rad].

    Attributes:
        anthropometry: what the geometry was built from.
        joint_offset_m: origin of joint j in its parent's frame, shape (14, 3).
        landmark_offset_m: landmark in its parent joint's frame, shape (11, 3).
        landmark_rot_to_parent: rotation of each landmark frame in its parent's, (11, 3, 3).
        limits_rad: lower and upper joint limits, shape (14, 2).
        joint_axis: each joint's unit rotation axis in its parent's frame, (14, 3)
            (:func:`segment_axes`; the template's by default).
    """

    anthropometry: Anthropometry
    joint_offset_m: FloatArray
    landmark_offset_m: FloatArray
    landmark_rot_to_parent: FloatArray
    limits_rad: FloatArray = field(default_factory=lambda: LIMITS_RAD.copy())
    joint_axis: FloatArray = field(default_factory=lambda: TEMPLATE_AXES.copy())

    def __post_init__(self) -> None:
        for name, shape in (
            ("joint_offset_m", (N_JOINTS, 3)),
            ("landmark_offset_m", (len(LANDMARKS), 3)),
            ("landmark_rot_to_parent", (len(LANDMARKS), 3, 3)),
            ("limits_rad", (N_JOINTS, 2)),
            ("joint_axis", (N_JOINTS, 3)),
        ):
            value = np.array(getattr(self, name), dtype=np.float64)
            if value.shape != shape:
                raise LinkageError(f"{name} must have shape {shape}, got {value.shape}")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if not np.allclose(np.linalg.norm(self.joint_axis, axis=1), 1.0, atol=1e-9):
            raise LinkageError("joint_axis must hold unit vectors, one per joint")
        bad = np.flatnonzero(self.limits_rad[:, 0] >= self.limits_rad[:, 1])
        if bad.size:
            raise LinkageError(
                "lower limit must be below upper limit for "
                + ", ".join(JOINT_NAMES[i] for i in bad)
            )

    @property
    def eye_offset_m(self) -> FloatArray:
        """The cyclopean eye in the head frame [m], shape (3,)."""
        return np.asarray(self.landmark_offset_m[EYE], dtype=np.float64)


def build_linkage(
    anthropometry: Anthropometry | None = None,
    *,
    stature_m: float = 1.75,
    limits_rad: FloatArray | None = None,
) -> Linkage:
    """The linkage of a subject with the given anthropometry (default: scaled from stature)."""
    a = anthropometry if anthropometry is not None else from_stature(stature_m)
    rots = np.repeat(np.eye(3)[None], len(LANDMARKS), axis=0)
    rots[EYE] = ROT_EYE_TO_HEAD
    limits = LIMITS_RAD.copy() if limits_rad is None else np.asarray(limits_rad)
    if a.zero_posture_m is not None:
        zero = np.asarray(a.zero_posture_m)
        joint_offset, landmark_offset = offsets_from_zero_posture(zero)
        return Linkage(a, joint_offset, landmark_offset, rots, limits, segment_axes(zero))
    t1 = np.array([0.0, 0.0, a.torso_m])
    sc = t1 + np.asarray(a.sc_from_t1_m)
    gh = np.asarray(a.gh_from_sc_m)
    elbow = np.array([0.0, 0.0, -a.upper_arm_m])
    wrist = np.array([0.0, 0.0, -a.forearm_m])
    tip = np.array([0.0, 0.0, -(a.forearm_m + a.hand_m)])
    hnj = np.array([0.0, 0.0, a.neck_m])
    tr_left = np.asarray(a.tragion_from_hnj_m)
    tr_right = tr_left * np.array([1.0, -1.0, 1.0])
    zero = np.zeros(3)
    joint_offset = np.array(
        [zero, zero, zero, sc, zero, gh, zero, zero, elbow, t1, zero, hnj, zero, zero]
    )
    landmark_offset = np.array(
        [zero, t1, sc, gh, elbow, wrist, tip, hnj, np.asarray(a.eye_from_hnj_m), tr_left, tr_right]
    )
    return Linkage(
        anthropometry=a,
        joint_offset_m=joint_offset,
        landmark_offset_m=landmark_offset,
        landmark_rot_to_parent=rots,
        limits_rad=limits,
    )


def offsets_from_zero_posture(landmarks_m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Joint and landmark offsets of the linkage whose zero posture puts the landmarks there.

    At the zero posture every joint frame is parallel to ``L``, so each offset is the difference
    of two positions in ``L``: a joint's origin (the landmark at it,
    :data:`JOINT_ORIGIN_LANDMARK`) minus its parent's, a landmark minus its parent joint's origin.

    Args:
        landmarks_m: (11, 3) landmark positions in ``L`` [m] at the zero posture.

    Returns:
        ``joint_offset_m`` (14, 3) and ``landmark_offset_m`` (11, 3), as :class:`Linkage` has.
    """
    x = np.asarray(landmarks_m, dtype=np.float64)
    origin = x[JOINT_ORIGIN_LANDMARK]  # (14, 3)
    parent_origin = np.where((JOINT_PARENT == BASE)[:, None], 0.0,
                             origin[np.maximum(JOINT_PARENT, 0)])  # fmt: skip
    landmark_base = np.where((LANDMARK_PARENT == BASE)[:, None], 0.0,
                             origin[np.maximum(LANDMARK_PARENT, 0)])  # fmt: skip
    return origin - parent_origin, x - landmark_base


def segment_axes(landmarks_m: FloatArray) -> FloatArray:
    """Each joint's unit axis (14, 3) for the subject whose zero posture puts the landmarks there.

    The axial rotations (:data:`LONG_AXIS_JOINTS`) turn about their segment's long axis, as
    ISB defines axial rotation (the humerus about GH to the elbow's centre); the flexions and
    bends keep the template's axes (L's y and x at the zero posture), which a segment a few
    degrees off vertical leaves within those degrees of perpendicular to it. The template's
    own segments lie along its axes, so for it this gives :data:`TEMPLATE_AXES` exactly.

    Args:
        landmarks_m: (11, 3) landmarks in ``L`` [m] at the zero posture.
    """
    x = np.asarray(landmarks_m, dtype=np.float64)
    axes = TEMPLATE_AXES.copy()
    for j, (start, end) in LONG_AXIS_JOINTS.items():
        vec = x[LANDMARKS.index(end)] - x[LANDMARKS.index(start)]
        norm = float(np.linalg.norm(vec))
        if not norm > 0.0 or not np.isfinite(norm):
            raise LinkageError(f"{JOINT_NAMES[j]}: {start} and {end} coincide; no long axis")
        axes[j] = vec / norm
    return axes


def zero_posture(linkage: HasGeometry) -> FloatArray:
    """The landmarks in ``L`` at the zero posture [m], (11, 3) (or batched like the geometry)."""
    batch = np.shape(linkage.joint_offset_m)[:-2]
    pos, _ = forward_kinematics(linkage, np.zeros((*batch, N_JOINTS)))
    return pos


def axis_rotation(axis: FloatArray, angle_rad: FloatArray) -> FloatArray:
    """Rotation matrices about unit axes (..., 3) by ``angle_rad`` (...), shape (..., 3, 3).

    Rodrigues' formula, ``R = c I + s [u]x + (1 - c) u u^T``; the axis and angle broadcast.
    """
    u = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle_rad, dtype=np.float64)
    c, s = np.cos(angle)[..., None, None], np.sin(angle)[..., None, None]
    cross = np.zeros((*u.shape[:-1], 3, 3))
    cross[..., 0, 1], cross[..., 0, 2] = -u[..., 2], u[..., 1]
    cross[..., 1, 0], cross[..., 1, 2] = u[..., 2], -u[..., 0]
    cross[..., 2, 0], cross[..., 2, 1] = -u[..., 1], u[..., 0]
    outer = u[..., :, None] * u[..., None, :]
    return np.asarray(c * np.eye(3) + s * cross + (1.0 - c) * outer)


def _check_q(q: FloatArray) -> FloatArray:
    q = np.asarray(q, dtype=np.float64)
    if q.ndim < 1 or q.shape[-1] != N_JOINTS:
        raise LinkageError(f"q must have shape (..., {N_JOINTS}), got {q.shape}")
    return q


def _apply(rot: FloatArray, vec: FloatArray) -> FloatArray:
    return np.asarray(np.einsum("...ab,...b->...a", rot, vec), dtype=np.float64)


def joint_frames(linkage: HasGeometry, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Pose of every joint frame in ``L``.

    Args:
        linkage: the subject's linkage.
        q: joint angles in [rad], shape (..., 14).

    Returns:
        ``pos_joint_in_L_m`` (..., 14, 3) in [m] and ``rot_joint_to_L`` (..., 14, 3, 3).
    """
    q = _check_q(q)
    batch = q.shape[:-1]
    pos = np.empty((*batch, N_JOINTS, 3))
    rot = np.empty((*batch, N_JOINTS, 3, 3))
    for j in range(N_JOINTS):
        local = axis_rotation(linkage.joint_axis[..., j, :], q[..., j])
        parent = JOINT_PARENT[j]
        if parent == BASE:
            pos[..., j, :] = linkage.joint_offset_m[..., j, :]
            rot[..., j, :, :] = local
        else:
            rot_parent = rot[..., parent, :, :]
            offset = linkage.joint_offset_m[..., j, :]
            pos[..., j, :] = pos[..., parent, :] + _apply(rot_parent, offset)
            rot[..., j, :, :] = rot_parent @ local
    return pos, rot


def landmark_frames_from_joints(
    linkage: HasGeometry, pos_joint_in_L_m: FloatArray, rot_joint_to_L: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Landmark poses from joint poses: (..., 11, 3) in [m] and (..., 11, 3, 3)."""
    batch = pos_joint_in_L_m.shape[:-2]
    pos = np.empty((*batch, len(LANDMARKS), 3))
    rot = np.empty((*batch, len(LANDMARKS), 3, 3))
    for i, parent in enumerate(LANDMARK_PARENT):
        if parent == BASE:
            pos[..., i, :] = linkage.landmark_offset_m[..., i, :]
            rot[..., i, :, :] = linkage.landmark_rot_to_parent[..., i, :, :]
        else:
            r = rot_joint_to_L[..., parent, :, :]
            offset = linkage.landmark_offset_m[..., i, :]
            pos[..., i, :] = pos_joint_in_L_m[..., parent, :] + _apply(r, offset)
            rot[..., i, :, :] = r @ linkage.landmark_rot_to_parent[..., i, :, :]
    return pos, rot


def forward_kinematics(linkage: HasGeometry, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Every landmark frame in ``L``.

    Args:
        linkage: the subject's linkage.
        q: joint angles in [rad], shape (..., 14).

    Returns:
        ``pos_landmark_in_L_m`` (..., 11, 3) in [m] and ``rot_landmark_to_L`` (..., 11, 3, 3),
        landmark order :data:`mocapik.joints.LANDMARKS`.
    """
    pos, rot = joint_frames(linkage, q)
    return landmark_frames_from_joints(linkage, pos, rot)


NECK_HEAD = (9, 10, 11, 12, 13)  # the joints between the torso frame and the head frame


def head_in_torso(q: FloatArray, joint_axis: FloatArray) -> FloatArray:
    """The head frame's rotation in the torso frame (joint 2's), (..., 3, 3).

    It depends on the neck and head angles and the joints' axes (``joint_axis`` (..., 14, 3),
    a linkage's), not on the offsets: the quantity the head's landmarks and bird determine when
    one direction of the neck-head chain is not observed.
    """
    q = _check_q(q)
    axes = np.asarray(joint_axis, dtype=np.float64)
    rot = np.broadcast_to(np.eye(3), (*q.shape[:-1], 3, 3))
    for j in NECK_HEAD:
        rot = rot @ axis_rotation(axes[..., j, :], q[..., j])
    return rot


def head_in_torso_quaternion(q: FloatArray, joint_axis: FloatArray) -> FloatArray:
    """:func:`head_in_torso` as unit quaternions (..., 4), (w, x, y, z).

    The product of the neck and head joints' half-angle quaternions: a few operations per
    sample where the matrices' product is five stacked 3 x 3 products (slow in numpy).
    """
    q = _check_q(q)
    axes = np.broadcast_to(np.asarray(joint_axis, dtype=np.float64), (*q.shape[:-1], 14, 3))
    w, x, y, z = (np.ones(q.shape[:-1]), *np.zeros((3, *q.shape[:-1])))
    for j in NECK_HEAD:
        c, s = np.cos(0.5 * q[..., j]), np.sin(0.5 * q[..., j])
        u0, u1, u2 = s * axes[..., j, 0], s * axes[..., j, 1], s * axes[..., j, 2]
        w, x, y, z = (w * c - x * u0 - y * u1 - z * u2, w * u0 + x * c + y * u2 - z * u1,
                      w * u1 - x * u2 + y * c + z * u0, w * u2 + x * u1 - y * u0 + z * c)
    return np.stack([w, x, y, z], axis=-1)


def quaternion_angle_rad(quat_a: FloatArray, quat_b: FloatArray) -> FloatArray:
    """Angle [rad] of the rotation between unit quaternions (..., 4), (...).

    ``2 atan2(|a* b|'s vector part, |its scalar|)``: accurate for small angles too, where
    :func:`rotation_angle_rad`'s ``arccos`` of the trace loses half the digits.
    """
    a, b = np.asarray(quat_a, dtype=np.float64), np.asarray(quat_b, dtype=np.float64)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    w = aw * bw + ax * bx + ay * by + az * bz
    v0 = aw * bx - ax * bw - ay * bz + az * by
    v1 = aw * by + ax * bz - ay * bw - az * bx
    v2 = aw * bz - ax * by + ay * bx - az * bw
    return np.asarray(2.0 * np.arctan2(np.sqrt(v0 * v0 + v1 * v1 + v2 * v2), np.abs(w)))


def vector_angle_rad(a: FloatArray, b: FloatArray) -> FloatArray:
    """Angle [rad] between vectors (..., 3) and (..., 3), (...).

    NaN where either is zero or not finite.
    """
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.einsum("...i,...i->...", a, b) / (np.linalg.norm(a, axis=-1)
                                                   * np.linalg.norm(b, axis=-1))  # fmt: skip
    return np.asarray(np.arccos(np.clip(cos, -1.0, 1.0)))


def rotation_angle_rad(rot_a: FloatArray, rot_b: FloatArray) -> FloatArray:
    """Angle [rad] of the rotation taking ``rot_a`` to ``rot_b`` (both (..., 3, 3)), (...)."""
    trace = np.einsum("...ji,...ji->...", rot_a, rot_b)
    return np.asarray(np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0)))


def mean_rotation(rot: FloatArray) -> FloatArray:
    """The chordal mean over axis 0 of rotations (N, ..., 3, 3), shape (..., 3, 3).

    The mean matrix (NaN samples left out) projected onto the rotations.
    """
    u, _, vt = np.linalg.svd(np.nanmean(rot, axis=0))
    fix = np.ones((*u.shape[:-2], 3))
    fix[..., 2] = np.sign(np.linalg.det(u @ vt))  # a rotation, not a reflection
    return np.asarray(np.einsum("...ij,...j,...jk->...ik", u, fix, vt))


def turns_from_mean(rot: FloatArray) -> FloatArray:
    """Each rotation's turn (N, 3) [rad] from the chordal mean of rotations (N, 3, 3).

    The rotation vector of ``rot[n] @ mean.T``, in the frame the rotations map to.
    """
    from scipy.spatial.transform import Rotation  # only the calibration's checks need it

    mean = mean_rotation(rot)
    return np.asarray(Rotation.from_matrix(np.einsum("nij,kj->nik", rot, mean)).as_rotvec())


def turn_spread(rot: FloatArray) -> tuple[FloatArray, FloatArray]:
    """How rotations (N, 3, 3) spread about their chordal mean.

    Returns the standard deviations [rad] (3,) of their turns from the mean (rotation
    vectors) along the principal directions, largest first, and those directions (3, 3), rows.
    """
    turns = turns_from_mean(rot)
    _, sd, vt = np.linalg.svd(turns - turns.mean(axis=0), full_matrices=False)
    return sd / np.sqrt(max(len(turns) - 1, 1)), vt


def ancestors(parent: int) -> tuple[int, ...]:
    """Joints that move a frame fixed to joint ``parent``, root first."""
    chain: list[int] = []
    j = int(parent)
    while j != BASE:
        chain.append(j)
        j = int(JOINT_PARENT[j])
    return tuple(reversed(chain))
