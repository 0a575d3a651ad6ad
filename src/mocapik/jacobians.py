"""Analytic, batched Jacobians of the manual and visual tasks (Eq. 1-4).

For a revolute joint j with world axis ``a_j`` through ``o_j``, a point ``x`` fixed beyond it
moves at ``a_j x (x - o_j)`` per unit joint speed. For the visual task the eye moves and the
target is fixed in ``L``; the target's eye-frame position ``p = R_eye^T (t - e)`` then changes at
``-R_eye^T (a_j x (t - o_j))`` (the eye's translation and rotation combine into that one term),
and the chain rule through :func:`mocapik.vision.image_derivative` gives ``J_v``.

Shapes: ``q`` (..., 14) [rad]; ``J_m`` (..., 3, 14) [m/rad], zero columns for neck and head;
``J_v`` (..., 2, 14) [1/rad], zero columns for the arm.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapik.joints import N_JOINTS
from mocapik.linkage import (
    EYE,
    FT,
    LANDMARK_PARENT,
    HasGeometry,
    ancestors,
    joint_frames,
    landmark_frames_from_joints,
)
from mocapik.vision import Projection, image_coordinates, image_derivative

FloatArray = NDArray[np.float64]


def joint_axes_in_L(rot_joint_to_L: FloatArray, joint_axis: FloatArray) -> FloatArray:
    """Unit rotation axis of every joint in ``L``, shape (..., 14, 3).

    ``joint_axis`` (..., 14, 3): the linkage's axes, each fixed in the parent's frame and,
    being the axis of the joint's own rotation, the same coordinates in the joint's frame.
    """
    return np.asarray(np.einsum("...jab,...jb->...ja", rot_joint_to_L, joint_axis),
                      dtype=np.float64)  # fmt: skip


def point_jacobian(
    pos_joint_in_L_m: FloatArray,
    rot_joint_to_L: FloatArray,
    pos_point_in_L_m: FloatArray,
    parent: int,
    joint_axis: FloatArray,
) -> FloatArray:
    """Jacobian [m/rad] of a point fixed to joint ``parent``'s frame, shape (..., 3, 14).

    ``joint_axis`` (..., 14, 3): the linkage's joint axes (``Linkage.joint_axis``).
    """
    axes = joint_axes_in_L(rot_joint_to_L, joint_axis)
    jac = np.zeros((*pos_point_in_L_m.shape[:-1], 3, N_JOINTS))
    chain = list(ancestors(parent))
    lever = pos_point_in_L_m[..., None, :] - pos_joint_in_L_m[..., chain, :]
    jac[..., :, chain] = np.swapaxes(np.cross(axes[..., chain, :], lever), -1, -2)
    return jac


def manual_jacobian(linkage: HasGeometry, q: FloatArray) -> FloatArray:
    """``J_m``: fingertip (FT) velocity in ``L`` per joint speed, shape (..., 3, 14) [m/rad]."""
    pos_j, rot_j = joint_frames(linkage, q)
    pos_l, _ = landmark_frames_from_joints(linkage, pos_j, rot_j)
    return point_jacobian(pos_j, rot_j, pos_l[..., FT, :], int(LANDMARK_PARENT[FT]),
                          linkage.joint_axis)  # fmt: skip


def visual_task(
    linkage: HasGeometry,
    q: FloatArray,
    pos_target_in_L_m: FloatArray,
    *,
    k: float = 1.0,
    projection: Projection = "angular",
) -> tuple[FloatArray, FloatArray]:
    """Image coordinates ``p_v`` (..., 2) and ``J_v`` (..., 2, 14) [1/rad] of a target in ``L``.

    Args:
        linkage: the subject's linkage.
        q: joint angles [rad], shape (..., 14).
        pos_target_in_L_m: target position [m], shape (..., 3) or (3,).
        k: the spatial scale factor of Eq. 2.
        projection: ``"angular"`` (default) or ``"pinhole"`` (Eq. 2); see :mod:`mocapik.vision`.
    """
    _, _, image, jac_v = task_jacobians(linkage, q, pos_target_in_L_m, k=k, projection=projection)
    return image, jac_v


def task_jacobians(
    linkage: HasGeometry,
    q: FloatArray,
    pos_target_in_L_m: FloatArray,
    *,
    k: float = 1.0,
    projection: Projection = "angular",
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Both tasks from one forward-kinematics pass.

    Returns:
        fingertip position (..., 3) [m], ``J_m`` (..., 3, 14), image coordinates ``p_v``
        (..., 2) and ``J_v`` (..., 2, 14).
    """
    pos_j, rot_j = joint_frames(linkage, q)
    pos_l, rot_l = landmark_frames_from_joints(linkage, pos_j, rot_j)
    ft = pos_l[..., FT, :]
    jac_m = point_jacobian(pos_j, rot_j, ft, int(LANDMARK_PARENT[FT]), linkage.joint_axis)
    target = np.broadcast_to(np.asarray(pos_target_in_L_m, dtype=np.float64), ft.shape)
    rot_eye = rot_l[..., EYE, :, :]
    p_eye = np.einsum("...ji,...j->...i", rot_eye, target - pos_l[..., EYE, :])
    jac_target = point_jacobian(pos_j, rot_j, target, int(LANDMARK_PARENT[EYE]),
                                linkage.joint_axis)  # fmt: skip
    jac_eye = -np.einsum("...ji,...jk->...ik", rot_eye, jac_target)
    d_image = image_derivative(p_eye, k=k, projection=projection)
    return ft, jac_m, image_coordinates(p_eye, k=k, projection=projection), d_image @ jac_eye
