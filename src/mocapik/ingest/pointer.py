"""Landmarks probed with a pointer (a digitising wand) in pointer trials (kind c3d-markers).

A landmark no marker sits on (a joint centre, the fingertip under a glove) is touched with the
tip of a pointer, a rigid wand of 3 or more markers whose tip's place is known in the wand's
own frame, while the subject holds still: a trial of ``kind = pointer`` in trials.csv, its
``landmark`` column naming the landmark touched. ``[markers.pointer]`` gives the wand:

    [markers.pointer]
    markers = ["WAND1", "WAND2", "WAND3", "WAND4"]
    shape_m = [[0.0, 0.0, 0.10], [0.03, 0.0, 0.16], [-0.03, 0.0, 0.22], [0.0, 0.03, 0.28]]
    tip_m = [0.0, 0.0, 0.0]          # the tip, in the frame of shape_m

and ``[markers.landmarks]`` marks the landmark ``{ pointer = true }``. In every frame of the
pointer trial (or its ``onset_s..offset_s``) the wand's pose comes from the rigid fit of
``shape_m`` to its markers, and the tip's place in the landmark's segment cluster frame from
that cluster's fit; the median over the frames is the landmark's offset, fixed from then on as
any landmark's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

POINTER_KEYS = ("markers", "shape_m", "tip_m")
MAX_PROBE_SPREAD_M = 0.005  # a tip that wanders more than this during the touch is flagged
MIN_PROBE_FRAMES = 5


@dataclass(frozen=True, eq=False)
class PointerSpec:
    """The wand: its markers, their places (K, 3) and its tip's (3,) in its own frame [m]."""

    markers: tuple[str, ...]
    shape_m: FloatArray
    tip_m: FloatArray


def _vector(value: Any) -> bool:
    return (isinstance(value, list) and len(value) == 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value))


def pointer_spec(table: Any, error: type[Exception]) -> PointerSpec:
    """[markers.pointer], checked; ``error`` is raised with the reason.

    Raises:
        error: not a table, an unknown key, fewer than 3 markers, or a shape that does not
            match them.
    """
    if not isinstance(table, dict):
        raise error("[markers.pointer] must be a table: markers, shape_m, tip_m")
    unknown = sorted(set(table) - set(POINTER_KEYS))
    if unknown:
        raise error(f"unknown key(s) {', '.join(unknown)} in [markers.pointer]; expected "
                    f"{', '.join(POINTER_KEYS)}")  # fmt: skip
    markers = table.get("markers")
    if not (isinstance(markers, list) and len(markers) >= 3
            and all(isinstance(m, str) for m in markers)):  # fmt: skip
        raise error(f"[markers.pointer].markers must list the wand's 3 or more markers, got "
                    f"{markers!r}")  # fmt: skip
    shape = table.get("shape_m")
    if not (isinstance(shape, list) and len(shape) == len(markers) and all(map(_vector, shape))):
        raise error(f"[markers.pointer].shape_m must give each of its {len(markers)} markers' "
                    "[x, y, z] in the wand's frame (metres)")  # fmt: skip
    tip = table.get("tip_m")
    if not _vector(tip):
        raise error("[markers.pointer].tip_m must be the tip's [x, y, z] in the wand's frame")
    shape_m = np.asarray(shape, dtype=np.float64)
    centred = shape_m - shape_m.mean(axis=0)
    if np.linalg.matrix_rank(centred, tol=1e-3) < 2:
        raise error("[markers.pointer].shape_m: the markers lie on a line; a rigid fit needs "
                    "3 or more not in line")  # fmt: skip
    return PointerSpec(tuple(markers), shape_m, np.asarray(tip, dtype=np.float64))


def probed_offset(wand_xyz: FloatArray, cluster_xyz: FloatArray, cluster_shape: FloatArray,
                  pointer: PointerSpec) -> tuple[FloatArray, float, int]:  # fmt: skip
    """Where the tip touched, in the cluster's bird frame, from one pointer trial.

    Args:
        wand_xyz: (T, K, 3) the wand's markers per frame [m] (NaN: not seen).
        cluster_xyz: (T, C, 3) the segment cluster's markers per frame [m].
        cluster_shape: (C, 3) the cluster at the reference posture [m]: the bird's frame is
            that posture's lab axes, its origin the shape's centroid.
        pointer: the wand.

    Returns:
        The offset (3,) [m] (the median over frames), the tip's spread (the median distance
        from that place) [m], and the number of frames used.
    """
    from mocapik.ingest.rigid import rigid_fit

    rot_w, pos_w, _ = rigid_fit(pointer.shape_m, wand_xyz)
    tip = pos_w + np.einsum("tij,j->ti", rot_w, pointer.tip_m - pointer.shape_m.mean(axis=0))
    rot_c, pos_c, _ = rigid_fit(cluster_shape, cluster_xyz)
    local = np.einsum("tji,tj->ti", rot_c, tip - pos_c)  # R^T (tip - origin)
    used = np.all(np.isfinite(local), axis=1)
    if used.sum() < MIN_PROBE_FRAMES:
        return np.full(3, np.nan), np.nan, int(used.sum())
    offset = np.median(local[used], axis=0)
    spread = float(np.median(np.linalg.norm(local[used] - offset, axis=1)))
    return np.asarray(offset), spread, int(used.sum())
