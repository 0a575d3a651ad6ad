"""Joint-velocity laws of the seed paper, in plain numpy (explicit matrices, batched).

``J_m`` (..., 3, 14), ``J_v`` (..., 2, 14), ``w_inv`` (..., 14) the diagonal of ``W^-1`` (zeros
lock joints), task velocity commands ``pm_cmd`` (..., 3) and ``pv_cmd`` (..., 2) (desired
velocity plus CLIK feedback). Returned ``qdot`` is (..., 14) [rad/s].

Every pseudo-inverse is the W-weighted one of Eq. 5, so ``N = I - J_m+ J_m`` is the
W-orthogonal projector onto the null space of ``J_m`` and the secondary term is

    [J_v N]+ = W^-1 N^T J_v^T (J_v N W^-1 N^T J_v^T)^-1 = N W^-1 J_v^T (J_v N W^-1 J_v^T)^-1,

(because ``N W^-1`` is symmetric and N idempotent), which lies in the range of N: the
secondary task never disturbs the fingertip (property 1), and ``N [J_v N]+ = [J_v N]+`` is why
Eq. 8 simplifies to Eq. 9 (property 2).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapik.engine.pinv import null_space_projector, weighted_pinv

FloatArray = NDArray[np.float64]


def _apply(mat: FloatArray, vec: FloatArray) -> FloatArray:
    return np.asarray(np.einsum("...ij,...j->...i", mat, vec), dtype=np.float64)


def task_law(
    jac: FloatArray,
    w_inv: FloatArray,
    p_cmd: FloatArray,
    *,
    threshold: float = 0.0,
    lambda_max: float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """Eq. 5 for one task: ``qdot = J+ p_cmd``; also returns the manipulability."""
    pinv, manip = weighted_pinv(jac, w_inv, threshold=threshold, lambda_max=lambda_max)
    return _apply(pinv, p_cmd), manip


def coordinated_law(
    jac_m: FloatArray,
    jac_v: FloatArray,
    w_inv: FloatArray,
    pm_cmd: FloatArray,
    pv_cmd: FloatArray,
    *,
    alpha: float = 1.0,
    threshold_m: float = 0.0,
    lambda_max_m: float = 0.0,
    threshold_v: float = 0.0,
    lambda_max_v: float = 0.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Eq. 9: ``J_m+ pm + alpha [J_v N]+ (pv - J_v J_m+ pm)``.

    Returns:
        ``qdot`` (..., 14), the manipulability of ``J_m`` and that of ``J_v N`` (...,).
    """
    pinv_m, manip_m = weighted_pinv(jac_m, w_inv, threshold=threshold_m, lambda_max=lambda_max_m)
    qdot_m = _apply(pinv_m, pm_cmd)
    proj = null_space_projector(jac_m, pinv_m)
    jvn = jac_v @ proj
    # [J_v N]+ in the W metric. Without damping J_v N W^-1 N^T J_v^T = J_v N W^-1 J_v^T; with
    # damping N is not exactly idempotent and the second form is used: it stays symmetric
    # positive semi-definite, and the compiled kernel never has to form N.
    wn = w_inv[..., :, None] * np.swapaxes(jvn, -1, -2)
    a = jvn @ (w_inv[..., :, None] * np.swapaxes(jac_v, -1, -2))
    manip_v = np.sqrt(np.maximum(np.linalg.det(a), 0.0))
    if threshold_v:
        ratio = manip_v / threshold_v
        lam2 = np.where(ratio < 1.0, lambda_max_v**2 * (1.0 - ratio**2), 0.0)
        a = a + lam2[..., None, None] * np.eye(2)
    pinv_vn = wn @ np.linalg.inv(a)
    residual = pv_cmd - _apply(jac_v, qdot_m)
    return qdot_m + alpha * _apply(pinv_vn, residual), manip_m, manip_v


def coordinated_law_eq8(
    jac_m: FloatArray,
    jac_v: FloatArray,
    w_inv: FloatArray,
    pm_cmd: FloatArray,
    pv_cmd: FloatArray,
) -> FloatArray:
    """Eq. 8 as printed (with the leading N and ``J_v qdot = pv``), undamped, for tests."""
    pinv_m, _ = weighted_pinv(jac_m, w_inv)
    proj = null_space_projector(jac_m, pinv_m)
    jvn = jac_v @ proj
    pinv_vn, _ = weighted_pinv(jvn, w_inv)
    qdot_m = _apply(pinv_m, pm_cmd)
    return qdot_m + _apply(proj @ pinv_vn, pv_cmd - _apply(jac_v, qdot_m))
