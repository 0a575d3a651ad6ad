"""Targets written in another length unit than the dataset's: the scale every miss shares.

A lab whose trackers log inches may measure its targets in centimetres. Every reach of the
subject then misses its listed target by the same factor (the targets lie 2.54 times as far
from HPT, L's origin, as the fingertips end), and each trial alone reads as out of reach.
"""

from __future__ import annotations

import numpy as np

from mocapik.ingest.spec import METRES_PER_UNIT

MIN_MISSES = 3  # fewer missed reaches show no pattern
SHARED_SPREAD = 1.3  # the misses' largest ratio over their smallest, at most
UNIT_MATCH = 1.2  # the shared ratio within this factor of a unit's


def unit_slip(ratios: list[float], declared: str) -> str | None:
    """The length unit the targets seem to be in, where every missed reach says the same.

    ``ratios``: each missed reach's distance from HPT of its listed target over that of the
    fingertip's end; ``declared``: [units].length. None without a shared scale that a unit
    mocapik knows explains.
    """
    r = np.asarray([v for v in ratios if np.isfinite(v) and v > 0])
    if len(r) < MIN_MISSES or r.max() / r.min() > SHARED_SPREAD:
        return None
    scale = float(np.median(r))  # listed / true = declared metres per unit / the targets'
    for unit, metres in METRES_PER_UNIT.items():
        if unit != declared and abs(np.log(METRES_PER_UNIT[declared] / metres / scale)) < np.log(
                UNIT_MATCH):  # fmt: skip
            return unit
    return None
