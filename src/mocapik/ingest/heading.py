"""Following the pelvis's heading: a standing subject's turns taken off the recording.

The linkage's base (HPT) is fixed in ``L``, as a seated subject's pelvis is. A standing
subject turns the whole body about the vertical: in ``L`` that turn would be read as torso
axial rotation, and every lean would be split between flexion and lateral bend by the angle
turned. With ``follow_pelvis = "heading"`` ([markers] or [segments]), each frame is turned
about the vertical through HPT by the pelvis's heading change since the reference posture,
so the linkage's base faces where the pelvis faces; the pelvis's tilt and obliquity stay in
the recording (a lean stays a lean from the vertical).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

FOLLOW_PELVIS = ("none", "heading")


def heading_rad(forward: FloatArray, up: FloatArray) -> FloatArray:
    """The heading [rad] of ``forward`` (T, 3) about the unit vertical ``up`` (3,), unwrapped.

    Measured from the horizontal axis nearest the lab's first axis not along ``up``; NaN
    where ``forward`` is not finite (unwrapped over the rest).
    """
    basis = np.eye(3)[int(np.argmin(np.abs(up)))]
    e1 = basis - (basis @ up) * up
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    angle = np.arctan2(forward @ e2, forward @ e1)
    seen = np.isfinite(angle)
    if seen.any():
        angle[seen] = np.unwrap(angle[seen])
    return np.asarray(angle, dtype=np.float64)


def turns_back(heading: FloatArray, reference: float, up: FloatArray) -> FloatArray:
    """(T, 3, 3) rotations about ``up`` by ``reference - heading``: each frame faced back.

    NaN where the heading is (a frame without the pelvis is a gap).
    """
    from scipy.spatial.transform import Rotation

    out = np.full((len(heading), 3, 3), np.nan)
    seen = np.isfinite(heading)
    if seen.any():
        turn = (reference - heading[seen])[:, None] * up[None]
        out[seen] = Rotation.from_rotvec(turn).as_matrix()
    return out


def turned_note(heading: FloatArray, reference: float) -> str:
    """The trial's note: how far the pelvis turned, taken off."""
    change = np.degrees(np.abs(heading - reference))
    change = change[np.isfinite(change)]
    largest = float(change.max()) if change.size else 0.0
    return (f"pelvis heading followed: turns of up to {largest:.1f} degrees about the vertical "
            "taken off (follow_pelvis = \"heading\")")  # fmt: skip
