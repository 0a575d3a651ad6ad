"""The head's turn at a held static trial, from where the reaches put the head-neck joint.

A landmark placed at an offset from the head's markers (Plug-in Gait's HNJ, 9 cm below them)
has its offset turned with the head at a static held in another posture
(:func:`mocapik.ingest.held_posture.turned_offsets`). The head's held angles are solved
against the template's head, whose zero is a convention: a subject whose eye-to-tragion line
departs from the template's by 19 degrees had the offsets turned 19 degrees wrong, HNJ 3 cm
off on the head, and the reaches fitted at 3.6 mm median residual against 0.98 with a
zero-posture static. Nothing in the static tells the head's zero; the reaches tell where its
pivot is: the neck is rigid, so the head-neck joint keeps its distance from T1 while the head
turns. The head's held turn about its own left-right axis is taken where HNJ, placed at it,
keeps that distance steadiest over the reaches.

Pure functions on arrays.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

SEARCH_DEG = 60.0  # the head's turn is searched this far either side of the solved one
STEP_DEG = 2.5  # on this grid first, then to 0.01 degree between the best point's neighbours
# The reaches show the pivot where HNJ's distance from T1 spreads this much more [m] at the
# search's ends than at its steadiest; otherwise (a head held still on the neck) the solved
# turn stays.
MIN_SHOWN_M = 1e-3
MAX_SAMPLES = 5000  # of the reaches' samples, evenly strided: the SD needs no more
MIN_SAMPLES = 50  # fewer where HNJ, T1 and the head's bird are all seen: the solved turn stays


def neck_spread_m(turn_rad: FloatArray, hnj_m: FloatArray, t1_m: FloatArray,
                  carry: FloatArray, offset_L: FloatArray, head_rot: FloatArray) -> FloatArray:
    """The SD [m] of HNJ's distance from T1 over the reaches, per head turn (K,) [rad].

    Args:
        turn_rad: (K,) turns about the head's left-right axis at the static (``head_rot``'s y
            column) added to ``head_rot``.
        hnj_m: (N, 3) HNJ in ``L`` over the reaches' samples, placed with its offset as it
            was at the static (in ``L``'s axes, not turned).
        t1_m: (N, 3) T1 at the same samples.
        carry: (N, 3, 3) how a displacement at the static moves with HNJ's bird in each
            sample (the bird's rotation there times its held one's transpose).
        offset_L: (3,) HNJ's offset from its markers, meant in the head's axes at zero.
        head_rot: (3, 3) the head's frame at the static, solved.
    """
    # Rodrigues: a turn by t about u is I + sin(t) [u]x + (1 - cos(t)) [u]x^2, so HNJ's vector
    # from T1 is p0 + sin(t) p1 + (1 - cos(t)) p2 in every sample: memory as the samples.
    cross = np.cross(np.eye(3), head_rot[:, 1])  # [u]x: row i is e_i x u
    turned = head_rot @ offset_L
    p0 = hnj_m - t1_m + np.einsum("nij,j->ni", carry, turned - offset_L)
    p1 = np.einsum("nij,j->ni", carry, cross @ turned)
    p2 = np.einsum("nij,j->ni", carry, cross @ cross @ turned)
    turns = np.asarray(turn_rad, dtype=np.float64)
    return np.array([np.nanstd(np.linalg.norm(p0 + np.sin(t) * p1 + (1.0 - np.cos(t)) * p2,
                                              axis=1)) for t in turns])  # fmt: skip


def steadiest_neck_turn(hnj_m: FloatArray, t1_m: FloatArray, carry: FloatArray,
                        offset_L: FloatArray, head_rot: FloatArray) -> float:  # fmt: skip
    """The turn [rad] to add to the head's solved one about its left-right axis, or 0.0.

    The turn within :data:`SEARCH_DEG` at which HNJ keeps its distance from T1 steadiest over
    the reaches (:func:`neck_spread_m`, arguments as there, over at most :data:`MAX_SAMPLES`
    of their samples where all are seen); 0.0 where the reaches do not show it
    (:data:`MIN_SHOWN_M`, :data:`MIN_SAMPLES`), or where the steadiest is at the search's end.
    """
    seen = (np.all(np.isfinite(hnj_m), axis=1) & np.all(np.isfinite(t1_m), axis=1)
            & np.all(np.isfinite(carry), axis=(1, 2)))  # fmt: skip
    if int(seen.sum()) < MIN_SAMPLES:
        return 0.0
    stride = -(-int(seen.sum()) // MAX_SAMPLES)
    hnj_m, t1_m, carry = hnj_m[seen][::stride], t1_m[seen][::stride], carry[seen][::stride]
    grid = np.radians(np.arange(-SEARCH_DEG, SEARCH_DEG + STEP_DEG / 2, STEP_DEG))
    spread = neck_spread_m(grid, hnj_m, t1_m, carry, offset_L, head_rot)
    if not np.all(np.isfinite(spread)):
        return 0.0
    best = int(np.argmin(spread))
    if best in (0, len(grid) - 1) or min(spread[0], spread[-1]) - spread[best] < MIN_SHOWN_M:
        return 0.0
    from scipy.optimize import minimize_scalar  # loaded already by the held solve

    fit = minimize_scalar(lambda t: float(neck_spread_m(np.array([t]), hnj_m, t1_m, carry,
                                                        offset_L, head_rot)[0]),
                          bounds=(grid[best - 1], grid[best + 1]), method="bounded",
                          options={"xatol": np.radians(0.01)})  # fmt: skip
    return float(fit.x)
