"""The hip point from the trunk's motion: the point the torso cluster turns about.

The linkage's torso pivots at HPT, so over a subject's reaches the torso cluster's rigid motion
keeps one point fixed in both the cluster and the lab: ``R_t (p_c - c) + m_t = p`` for every
frame t (``R_t``, ``m_t`` the cluster's rigid fit to its reference, ``c`` the reference's
centroid). Both ``p_c`` and ``p`` are unknown: 3 T equations, 6 unknowns, linear least
squares (the functional joint centre of Gamage & Lasenby 2002, with the lab as the other
segment). It is determined only if the trunk turns about two axes or more; a trunk that barely
turns leaves it free along the axis it turns about, and nothing is estimated. Marker noise
enters the rotations, and so pulls the point toward the cluster (errors in the variables): for
an 8 cm cluster 45 cm above the hip, under 1 mm at an optical system's 0.3 mm per marker, 7 mm
at 1 mm (tests/test_pivot.py).

Pure functions on marker positions [m] in the lab frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.rigid import rigid_fit
from mocapik.linkage import turn_spread

FloatArray = NDArray[np.float64]

MIN_TURN_DEG = 5.0  # the trunk must turn at least this far, about two axes or more
MAX_RMS_M = 0.015  # a pivot the frames miss by more than this is no pivot [m]
STEP = 5  # every STEP-th frame: neighbours add no new rotation


@dataclass(frozen=True)
class Pivot:
    """The torso's pivot in the lab frame and how well the motion fixes it.

    Attributes:
        point_m: (3,) the pivot in the lab frame [m].
        rms_m: RMS distance [m] of the pivot, carried by each frame's fit, from ``point_m``.
        frames: frames used.
        turn_deg: the trunk's turn about its second-best determined axis [deg]: twice the SD
            of its turns along their second principal direction (a motion about one axis alone
            leaves the pivot free along that axis).
    """

    point_m: FloatArray
    rms_m: float
    frames: int
    turn_deg: float


def torso_pivot(paths: list[FloatArray]) -> Pivot | None:
    """The pivot of a cluster's motion over files, or None if the motion does not fix it.

    ``paths``: per file, the cluster's markers (T, K, 3) [m] in the lab frame, NaN where not
    seen; the reference is the first frame seeing every marker.
    """
    stacked = np.concatenate([p[::STEP] for p in paths if len(p)], axis=0)
    full = np.flatnonzero(np.all(np.isfinite(stacked), axis=(1, 2)))
    if len(full) < 10:
        return None
    reference = stacked[full[0]]
    rot, pos, _ = rigid_fit(reference, stacked)
    ok = np.all(np.isfinite(pos), axis=1)
    rot, pos = rot[ok], pos[ok]
    centre = reference.mean(axis=0)
    turn = float(np.degrees(2.0 * turn_spread(rot)[0][1]))
    if turn < MIN_TURN_DEG:
        return None
    # The fit carries a reference point x to pos + R_t (x - c): the pivot's reference point
    # p_c lands on the lab's p in every frame, R_t p_c - p = R_t c - pos.
    a = np.concatenate([rot, -np.broadcast_to(np.eye(3), rot.shape)], axis=2).reshape(-1, 6)
    b = (np.einsum("tij,j->ti", rot, centre) - pos).reshape(-1)
    x, *_ = np.linalg.lstsq(a, b, rcond=None)
    p_c, point = x[:3], x[3:]
    carried = pos + np.einsum("tij,j->ti", rot, p_c - centre)
    rms = float(np.sqrt(np.mean(np.sum((carried - point) ** 2, axis=1))))
    if not rms <= MAX_RMS_M:
        return None
    return Pivot(point, rms, len(rot), turn)

