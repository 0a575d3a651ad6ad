"""Weighted pseudo-inverse (Eq. 5), its damped variant, and the null-space projector.

Batched over any leading shape: ``J`` is (..., m, n), ``w`` the positive diagonal of ``W``,
(..., n). ``W^-1`` is applied as ``w_inv = 1 / w``; a zero in ``w_inv`` locks that joint (an
infinite weight), which is how a subsystem law keeps the other subsystem's joints still.

Damping (singularity robustness, Nakamura & Hanafusa 1986, J. Dyn. Sys. Meas. Control
108:163-171): with ``A = J W^-1 J^T`` and the weighted manipulability ``m = sqrt(det A)``,

    J+ = W^-1 J^T (A + lambda^2 I)^-1,   lambda^2 = lambda_max^2 (1 - (m / m_0)^2) if m < m_0,
                                         0 otherwise,

so the pseudo-inverse is exact away from singularities and bounded near them. Weights are
normalised to a geometric mean of one over the joints that move, so the damping threshold does
not depend on the arbitrary scale of ``W`` (Eq. 5 itself does not).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def normalised_inverse_weights(w: FloatArray, active: NDArray[np.bool_]) -> FloatArray:
    """``1 / w`` for active joints (0 for locked ones), scaled to geometric mean 1, (..., n)."""
    w = np.asarray(w, dtype=np.float64)
    active = np.broadcast_to(active, w.shape)
    log_w = np.where(active, np.log(np.where(active, w, 1.0)), 0.0)
    count = np.maximum(active.sum(axis=-1, keepdims=True), 1)
    scale = np.exp(log_w.sum(axis=-1, keepdims=True) / count)
    return np.where(active, scale / np.where(active, w, 1.0), 0.0)


def damping_squared(
    manipulability: FloatArray, *, threshold: float, lambda_max: float
) -> FloatArray:
    """Nakamura-Hanafusa damping ``lambda^2`` from the manipulability ``m`` (any shape)."""
    ratio = np.asarray(manipulability, dtype=np.float64) / threshold
    return np.where(ratio < 1.0, lambda_max**2 * (1.0 - ratio**2), 0.0)


def weighted_pinv(
    jac: FloatArray,
    w_inv: FloatArray,
    *,
    threshold: float = 0.0,
    lambda_max: float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """Damped weighted pseudo-inverse ``W^-1 J^T (J W^-1 J^T + lambda^2 I)^-1``.

    Args:
        jac: (..., m, n).
        w_inv: diagonal of ``W^-1``, (..., n); zeros lock joints.
        threshold: manipulability ``m_0`` below which damping starts (0: never damp).
        lambda_max: damping factor at ``m = 0``.

    Returns:
        ``J+`` (..., n, m) and the manipulability ``sqrt(det(J W^-1 J^T))`` (...,).
    """
    jw = jac * w_inv[..., None, :]
    a = jw @ np.swapaxes(jac, -1, -2)
    manip = np.sqrt(np.maximum(np.linalg.det(a), 0.0))
    lam2 = damping_squared(manip, threshold=threshold, lambda_max=lambda_max) if threshold else 0.0
    a = a + np.asarray(lam2)[..., None, None] * np.eye(jac.shape[-2])
    return np.swapaxes(jw, -1, -2) @ np.linalg.inv(a), manip


def null_space_projector(jac: FloatArray, jac_pinv: FloatArray) -> FloatArray:
    """``I - J+ J``, shape (..., n, n); W-orthogonal when ``J+`` is the W-weighted inverse."""
    n = jac.shape[-1]
    return np.eye(n) - jac_pinv @ jac
