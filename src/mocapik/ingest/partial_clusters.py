"""Frames that see two of a cluster's markers: the pose fitted to them, the turn about them kept.

Three markers fix a cluster's pose; two fix all of it but the turn about the line through them.
A frame that sees only two (one marker of a 3-marker cluster hidden, as a hand's often is while
it grasps) was a gap, and a gap longer than ``ingest.max_gap_s`` set the trial aside. Between
frames whose rigid fits are more than :data:`INTERPOLATED_S` (which the cleaning interpolates)
and at most :data:`TWO_MARKER_SPAN_S` apart, such a frame takes the rotation interpolated
between those fits (slerp), turned by the least rotation that lays the two markers' reference
line along the line they are seen on, and the position that puts their midpoint where they
are seen: the two markers as seen, the turn about their line interpolated.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

TWO_MARKER_SPAN_S = 0.5  # longest stretch [s] between full fits that two markers bridge
# Shorter stretches are left to the cleaning's interpolation (ingest.max_gap_s's default, and
# its 1.5 samples of slack): smoother there than a fit to two markers a few cm apart.
INTERPOLATED_S = 0.05


def two_marker_poses(reference: FloatArray, current: FloatArray, quat: FloatArray,
                     pos: FloatArray, rms: FloatArray, time_s: FloatArray,
                     ) -> NDArray[np.int64]:  # fmt: skip
    """Fill, in place, the poses of frames that see exactly two of a cluster's markers.

    Args:
        reference: (C, K, 3) each cluster's markers at the reference posture [m], as
            :func:`mocapik.ingest.rigid.cluster_poses` takes them (NaN rows: padding).
        current: (T, C, K, 3) the markers per frame [m], NaN where not seen.
        quat: (T, C, 4) cluster_poses' quaternions (x, y, z, w); NaN rows of a frame with two
            markers seen are filled (see the module docstring).
        pos: (T, C, 3) its positions [m] (of the reference centroid), filled alike.
        rms: (T, C) its RMS residuals [m], filled alike (over the two markers).
        time_s: (T,) the frames' times [s].

    Returns:
        How many frames of each cluster were filled (C,).
    """
    filled = np.zeros(reference.shape[0], dtype=np.int64)
    known = np.asarray(np.isfinite(reference).all(axis=-1))  # (C, K): not padding
    seen = np.asarray(np.isfinite(current).all(axis=-1)) & known[None]
    centred = reference - np.nanmean(reference, axis=1, keepdims=True)
    for c in range(reference.shape[0]):
        fitted = np.flatnonzero(np.isfinite(quat[:, c, 0]))
        two = np.flatnonzero(~np.isfinite(quat[:, c, 0]) & (seen[:, c].sum(axis=1) == 2))
        if len(fitted) < 2 or not len(two):
            continue
        after = np.searchsorted(fitted, two)
        inside = (after > 0) & (after < len(fitted))
        at, after = two[inside], after[inside]
        prev, nxt = fitted[after - 1], fitted[after]
        span = time_s[nxt] - time_s[prev]
        period = float(np.median(np.diff(time_s))) if len(time_s) > 1 else 0.0
        near = (span > INTERPOLATED_S + 1.5 * period) & (span <= TWO_MARKER_SPAN_S)
        at, prev, nxt = at[near], prev[near], nxt[near]
        if len(at):
            _fill(centred[c], current[:, c], seen[:, c], quat[:, c], pos[:, c], rms[:, c],
                  time_s, at, prev, nxt)  # fmt: skip
            filled[c] = len(at)
    return filled


def _fill(centred: FloatArray, current: FloatArray, seen: NDArray[np.bool_], quat: FloatArray,
          pos: FloatArray, rms: FloatArray, time_s: FloatArray, at: NDArray[np.int64],
          prev: NDArray[np.int64], nxt: NDArray[np.int64]) -> None:  # fmt: skip
    """One cluster's frames ``at``, between its fits at ``prev`` and ``nxt``, filled in place."""
    from scipy.spatial.transform import Rotation

    w = (time_s[at] - time_s[prev]) / (time_s[nxt] - time_s[prev])
    start = Rotation.from_quat(quat[prev])
    turn = (start.inv() * Rotation.from_quat(quat[nxt])).as_rotvec()
    between = start * Rotation.from_rotvec(w[:, None] * turn)
    pair = np.array([np.flatnonzero(row) for row in seen[at]])  # (n, 2): the two seen
    a = centred[pair]  # (n, 2, 3) in the cluster's frame
    m = current[at[:, None], pair]  # (n, 2, 3) as seen
    u = between.apply(a[:, 1] - a[:, 0])
    v = m[:, 1] - m[:, 0]
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    axis = np.cross(u, v)
    sine = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(sine, np.sum(u * v, axis=1))
    lay = Rotation.from_rotvec(axis * np.where(sine > 0.0, angle / np.where(sine > 0.0, sine,
                                                                           1.0), 0.0)[:, None])
    rot = lay * between
    centre = rot.apply(a.mean(axis=1))
    pos[at] = m.mean(axis=1) - centre
    quat[at] = rot.as_quat()
    placed = np.stack([rot.apply(a[:, k]) for k in range(2)], axis=1) + pos[at][:, None]
    rms[at] = np.sqrt(np.mean((placed - m) ** 2, axis=(1, 2)))
