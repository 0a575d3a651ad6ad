"""Smooth reference paths used by the simulator's tests, the benchmark and the predictor."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def minimum_jerk(start: FloatArray, end: FloatArray, n_samples: int) -> FloatArray:
    """Minimum-jerk path (Flash & Hogan 1985) from ``start`` to ``end`` (..., d), (..., n, d).

    ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` over ``n_samples`` equally spaced instants,
    both ends included; zero velocity and acceleration at both ends.
    """
    tau = np.linspace(0.0, 1.0, n_samples)
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    start = np.asarray(start, dtype=np.float64)[..., None, :]
    end = np.asarray(end, dtype=np.float64)[..., None, :]
    return start + s[:, None] * (end - start)
