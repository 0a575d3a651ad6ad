"""Frames that see one or two of a cluster's markers: placed by them, the rest interpolated.

Three markers fix a cluster's pose. A frame that sees fewer (a 3-marker hand while it grasps,
a cluster half hidden by the table) was a gap, and a gap longer than ``ingest.max_gap_s`` set
the trial aside. Between frames whose rigid fits are more than :data:`INTERPOLATED_S` (which
the cleaning interpolates) and at most :data:`PARTIAL_SPAN_S` apart, such a frame takes the
rotation interpolated between those fits (slerp). With two markers seen, that rotation is turned
by the least rotation that lays their reference line along the line they are seen on, and the
position puts their midpoint where they are seen: the two markers as seen, the turn about
their line interpolated. With one, the position puts it where it is seen.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

PARTIAL_SPAN_S = 0.5  # longest stretch [s] between full fits that frames of 1-2 markers bridge
# Shorter stretches are left to the cleaning's interpolation (ingest.max_gap_s's default, and
# its 1.5 samples of slack): smoother there than a fit to markers a few cm apart.
INTERPOLATED_S = 0.05


def partial_poses(reference: FloatArray, current: FloatArray, quat: FloatArray,
                     pos: FloatArray, rms: FloatArray, time_s: FloatArray,
                     ) -> NDArray[np.int64]:  # fmt: skip
    """Fill, in place, the poses of frames that see one or two of a cluster's markers.

    Args:
        reference: (C, K, 3) each cluster's markers at the reference posture [m], as
            :func:`mocapik.ingest.rigid.cluster_poses` takes them (NaN rows: padding).
        current: (T, C, K, 3) the markers per frame [m], NaN where not seen.
        quat: (T, C, 4) cluster_poses' quaternions (x, y, z, w); NaN rows of a frame with one
            or two markers seen are filled (see the module docstring).
        pos: (T, C, 3) its positions [m] (of the reference centroid), filled alike.
        rms: (T, C) its RMS residuals [m], filled alike (over the markers seen: 0 for one).
        time_s: (T,) the frames' times [s].

    Returns:
        How many frames of each cluster were filled (C,).
    """
    filled = np.zeros(reference.shape[0], dtype=np.int64)
    known = np.asarray(np.isfinite(reference).all(axis=-1))  # (C, K): not padding
    seen = np.asarray(np.isfinite(current).all(axis=-1)) & known[None]
    centred = reference - np.nanmean(reference, axis=1, keepdims=True)
    period = float(np.median(np.diff(time_s))) if len(time_s) > 1 else 0.0
    for c in range(reference.shape[0]):
        fitted = np.isfinite(quat[:, c, 0])
        at, prev, nxt = between_known(fitted, ~fitted & seen[:, c].any(axis=1), time_s,
                                      INTERPOLATED_S + 1.5 * period, PARTIAL_SPAN_S)  # fmt: skip
        if len(at):
            _fill(centred[c], current[:, c], seen[:, c], quat[:, c], pos[:, c], rms[:, c],
                  time_s, at, prev, nxt)  # fmt: skip
            filled[c] = len(at)
    return filled


def between_known(known: NDArray[np.bool_], wanted: NDArray[np.bool_], time_s: FloatArray,
                  shortest_s: float, longest_s: float,
                  ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:  # fmt: skip
    """The frames ``wanted`` (T,) between two ``known`` (T,) frames, and those two frames.

    Only stretches whose known frames are more than ``shortest_s`` and at most ``longest_s``
    apart [s] (times ``time_s``, (T,)) count; frames before the first known frame or after the
    last have none. Returns the frames, and the known frame before and after each.
    """
    known_at = np.flatnonzero(known)
    wanted_at = np.flatnonzero(wanted)
    after = np.searchsorted(known_at, wanted_at)
    inside = (after > 0) & (after < len(known_at))
    at, after = wanted_at[inside], after[inside]
    prev, nxt = known_at[after - 1], known_at[after]
    span = time_s[nxt] - time_s[prev]
    keep = (span > shortest_s) & (span <= longest_s)
    return at[keep], prev[keep], nxt[keep]


def _fill(centred: FloatArray, current: FloatArray, seen: NDArray[np.bool_], quat: FloatArray,
          pos: FloatArray, rms: FloatArray, time_s: FloatArray, at: NDArray[np.int64],
          prev: NDArray[np.int64], nxt: NDArray[np.int64]) -> None:  # fmt: skip
    """One cluster's frames ``at`` (1 or 2 markers seen), filled in place.

    Between its fits at ``prev`` and ``nxt``.
    """
    from scipy.spatial.transform import Rotation

    w = (time_s[at] - time_s[prev]) / (time_s[nxt] - time_s[prev])
    start = Rotation.from_quat(quat[prev])
    turn = (start.inv() * Rotation.from_quat(quat[nxt])).as_rotvec()
    between = start * Rotation.from_rotvec(w[:, None] * turn)
    mine = seen[at]
    first = np.argmax(mine, axis=1)  # the seen markers (the same one twice if one is seen)
    last = mine.shape[1] - 1 - np.argmax(mine[:, ::-1], axis=1)
    a = np.stack([centred[first], centred[last]], axis=1)  # (n, 2, 3) in the cluster's frame
    m = np.stack([current[at, first], current[at, last]], axis=1)  # (n, 2, 3) as seen
    lay = np.zeros((len(at), 3))  # the least turn laying the pair's line along the seen one
    pair = first != last
    if pair.any():
        u = between[pair].apply(a[pair, 1] - a[pair, 0])
        v = m[pair, 1] - m[pair, 0]
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        axis = np.cross(u, v)
        sine = np.linalg.norm(axis, axis=1)
        angle = np.arctan2(sine, np.sum(u * v, axis=1))
        lay[pair] = axis * np.where(sine > 0.0, angle / np.where(sine > 0.0, sine, 1.0),
                                    0.0)[:, None]  # fmt: skip
    rot = Rotation.from_rotvec(lay) * between
    pos[at] = m.mean(axis=1) - rot.apply(a.mean(axis=1))
    quat[at] = rot.as_quat()
    placed = np.stack([rot.apply(a[:, k]) for k in range(2)], axis=1) + pos[at][:, None]
    rms[at] = np.sqrt(np.mean((placed - m) ** 2, axis=(1, 2)))
