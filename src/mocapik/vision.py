"""The visual task: the target's image coordinates in the eye frame, and their derivative.

The eye frame looks along +z (x right, y down; see :mod:`mocapik.linkage`). A target at
``p = (p_x, p_y, p_z)`` in the eye frame [m] has image coordinates ``p_v`` (dimensionless, times
the scale ``k``):

- ``"pinhole"``: Eq. 2 of Kim, Gillespie & Martin (2004), ``p_v = k / p_z [p_x, p_y]``.
  Undefined at or behind the eye plane (``p_z <= 0``), which is where the 90 degree targets of the
  seed study start from the home gaze (p_z about -8 cm), and badly scaled near it (|p_v| of 5.5-10
  at 75 degrees). Kept for fidelity to the paper and for the tests.
- ``"angular"`` (the default): azimuth/elevation of the line of sight,
  ``p_v = k [atan2(p_x, p_z), atan2(p_y, sqrt(p_x^2 + p_z^2))]``. Defined for every target not
  at the eye itself and not straight above or below it, bounded by ``k pi``, and equal to Eq. 2
  to first order near the line of sight (``atan(x) = x + O(x^3)``), so that weights and gains
  carry over. Its Jacobian stays well scaled over the whole right hemifield.
"""

from __future__ import annotations

from typing import Final, Literal

import numpy as np
from numpy.typing import NDArray

from mocapik.errors import MocapikError

FloatArray = NDArray[np.float64]
Projection = Literal["angular", "pinhole"]
PROJECTIONS: Final = ("angular", "pinhole")


class VisionError(MocapikError):
    """The visual task is undefined for the given target or projection."""


def _check(projection: str) -> None:
    if projection not in PROJECTIONS:
        raise VisionError(f"unknown projection {projection!r}; expected one of {PROJECTIONS}")


def image_coordinates(
    pos_target_in_eye_m: FloatArray, *, k: float = 1.0, projection: Projection = "angular"
) -> FloatArray:
    """Image coordinates of a target, shape (..., 2), from its eye-frame position (..., 3) [m].

    With ``"pinhole"``, a target at or behind the eye plane gives ``nan`` (Eq. 2 is undefined
    there); callers that need it defined use ``"angular"``.
    """
    _check(projection)
    p = np.asarray(pos_target_in_eye_m, dtype=np.float64)
    px, py, pz = p[..., 0], p[..., 1], p[..., 2]
    if projection == "pinhole":
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(pz > 0.0, 1.0 / np.where(pz > 0.0, pz, 1.0), np.nan)
        return k * np.stack([px * inv, py * inv], axis=-1)
    rho = np.hypot(px, pz)
    angles: FloatArray = np.stack([np.arctan2(px, pz), np.arctan2(py, rho)], axis=-1)
    return k * angles


def image_derivative(
    pos_target_in_eye_m: FloatArray, *, k: float = 1.0, projection: Projection = "angular"
) -> FloatArray:
    """D p_v / d p (eye frame), shape (..., 2, 3) in [1/m]; ``nan`` where undefined."""
    _check(projection)
    p = np.asarray(pos_target_in_eye_m, dtype=np.float64)
    px, py, pz = p[..., 0], p[..., 1], p[..., 2]
    out = np.zeros((*p.shape[:-1], 2, 3))
    if projection == "pinhole":
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(pz > 0.0, 1.0 / np.where(pz > 0.0, pz, 1.0), np.nan)
        out[..., 0, 0] = inv
        out[..., 0, 2] = -px * inv * inv
        out[..., 1, 1] = inv
        out[..., 1, 2] = -py * inv * inv
        return k * out
    rho2 = px * px + pz * pz
    rho = np.sqrt(rho2)
    r2 = rho2 + py * py
    with np.errstate(divide="ignore", invalid="ignore"):
        out[..., 0, 0] = pz / rho2
        out[..., 0, 2] = -px / rho2
        out[..., 1, 0] = -py * px / (rho * r2)
        out[..., 1, 1] = rho / r2
        out[..., 1, 2] = -py * pz / (rho * r2)
    return k * out
