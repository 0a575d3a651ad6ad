"""biorbd (pyomeca) as an inverse-kinematics anchor: mocapik's linkage as a .bioMod, and its
extended-Kalman-filter marker IK.

One segment per joint, named after it, turning about its own z: segment j's frame is mocapik's
joint frame j turned by ``C_j``, a rotation carrying z onto the joint's axis ``u_j`` (any unit
vector: a subject's axes follow its segments). Then ``Rot(u_j, q) = C_j Rot(z, q) C_j^T``, so
segment j sits in its parent's at ``C_p^T C_j``, translated by ``C_p^T`` times the joint's
offset, and biorbd's coordinate j is mocapik's ``q_j``. Every landmark but HPT (fixed in L: no
information) is a marker on its parent joint's segment, at ``C_j^T`` times its offset. Numbers
are written at full precision (``repr``).
"""

from __future__ import annotations

import locale
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mocapik.engine.scenarios import seated_start_posture
from mocapik.joints import JOINT_NAMES, LANDMARKS
from mocapik.linkage import (
    BASE,
    JOINT_PARENT,
    LANDMARK_PARENT,
    Linkage,
)
from mocapik.osim import z_onto

MARKERS = tuple(name for name in LANDMARKS if name != "HPT")


def _v(values: np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in values)


def _z_onto_matrices(linkage: Linkage) -> np.ndarray:
    """``C_j`` (14, 3, 3): each carries z onto joint j's axis."""
    return np.stack([Rotation.from_euler("XYZ", z_onto(u)).as_matrix() for u in linkage.joint_axis])


def to_biomod(linkage: Linkage) -> str:
    """The linkage as a bioMod (version 4) text."""
    turn = _z_onto_matrices(linkage)
    lines = ["version 4", ""]
    for j, name in enumerate(JOINT_NAMES):
        lines += [f"segment {name}"]
        parent = int(JOINT_PARENT[j])
        to_parent = np.eye(3) if parent == BASE else turn[parent].T
        if parent != BASE:
            lines += [f"    parent {JOINT_NAMES[parent]}"]
        rot, shift = to_parent @ turn[j], to_parent @ linkage.joint_offset_m[j]
        lines += ["    RTinMatrix 1", "    RT",
                  *(f"        {_v(rot[r])} {float(shift[r])!r}" for r in range(3)),
                  "        0 0 0 1", "    rotations z",
                  f"    rangesQ {_v(linkage.limits_rad[j])}",
                  "    mass 1", "    com 0 0 0", "    inertia", "        0.01 0 0",
                  "        0 0.01 0", "        0 0 0.01", "endsegment", ""]  # fmt: skip
    for name in MARKERS:
        i = LANDMARKS.index(name)
        lines += [f"marker {name}", f"    parent {JOINT_NAMES[int(LANDMARK_PARENT[i])]}",
                  f"    position {_v(turn[LANDMARK_PARENT[i]].T @ linkage.landmark_offset_m[i])}",
                  "endmarker", ""]  # fmt: skip
    return "\n".join(lines)


def load(linkage: Linkage, folder: Path) -> object:
    """A biorbd Model of the linkage (written to ``folder``/model.bioMod).

    biorbd's reader sets the process's locale to "C" and leaves it so, which turns Python's
    default text encoding to ASCII for everything after it (a test worker's later tests read
    UTF-8 files): the locale is put back.
    """
    import biorbd

    path = Path(folder) / "model.bioMod"
    path.write_text(to_biomod(linkage))
    saved = locale.setlocale(locale.LC_ALL)
    try:
        return biorbd.Model(str(path))
    finally:
        locale.setlocale(locale.LC_ALL, saved)


def markers(model: object, q_rad: np.ndarray) -> np.ndarray:
    """biorbd's marker positions (M, 3) [m] at mocapik's angles ``q_rad`` (14,)."""
    out = model.markers(np.asarray(q_rad, dtype=np.float64))  # type: ignore[attr-defined]
    return np.array([m.to_array() for m in out])


def solve(model: object, landmarks_m: np.ndarray, rate_hz: float) -> np.ndarray:
    """Joint angles (T, 14) [rad] of landmark paths (T, 11, 3) by biorbd's Kalman marker IK.

    Starts from the seated posture mocapik's and OpenSim's solvers start from.
    """
    import biorbd

    kalman = biorbd.KalmanReconsMarkers(model, biorbd.KalmanParam(frequency=int(rate_hz)))
    # Built from a model, these vectors are Eigen's uninitialised memory: now and then NaN,
    # which the filter then carries through every frame (one fresh-clone run in six). Zeros.
    zeros = np.zeros(len(JOINT_NAMES))
    q = biorbd.GeneralizedCoordinates(zeros)
    qdot = biorbd.GeneralizedVelocity(zeros)
    qddot = biorbd.GeneralizedAcceleration(zeros)
    start = biorbd.GeneralizedCoordinates(seated_start_posture())
    kalman.setInitState(start, biorbd.GeneralizedVelocity(zeros),
                        biorbd.GeneralizedAcceleration(zeros))  # fmt: skip
    keep = [LANDMARKS.index(name) for name in MARKERS]
    out = np.empty((len(landmarks_m), len(JOINT_NAMES)))
    for k, frame in enumerate(np.asarray(landmarks_m)[:, keep]):
        kalman.reconstructFrame(model, [biorbd.NodeSegment(p) for p in frame], q, qdot, qddot)
        out[k] = q.to_array()
    return out
