"""The CLIK simulation compiled with numba: the algorithm of :mod:`~mocapik.engine.reference`.

Per trial-step it computes forward kinematics by multiplying only the two columns an
elementary rotation changes, the 3x9 fingertip and 2x8 image Jacobians (the other columns are
zero), and Eq. 9 through the 3x3 and 2x2 systems

    A = J_m W^-1 J_m^T,  B = J_m W^-1 J_v^T,  C = J_v W^-1 J_v^T,  M = C - B^T A^-1 B,
    qdot = W^-1 J_m^T A^-1 pm + alpha (W^-1 J_v^T - W^-1 J_m^T A^-1 B) M^-1 (pv - J_v qdot_m),

so the 14x14 projector ``N`` is never formed (``J_v N W^-1 J_v^T = M``). Trials run one after
another on one core, without the GIL; parallelism is the caller's (threads per model,
processes per chunk of trials).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

from mocapik.linkage import EYE, FT, JOINT_PARENT, ROT_EYE_TO_HEAD

FloatArray = NDArray[np.float64]

_PARENT = np.ascontiguousarray(JOINT_PARENT, dtype=np.int64)
_ROT_EYE = np.ascontiguousarray(ROT_EYE_TO_HEAD)
_MANUAL_COLS = np.arange(9, dtype=np.int64)  # q1-q3, qm4-qm9: the fingertip's chain
_VISUAL_COLS = np.array([0, 1, 2, 9, 10, 11, 12, 13], dtype=np.int64)  # the eye's chain
_FT_PARENT = 8
_EYE_PARENT = 13

MODEL_MANUAL, MODEL_VISUAL, MODEL_COORDINATED, MODEL_SEQUENTIAL = 0, 1, 2, 3
PROJ_ANGULAR, PROJ_PINHOLE = 0, 1
# Flag bits, as in mocapik.engine.params.Flag (numba cannot use the enum).
_DAMPED, _SPEED, _ERRCLAMP, _TASK, _NONFINITE, _LIMIT = 1, 2, 4, 8, 16, 32


@nb.njit(cache=True)
def _identity(x: float) -> float:
    return x


def prepare_numba() -> None:
    """Do numba's once-per-process set-up now (0.3-0.5 s on the 2-core machine).

    The first compiled call in a process, cached or not, loads every typing and lowering
    registry; later calls load only their own machine code. A process that forks workers after
    this call hands the set-up down to them.
    """
    _identity(0.0)


@nb.njit(cache=True, inline="always")
def _axis_cross(rot, pos, jax, j, p0, p1, p2):  # type: ignore[no-untyped-def]
    """``a_j x (p - o_j)``: the velocity of point p per unit speed of joint j.

    ``a_j = R_j u_j``: the axis ``u_j`` (``jax`` (14, 3)) is fixed in the parent's frame and, as
    the axis of the joint's own rotation, has the same coordinates in the joint's frame.
    """
    a0 = rot[j, 0, 0] * jax[j, 0] + rot[j, 0, 1] * jax[j, 1] + rot[j, 0, 2] * jax[j, 2]
    a1 = rot[j, 1, 0] * jax[j, 0] + rot[j, 1, 1] * jax[j, 1] + rot[j, 1, 2] * jax[j, 2]
    a2 = rot[j, 2, 0] * jax[j, 0] + rot[j, 2, 1] * jax[j, 1] + rot[j, 2, 2] * jax[j, 2]
    l0 = p0 - pos[j, 0]
    l1 = p1 - pos[j, 1]
    l2 = p2 - pos[j, 2]
    return a1 * l2 - a2 * l1, a2 * l0 - a0 * l2, a0 * l1 - a1 * l0


@nb.njit(cache=True, inline="always")
def joint_frames_nb(q, joff, jax, pos, rot):  # type: ignore[no-untyped-def]
    """Joint frames of one posture into ``pos`` (14, 3) and ``rot`` (14, 3, 3), compiled.

    ``joff`` (14, 3) [m] and ``jax`` (14, 3), unit axes: a linkage's ``joint_offset_m`` and
    ``joint_axis``. Each joint's rotation by Rodrigues' formula. Shared by the engine and the
    reconstruction kernels; equal to :func:`mocapik.linkage.joint_frames` (tested).
    """
    for j in range(14):
        p = _PARENT[j]
        u0 = jax[j, 0]
        u1 = jax[j, 1]
        u2 = jax[j, 2]
        c = math.cos(q[j])
        s = math.sin(q[j])
        t = 1.0 - c
        # The local rotation's entries (scalars: no allocation in the hot loop).
        l00 = c + t * u0 * u0
        l01 = t * u0 * u1 - s * u2
        l02 = t * u0 * u2 + s * u1
        l10 = t * u1 * u0 + s * u2
        l11 = c + t * u1 * u1
        l12 = t * u1 * u2 - s * u0
        l20 = t * u2 * u0 - s * u1
        l21 = t * u2 * u1 + s * u0
        l22 = c + t * u2 * u2
        if p < 0:
            pos[j, 0] = joff[j, 0]
            pos[j, 1] = joff[j, 1]
            pos[j, 2] = joff[j, 2]
            rot[j, 0, 0], rot[j, 0, 1], rot[j, 0, 2] = l00, l01, l02
            rot[j, 1, 0], rot[j, 1, 1], rot[j, 1, 2] = l10, l11, l12
            rot[j, 2, 0], rot[j, 2, 1], rot[j, 2, 2] = l20, l21, l22
        else:
            for r in range(3):
                a0 = rot[p, r, 0]
                a1 = rot[p, r, 1]
                a2 = rot[p, r, 2]
                pos[j, r] = pos[p, r] + (a0 * joff[j, 0] + a1 * joff[j, 1] + a2 * joff[j, 2])
                rot[j, r, 0] = a0 * l00 + a1 * l10 + a2 * l20
                rot[j, r, 1] = a0 * l01 + a1 * l11 + a2 * l21
                rot[j, r, 2] = a0 * l02 + a1 * l12 + a2 * l22


@nb.njit(cache=True, fastmath=False)
def _tasks(q, joff, jax, ft_off, eye_off, target, k, proj, pos, rot, jm, jv, ft, pv):  # type: ignore[no-untyped-def]
    """FK, fingertip, image coordinates and both reduced Jacobians, written into the buffers."""
    joint_frames_nb(q, joff, jax, pos, rot)
    for r in range(3):
        ft[r] = pos[_FT_PARENT, r] + (
            rot[_FT_PARENT, r, 0] * ft_off[0]
            + rot[_FT_PARENT, r, 1] * ft_off[1]
            + rot[_FT_PARENT, r, 2] * ft_off[2]
        )
    eye = np.empty(3)
    reye = np.empty((3, 3))
    for r in range(3):
        eye[r] = pos[_EYE_PARENT, r] + (
            rot[_EYE_PARENT, r, 0] * eye_off[0]
            + rot[_EYE_PARENT, r, 1] * eye_off[1]
            + rot[_EYE_PARENT, r, 2] * eye_off[2]
        )
        for cc in range(3):
            reye[r, cc] = (
                rot[_EYE_PARENT, r, 0] * _ROT_EYE[0, cc]
                + rot[_EYE_PARENT, r, 1] * _ROT_EYE[1, cc]
                + rot[_EYE_PARENT, r, 2] * _ROT_EYE[2, cc]
            )
    # Fingertip Jacobian: a_j x (ft - o_j).
    for cidx in range(9):
        v0, v1, v2 = _axis_cross(rot, pos, jax, _MANUAL_COLS[cidx], ft[0], ft[1], ft[2])
        jm[0, cidx] = v0
        jm[1, cidx] = v1
        jm[2, cidx] = v2
    # Target in the eye frame and the image derivative.
    rel0 = target[0] - eye[0]
    rel1 = target[1] - eye[1]
    rel2 = target[2] - eye[2]
    px = reye[0, 0] * rel0 + reye[1, 0] * rel1 + reye[2, 0] * rel2
    py = reye[0, 1] * rel0 + reye[1, 1] * rel1 + reye[2, 1] * rel2
    pz = reye[0, 2] * rel0 + reye[1, 2] * rel1 + reye[2, 2] * rel2
    d = np.zeros((2, 3))
    if proj == PROJ_ANGULAR:
        rho2 = px * px + pz * pz
        rho = math.sqrt(rho2)
        r2 = rho2 + py * py
        pv[0] = k * math.atan2(px, pz)
        pv[1] = k * math.atan2(py, rho)
        d[0, 0] = k * (pz / rho2)
        d[0, 2] = k * (-px / rho2)
        d[1, 0] = k * (-py * px / (rho * r2))
        d[1, 1] = k * (rho / r2)
        d[1, 2] = k * (-py * pz / (rho * r2))
    else:
        inv = 1.0 / pz if pz > 0.0 else np.nan
        pv[0] = k * (px * inv)
        pv[1] = k * (py * inv)
        d[0, 0] = k * inv
        d[0, 2] = k * (-px * inv * inv)
        d[1, 1] = k * inv
        d[1, 2] = k * (-py * inv * inv)
    # Image Jacobian: D R_eye^T (-(a_j x (t - o_j))).
    for cidx in range(8):
        c0, c1, c2 = _axis_cross(rot, pos, jax, _VISUAL_COLS[cidx], target[0], target[1], target[2])
        v0 = -c0
        v1 = -c1
        v2 = -c2
        e0 = reye[0, 0] * v0 + reye[1, 0] * v1 + reye[2, 0] * v2
        e1 = reye[0, 1] * v0 + reye[1, 1] * v1 + reye[2, 1] * v2
        e2 = reye[0, 2] * v0 + reye[1, 2] * v1 + reye[2, 2] * v2
        jv[0, cidx] = d[0, 0] * e0 + d[0, 1] * e1 + d[0, 2] * e2
        jv[1, cidx] = d[1, 0] * e0 + d[1, 1] * e1 + d[1, 2] * e2


@nb.njit(cache=True)
def _damp(manip, threshold, lambda_max):  # type: ignore[no-untyped-def]
    if threshold > 0.0 and manip / threshold < 1.0:
        ratio = manip / threshold
        return lambda_max * lambda_max * (1.0 - ratio * ratio)
    return 0.0


@nb.njit(cache=True)
def _inv3(a, out):  # type: ignore[no-untyped-def]
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    inv = 1.0 / det
    out[0, 0] = c00 * inv
    out[1, 0] = c01 * inv
    out[2, 0] = c02 * inv
    out[0, 1] = (a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]) * inv
    out[1, 1] = (a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]) * inv
    out[2, 1] = (a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]) * inv
    out[0, 2] = (a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]) * inv
    out[1, 2] = (a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]) * inv
    out[2, 2] = (a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]) * inv


@nb.njit(cache=True)
def _det3(a):  # type: ignore[no-untyped-def]
    return (
        a[0, 0] * (a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1])
        - a[0, 1] * (a[1, 0] * a[2, 2] - a[1, 2] * a[2, 0])
        + a[0, 2] * (a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0])
    )


@nb.njit(cache=True)
def _law(model, jm, jv, winv, pm_cmd, pv_cmd, alpha, thr_m, lam_m, thr_v, lam_v, qdot):  # type: ignore[no-untyped-def]
    """Joint velocities of the model into ``qdot``; returns True when damping was applied."""
    for j in range(14):
        qdot[j] = 0.0
    if model == MODEL_VISUAL:
        return _image_task(jv, winv, 0, pv_cmd[0], pv_cmd[1], thr_v, lam_v, qdot)
    ainv = np.empty((3, 3))
    damped = _hand_task(jm, winv, pm_cmd, thr_m, lam_m, qdot, ainv)
    if model == MODEL_MANUAL:
        return damped
    if model == MODEL_SEQUENTIAL:
        # The neck and head alone track the image, given the torso motion of the manual law.
        r0 = pv_cmd[0]
        r1 = pv_cmd[1]
        for cidx in range(3):
            r0 -= jv[0, cidx] * qdot[cidx]
            r1 -= jv[1, cidx] * qdot[cidx]
        return _image_task(jv, winv, 3, r0, r1, thr_v, lam_v, qdot) or damped
    return _null_space_image(jm, jv, winv, ainv, pv_cmd, alpha, thr_v, lam_v, qdot) or damped


# The law's and the step's parts are inlined (inline="always"): called per sub-step, their
# calls and the reference counting of every array passed cost about a quarter of a step.
@nb.njit(cache=True, inline="always")
def _image_task(jv, winv, first, r0, r1, thr_v, lam_v, qdot):  # type: ignore[no-untyped-def]
    """The image task's velocity ``r0, r1`` by the weighted, damped pseudo-inverse.

    Over the eye chain's columns ``first``..7, into ``qdot``; returns True when damped.
    """
    c00 = c01 = c11 = 0.0
    for cidx in range(first, 8):
        wi = winv[_VISUAL_COLS[cidx]]
        c00 += wi * jv[0, cidx] * jv[0, cidx]
        c01 += wi * jv[0, cidx] * jv[1, cidx]
        c11 += wi * jv[1, cidx] * jv[1, cidx]
    manip = math.sqrt(max(c00 * c11 - c01 * c01, 0.0))
    lam2 = _damp(manip, thr_v, lam_v)
    damped = thr_v > 0.0 and manip < thr_v
    c00 += lam2
    c11 += lam2
    det = c00 * c11 - c01 * c01
    y0 = (c11 * r0 - c01 * r1) / det
    y1 = (-c01 * r0 + c00 * r1) / det
    for cidx in range(first, 8):
        j = _VISUAL_COLS[cidx]
        qdot[j] = winv[j] * (jv[0, cidx] * y0 + jv[1, cidx] * y1)
    return damped


@nb.njit(cache=True, inline="always")
def _hand_task(jm, winv, pm_cmd, thr_m, lam_m, qdot, ainv):  # type: ignore[no-untyped-def]
    """The fingertip task by the weighted, damped pseudo-inverse into ``qdot`` (its 9 joints).

    ``ainv`` gets (J W^-1 J^T + lambda^2 I)^-1. Returns True when damped.
    """
    a = np.zeros((3, 3))
    for cidx in range(9):
        wi = winv[cidx]
        for r in range(3):
            for cc in range(3):
                a[r, cc] += wi * jm[r, cidx] * jm[cc, cidx]
    manip_m = math.sqrt(max(_det3(a), 0.0))
    lam2 = _damp(manip_m, thr_m, lam_m)
    damped = thr_m > 0.0 and manip_m < thr_m
    for r in range(3):
        a[r, r] += lam2
    _inv3(a, ainv)
    x0 = ainv[0, 0] * pm_cmd[0] + ainv[0, 1] * pm_cmd[1] + ainv[0, 2] * pm_cmd[2]
    x1 = ainv[1, 0] * pm_cmd[0] + ainv[1, 1] * pm_cmd[1] + ainv[1, 2] * pm_cmd[2]
    x2 = ainv[2, 0] * pm_cmd[0] + ainv[2, 1] * pm_cmd[1] + ainv[2, 2] * pm_cmd[2]
    for cidx in range(9):
        qdot[cidx] = winv[cidx] * (jm[0, cidx] * x0 + jm[1, cidx] * x1 + jm[2, cidx] * x2)
    return damped


@nb.njit(cache=True, inline="always")
def _null_space_image(jm, jv, winv, ainv, pv_cmd, alpha, thr_v, lam_v, qdot):  # type: ignore[no-untyped-def]
    """The image task in the fingertip task's null space, added to ``qdot``.

    Eq. 9's secondary term, scaled by ``alpha``; returns True when damped.
    """
    damped = False
    # Secondary task: only the shared torso columns (visual cols 0-2 = joints 0-2) couple B.
    b = np.zeros((3, 2))
    for cidx in range(3):
        wi = winv[cidx]
        for r in range(3):
            b[r, 0] += wi * jm[r, cidx] * jv[0, cidx]
            b[r, 1] += wi * jm[r, cidx] * jv[1, cidx]
    c00 = c01 = c11 = 0.0
    r0 = pv_cmd[0]
    r1 = pv_cmd[1]
    for cidx in range(8):
        j = _VISUAL_COLS[cidx]
        wi = winv[j]
        c00 += wi * jv[0, cidx] * jv[0, cidx]
        c01 += wi * jv[0, cidx] * jv[1, cidx]
        c11 += wi * jv[1, cidx] * jv[1, cidx]
        r0 -= jv[0, cidx] * qdot[j]
        r1 -= jv[1, cidx] * qdot[j]
    ab = np.empty((3, 2))  # A^-1 B
    for r in range(3):
        ab[r, 0] = ainv[r, 0] * b[0, 0] + ainv[r, 1] * b[1, 0] + ainv[r, 2] * b[2, 0]
        ab[r, 1] = ainv[r, 0] * b[0, 1] + ainv[r, 1] * b[1, 1] + ainv[r, 2] * b[2, 1]
    m00 = c00 - (b[0, 0] * ab[0, 0] + b[1, 0] * ab[1, 0] + b[2, 0] * ab[2, 0])
    m01 = c01 - (b[0, 0] * ab[0, 1] + b[1, 0] * ab[1, 1] + b[2, 0] * ab[2, 1])
    m11 = c11 - (b[0, 1] * ab[0, 1] + b[1, 1] * ab[1, 1] + b[2, 1] * ab[2, 1])
    manip_v = math.sqrt(max(m00 * m11 - m01 * m01, 0.0))
    if alpha != 0.0 and thr_v > 0.0 and manip_v < thr_v:
        damped = True
    lam2 = _damp(manip_v, thr_v, lam_v)
    m00 += lam2
    m11 += lam2
    det = m00 * m11 - m01 * m01
    y0 = (m11 * r0 - m01 * r1) / det
    y1 = (-m01 * r0 + m00 * r1) / det
    # qdot_2 = W^-1 J_v^T y - W^-1 J_m^T A^-1 B y
    z0 = ab[0, 0] * y0 + ab[0, 1] * y1
    z1 = ab[1, 0] * y0 + ab[1, 1] * y1
    z2 = ab[2, 0] * y0 + ab[2, 1] * y1
    for cidx in range(9):
        qdot[cidx] += alpha * (
            -winv[cidx] * (jm[0, cidx] * z0 + jm[1, cidx] * z1 + jm[2, cidx] * z2)
        )
    for cidx in range(8):
        j = _VISUAL_COLS[cidx]
        qdot[j] += alpha * (winv[j] * (jv[0, cidx] * y0 + jv[1, cidx] * y1))
    return damped


@nb.njit(cache=True)
def _clamp(vec, limit):  # type: ignore[no-untyped-def]
    """Scale ``vec`` in place down to norm ``limit``; returns its norm before and whether."""
    norm = 0.0
    for r in range(vec.shape[0]):
        norm += vec[r] * vec[r]
    norm = math.sqrt(norm)
    if norm > limit:
        scale = limit / norm
        for r in range(vec.shape[0]):
            vec[r] *= scale
        return norm, True
    return norm, False


@nb.njit(cache=True)
def _max_nan(current, value):  # type: ignore[no-untyped-def]
    # np.maximum semantics: a nan, once seen, stays.
    if current != current:
        return current
    if value != value or value > current:
        return value
    return current


@nb.njit(cache=True, inline="always")
def _errors_between(desired, tr, i, frac, actual, out):  # type: ignore[no-untyped-def]
    """``out``: the ``desired`` path (trial ``tr``) from ``i`` toward ``i + 1``, less ``actual``."""
    for r in range(out.shape[0]):
        d_r = desired[tr, i, r] + frac * (desired[tr, i + 1, r] - desired[tr, i, r])
        out[r] = d_r - actual[r]


@nb.njit(cache=True, inline="always")
def _released(q, qdot, winv, lim):  # type: ignore[no-untyped-def]
    """Whether ``qdot`` pushes a joint still in the law (``winv`` > 0) past its limit.

    Each such joint is taken out of the law (``winv`` 0); ``lim`` (14, 2).
    """
    found = False
    for j in range(14):
        if winv[j] > 0.0 and ((q[j] <= lim[j, 0] and qdot[j] < 0.0)
                              or (q[j] >= lim[j, 1] and qdot[j] > 0.0)):  # fmt: skip
            found = True
            winv[j] = 0.0
    return found


@nb.njit(cache=True, inline="always")
def _limited_law(  # type: ignore[no-untyped-def]
    model, jm, jv, winv, pm_cmd, pv_cmd, alpha, thr_m, lam_m, thr_v, lam_v, qdot, q, lim,
    limit_passes,
):  # fmt: skip
    """:func:`_law`, re-solved without the joints it pushes past their limits.

    Up to ``limit_passes`` times; returns True when damping was applied (in the last pass).
    """
    damped = False
    for attempt in range(limit_passes + 1):
        damped = _law(model, jm, jv, winv, pm_cmd, pv_cmd, alpha, thr_m, lam_m, thr_v, lam_v,
                      qdot)  # fmt: skip
        if attempt == limit_passes or not _released(q, qdot, winv, lim):
            break
    return damped


@nb.njit(cache=True, inline="always")
def _capped_speed(qdot, max_speed):  # type: ignore[no-untyped-def]
    """``qdot`` scaled down to ``max_speed`` in place; returns the flag that says what happened.

    _SPEED if it was scaled, _NONFINITE if it is not finite (left as it is), else 0.
    """
    speed = 0.0
    for j in range(14):
        if not math.isfinite(qdot[j]):
            return _NONFINITE
        speed = max(speed, abs(qdot[j]))
    if speed <= max_speed:
        return 0
    scale = max_speed / speed
    for j in range(14):
        qdot[j] *= scale
    return _SPEED


@nb.njit(cache=True, inline="always")
def _integrated(q, qdot, h, lim):  # type: ignore[no-untyped-def]
    """One Euler step ``q += h qdot`` in place, clipped to ``lim`` (14, 2); True if clipped."""
    clipped_any = False
    for j in range(14):
        new = q[j] + h * qdot[j]
        clipped = min(max(new, lim[j, 0]), lim[j, 1])
        if clipped != new:
            clipped_any = True
        q[j] = clipped
    return clipped_any


@nb.njit(cache=True, nogil=True)  # nogil: the three models run in threads at once
def simulate_trials(  # type: ignore[no-untyped-def]
    model, q0, ft_des, img_des, target, dt, n_samples, w_inv0, joff, jax, loff, limits,
    alpha, gain_m, gain_v, substeps, proj, k, thr_m, lam_m, thr_v, lam_v,
    max_err_m, max_err_v, max_speed, limit_passes, track_m, track_v, q_out, flags,
    err_m_max, err_v_max,
):  # fmt: skip
    """Simulate every trial; writes ``q_out`` (n, T, 14), ``flags``, ``err_*_max`` (n,)."""
    n = q0.shape[0]
    t_max = ft_des.shape[1]
    pos = np.empty((14, 3))
    rot = np.empty((14, 3, 3))
    jm = np.empty((3, 9))
    jv = np.empty((2, 8))
    ft = np.empty(3)
    pv = np.empty(2)
    e_m = np.empty(3)
    e_v = np.empty(2)
    pm_cmd = np.empty(3)
    pv_cmd = np.empty(2)
    qdot = np.empty(14)
    winv = np.empty(14)
    q = np.empty(14)
    period = 2.0 * math.pi * k
    for tr in range(n):
        fl = 0
        for j in range(14):
            lo = limits[tr, j, 0]
            hi = limits[tr, j, 1]
            q[j] = min(max(q0[tr, j], lo), hi)
            if q[j] != q0[tr, j]:
                fl |= _LIMIT
            q_out[tr, 0, j] = q[j]
        em_max = 0.0
        ev_max = 0.0
        h = dt[tr] / substeps
        ft_off = loff[tr, FT]
        eye_off = loff[tr, EYE]
        tgt = target[tr]
        stopped = False
        last = n_samples[tr] - 1
        for i in range(t_max - 1):
            if i < last and not stopped:
                vm0 = (ft_des[tr, i + 1, 0] - ft_des[tr, i, 0]) / dt[tr]
                vm1 = (ft_des[tr, i + 1, 1] - ft_des[tr, i, 1]) / dt[tr]
                vm2 = (ft_des[tr, i + 1, 2] - ft_des[tr, i, 2]) / dt[tr]
                vv0 = (img_des[tr, i + 1, 0] - img_des[tr, i, 0]) / dt[tr]
                vv1 = (img_des[tr, i + 1, 1] - img_des[tr, i, 1]) / dt[tr]
                for s in range(substeps):
                    frac = s / substeps
                    _tasks(q, joff[tr], jax[tr], ft_off, eye_off, tgt, k, proj, pos, rot, jm, jv,
                           ft, pv)  # fmt: skip
                    _errors_between(ft_des, tr, i, frac, ft, e_m)
                    _errors_between(img_des, tr, i, frac, pv, e_v)
                    if proj == PROJ_ANGULAR:
                        e_v[0] -= period * np.round(e_v[0] / period)
                    norm_m, clamped_m = _clamp(e_m, max_err_m)
                    norm_v, clamped_v = _clamp(e_v, max_err_v)
                    em_max = _max_nan(em_max, norm_m)
                    ev_max = _max_nan(ev_max, norm_v)
                    if (clamped_m and track_m) or (clamped_v and track_v):
                        fl |= _ERRCLAMP
                    pm_cmd[0] = vm0 + gain_m * e_m[0]
                    pm_cmd[1] = vm1 + gain_m * e_m[1]
                    pm_cmd[2] = vm2 + gain_m * e_m[2]
                    pv_cmd[0] = vv0 + gain_v * e_v[0]
                    pv_cmd[1] = vv1 + gain_v * e_v[1]
                    for j in range(14):
                        winv[j] = w_inv0[tr, j]
                    if _limited_law(model, jm, jv, winv, pm_cmd, pv_cmd, alpha, thr_m, lam_m,
                                    thr_v, lam_v, qdot, q, limits[tr], limit_passes):  # fmt: skip
                        fl |= _DAMPED
                    fl |= _capped_speed(qdot, max_speed)
                    if fl & _NONFINITE:
                        stopped = True
                        break
                    if _integrated(q, qdot, h, limits[tr]):
                        fl |= _LIMIT
            for j in range(14):
                q_out[tr, i + 1, j] = q[j]
        _tasks(q, joff[tr], jax[tr], ft_off, eye_off, tgt, k, proj, pos, rot, jm, jv, ft, pv)
        norm = 0.0
        for r in range(3):
            dlt = ft_des[tr, last, r] - ft[r]
            norm += dlt * dlt
        em_max = _max_nan(em_max, math.sqrt(norm))
        e_v[0] = img_des[tr, last, 0] - pv[0]
        e_v[1] = img_des[tr, last, 1] - pv[1]
        if proj == PROJ_ANGULAR:
            e_v[0] -= period * np.round(e_v[0] / period)
        ev_max = _max_nan(ev_max, math.sqrt(e_v[0] * e_v[0] + e_v[1] * e_v[1]))
        flags[tr] = fl
        err_m_max[tr] = em_max
        err_v_max[tr] = ev_max


@nb.njit(cache=True)
def image_paths(q, trial, joff, jax, loff, target, k, proj, out):  # type: ignore[no-untyped-def]
    """Image coordinates of each trial's target along given postures.

    ``q`` (N, 14) [rad], ``trial`` (N,) index into the per-trial ``joff`` and ``jax``
    (n, 14, 3), ``loff`` (n, 11, 3) and ``target`` (n, 3) [m]; writes ``out`` (N, 2).
    """
    pos = np.empty((14, 3))
    rot = np.empty((14, 3, 3))
    jm = np.empty((3, 9))
    jv = np.empty((2, 8))
    ft = np.empty(3)
    pv = np.empty(2)
    for i in range(q.shape[0]):
        tr = trial[i]
        _tasks(q[i], joff[tr], jax[tr], loff[tr, FT], loff[tr, EYE], target[tr], k, proj, pos,
               rot, jm, jv, ft, pv)  # fmt: skip
        out[i, 0] = pv[0]
        out[i, 1] = pv[1]
