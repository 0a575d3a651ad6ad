"""biorbd (pyomeca) as an inverse-kinematics anchor: mocapik's linkage as a .bioMod, and its
extended-Kalman-filter marker IK.

One segment per joint, named after it, translated from its parent's frame by the joint's offset
and turning about the joint's axis; mocapik turns joint j by ``sign_j q_j`` about that axis, so
biorbd's coordinate j is ``sign_j q_j``. Every landmark but HPT (fixed in L: no information) is a
marker on its parent joint's segment. Numbers are written at full precision (``repr``).
"""

from __future__ import annotations

import locale
from pathlib import Path

import numpy as np

from mocapik.engine.scenarios import seated_start_posture
from mocapik.joints import JOINT_NAMES, LANDMARKS
from mocapik.linkage import (
    BASE,
    JOINT_AXIS,
    JOINT_AXIS_SIGN,
    JOINT_PARENT,
    LANDMARK_PARENT,
    Linkage,
)

AXES = "xyz"
MARKERS = tuple(name for name in LANDMARKS if name != "HPT")


def _v(values: np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in values)


def to_biomod(linkage: Linkage) -> str:
    """The linkage as a bioMod (version 4) text."""
    lines = ["version 4", ""]
    for j, name in enumerate(JOINT_NAMES):
        lines += [f"segment {name}"]
        if JOINT_PARENT[j] != BASE:
            lines += [f"    parent {JOINT_NAMES[int(JOINT_PARENT[j])]}"]
        lines += ["    RTinMatrix 0", f"    RT 0 0 0 xyz {_v(linkage.joint_offset_m[j])}",
                  f"    rotations {AXES[int(JOINT_AXIS[j])]}",
                  f"    rangesQ {_v(np.sort(JOINT_AXIS_SIGN[j] * linkage.limits_rad[j]))}",
                  "    mass 1", "    com 0 0 0", "    inertia", "        0.01 0 0",
                  "        0 0.01 0", "        0 0 0.01", "endsegment", ""]  # fmt: skip
    for name in MARKERS:
        i = LANDMARKS.index(name)
        lines += [f"marker {name}", f"    parent {JOINT_NAMES[int(LANDMARK_PARENT[i])]}",
                  f"    position {_v(linkage.landmark_offset_m[i])}", "endmarker", ""]  # fmt: skip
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
    out = model.markers(np.asarray(JOINT_AXIS_SIGN * q_rad, dtype=np.float64))  # type: ignore[attr-defined]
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
    start = biorbd.GeneralizedCoordinates(JOINT_AXIS_SIGN * seated_start_posture())
    kalman.setInitState(start, biorbd.GeneralizedVelocity(zeros),
                        biorbd.GeneralizedAcceleration(zeros))  # fmt: skip
    keep = [LANDMARKS.index(name) for name in MARKERS]
    out = np.empty((len(landmarks_m), len(JOINT_NAMES)))
    for k, frame in enumerate(np.asarray(landmarks_m)[:, keep]):
        kalman.reconstructFrame(model, [biorbd.NodeSegment(p) for p in frame], q, qdot, qddot)
        out[k] = JOINT_AXIS_SIGN * q.to_array()
    return out
