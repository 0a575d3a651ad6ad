"""The pelvis markers of an optical trial, completed where the seat and thighs hide them.

A seated subject's thighs and the table hide the ASIS markers often. Each frame places HPT (and,
with ``follow_pelvis``, the heading) for every cluster at once, so a frame without the pelvis
is a gap in every cluster, and such frames join the clusters' own short gaps into ones too long
to fill. The pelvis moves least of all segments on a seat: a frame missing one of the four
markers is completed by a rigid fit of the other three, and frames missing more, between seen
ones at most :data:`PELVIS_BRIDGE_S` apart, by linear interpolation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.partial_clusters import between_known
from mocapik.ingest.problems import Repair
from mocapik.ingest.rigid import rigid_fit

FloatArray = NDArray[np.float64]

PELVIS_BRIDGE_S = 0.2  # longest stretch [s] between frames that see the pelvis, bridged


def pelvis_completed(pelvis: FloatArray, shape: FloatArray | None, time_s: FloatArray,
                     notes: list[str]) -> FloatArray:  # fmt: skip
    """The four pelvis markers (T, 4, 3) [m], completed (see the module docstring).

    ``shape``: their reference positions (4, 3), or None (no fit). Frames that see all four keep
    them as measured; NaN where neither way places them. A bridge is noted (a Repair of the
    file, sensor 0).
    """
    seen = np.all(np.isfinite(pelvis), axis=(1, 2))
    if seen.all():
        return pelvis
    out = pelvis.copy()
    if shape is not None:
        rot, pos, _ = rigid_fit(shape, pelvis[~seen])
        out[~seen] = pos[:, None] + np.einsum("tij,kj->tki", rot, shape - shape.mean(axis=0))
    bridged = _bridged(out, time_s, PELVIS_BRIDGE_S)
    n = int(np.sum(np.isnan(out[:, 0, 0]) & np.isfinite(bridged[:, 0, 0])))
    if n:
        notes.append(Repair(f"pelvis: {n} frame(s) with fewer than 3 of its markers seen "
                            f"interpolated (stretches up to {PELVIS_BRIDGE_S:g} s)", sensor=0,
                            kind="pelvis_bridged", number=n))  # fmt: skip
    return bridged


def _bridged(points: FloatArray, time_s: FloatArray, longest_s: float) -> FloatArray:
    """``points`` (T, K, 3) with frames not seen bridged, at times ``time_s`` (T,) [s].

    A frame not seen between seen frames at most ``longest_s`` apart is interpolated linearly
    between them; other frames are left as they are.
    """
    seen = np.all(np.isfinite(points), axis=(1, 2))
    at, prev, nxt = between_known(seen, ~seen, time_s, -np.inf, longest_s)
    if not len(at):
        return points
    w = ((time_s[at] - time_s[prev]) / (time_s[nxt] - time_s[prev]))[:, None, None]
    out = points.copy()
    out[at] = (1.0 - w) * points[prev] + w * points[nxt]
    return out
