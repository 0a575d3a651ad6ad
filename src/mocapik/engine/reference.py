"""The CLIK simulation in plain numpy: the reference the compiled kernel is tested against.

Per sample interval ``[t_i, t_i+1]`` and per Euler sub-step of ``h = dt / substeps``:

1. desired task values are interpolated linearly between samples; desired task velocities are
   the interval's finite differences;
2. CLIK (Chiacchio et al. 1991): task command = desired velocity + K (desired - actual), with the
   error clamped to ``max_error_*`` (out-of-reach targets would otherwise ask for 1000+ rad/s);
3. the model's law gives ``qdot``; joints at a limit whose ``qdot`` points outward are locked
   (their ``W^-1`` entry set to 0) and the law recomputed, up to ``limit_passes`` times, so the
   other joints take over the task (the clamping loop of joint-limit-aware IK);
4. ``qdot`` is scaled down to ``max_joint_speed_rad_s`` if needed, and ``q += h qdot`` is clipped
   to the limits.

The manual model moves only q1-q3 and qm4-qm9; the visual model only q1-q3 and qv4-qv8; the
coordinated model all 14 (Eq. 9). Flags: see :class:`mocapik.engine.params.Flag`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapik.engine.laws import coordinated_law, task_law
from mocapik.engine.params import EngineParams, Flag, Model, SimulationBatch, SimulationResult
from mocapik.engine.pinv import normalised_inverse_weights
from mocapik.jacobians import task_jacobians
from mocapik.joints import MANUAL, N_JOINTS, VISUAL
from mocapik.linkage import Geometry, build_linkage

FloatArray = NDArray[np.float64]

_DEFAULT_ROTS = build_linkage().landmark_rot_to_parent


def active_joints(model: Model) -> NDArray[np.bool_]:
    """Which joints a model moves, shape (14,)."""
    active = np.zeros(N_JOINTS, dtype=bool)
    moved = {"manual": MANUAL, "visual": VISUAL}.get(model, range(N_JOINTS))
    active[list(moved)] = True
    return active


def clamp_norm(err: FloatArray, limit: float) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Scale rows of ``err`` (..., d) down to norm ``limit``; also says which were clamped."""
    norm = np.linalg.norm(err, axis=-1, keepdims=True)
    over = norm > limit
    scale = np.where(over, limit / np.where(over, norm, 1.0), 1.0)
    return err * scale, over[..., 0]


def image_error(desired: FloatArray, actual: FloatArray, params: EngineParams) -> FloatArray:
    """``desired - actual`` image coordinates; the angular azimuth wraps at +-k pi."""
    err = desired - actual
    if params.projection == "angular":
        period = 2.0 * np.pi * params.k
        err[..., 0] -= period * np.round(err[..., 0] / period)
    return err


def _law(
    model: Model,
    jac_m: FloatArray,
    jac_v: FloatArray,
    w_inv: FloatArray,
    pm_cmd: FloatArray,
    pv_cmd: FloatArray,
    params: EngineParams,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    damp_m = {"threshold": params.manip_threshold_manual, "lambda_max": params.lambda_max_manual}
    damp_v = {"threshold": params.manip_threshold_visual, "lambda_max": params.lambda_max_visual}
    if model == "manual":
        qdot, manip = task_law(jac_m, w_inv, pm_cmd, **damp_m)
        return qdot, manip < params.manip_threshold_manual
    if model == "visual":
        qdot, manip = task_law(jac_v, w_inv, pv_cmd, **damp_v)
        return qdot, manip < params.manip_threshold_visual
    if model == "sequential":
        w_manual = np.where(active_joints("manual"), w_inv, 0.0)
        w_head = np.where(active_joints("manual"), 0.0, w_inv)
        qdot_m, manip_m = task_law(jac_m, w_manual, pm_cmd, **damp_m)
        residual = pv_cmd - np.einsum("...ij,...j->...i", jac_v, qdot_m)
        qdot_v, manip_v = task_law(jac_v, w_head, residual, **damp_v)
        damped = (manip_m < params.manip_threshold_manual) | (
            manip_v < params.manip_threshold_visual
        )
        return qdot_m + qdot_v, damped
    qdot, manip_m, manip_v = coordinated_law(
        jac_m,
        jac_v,
        w_inv,
        pm_cmd,
        pv_cmd,
        alpha=params.alpha,
        threshold_m=params.manip_threshold_manual,
        lambda_max_m=params.lambda_max_manual,
        threshold_v=params.manip_threshold_visual,
        lambda_max_v=params.lambda_max_visual,
    )
    damped = manip_m < params.manip_threshold_manual
    if params.alpha != 0.0:
        damped |= manip_v < params.manip_threshold_visual
    return qdot, damped


def simulate_reference(
    batch: SimulationBatch, model: Model, params: EngineParams | None = None
) -> SimulationResult:
    """Simulate every trial of ``batch`` with ``model``; plain numpy, vectorised over trials."""
    params = params if params is not None else EngineParams()
    n, t_max = batch.n_trials, batch.ft_des_m.shape[1]
    geom = Geometry(batch.joint_offset_m, batch.landmark_offset_m, _DEFAULT_ROTS, batch.joint_axis)
    lo, hi = batch.limits_rad[..., 0], batch.limits_rad[..., 1]
    w_inv0 = normalised_inverse_weights(batch.weights, active_joints(model))
    tracks_m = model in ("manual", "coordinated", "sequential")
    tracks_v = model in ("visual", "sequential") or (model == "coordinated" and params.alpha != 0.0)

    flags = np.zeros(n, dtype=np.int64)
    q = np.clip(batch.q0_rad, lo, hi)
    flags[np.any(q != batch.q0_rad, axis=-1)] |= Flag.AT_LIMIT
    out = np.empty((n, t_max, N_JOINTS))
    out[:, 0] = q
    err_m_max = np.zeros(n)
    err_v_max = np.zeros(n)
    stopped = np.zeros(n, dtype=bool)
    h = batch.dt_s / params.substeps

    def measure(q_now: FloatArray, ft_d: FloatArray, pv_d: FloatArray) -> tuple[FloatArray, ...]:
        ft, jac_m, pv, jac_v = task_jacobians(
            geom, q_now, batch.target_m, k=params.k, projection=params.projection
        )
        return ft_d - ft, image_error(pv_d, pv, params), jac_m, jac_v

    for i in range(t_max - 1):
        moving = (i < batch.n_samples - 1) & ~stopped
        vel_m = (batch.ft_des_m[:, i + 1] - batch.ft_des_m[:, i]) / batch.dt_s[:, None]
        vel_v = (batch.image_des[:, i + 1] - batch.image_des[:, i]) / batch.dt_s[:, None]
        for s in range(params.substeps):
            frac = s / params.substeps
            ft_d = batch.ft_des_m[:, i] + frac * (batch.ft_des_m[:, i + 1] - batch.ft_des_m[:, i])
            pv_d = batch.image_des[:, i] + frac * (
                batch.image_des[:, i + 1] - batch.image_des[:, i]
            )
            e_m, e_v, jac_m, jac_v = measure(q, ft_d, pv_d)
            err_m_max = np.where(
                moving, np.maximum(err_m_max, np.linalg.norm(e_m, axis=-1)), err_m_max
            )
            err_v_max = np.where(
                moving, np.maximum(err_v_max, np.linalg.norm(e_v, axis=-1)), err_v_max
            )
            e_m, clamped_m = clamp_norm(e_m, params.max_error_m)
            e_v, clamped_v = clamp_norm(e_v, params.max_error_image)
            clamped = (clamped_m & tracks_m) | (clamped_v & tracks_v)
            pm_cmd = vel_m + params.gain_manual_per_s * e_m
            pv_cmd = vel_v + params.gain_visual_per_s * e_v
            w_inv = w_inv0.copy()
            for attempt in range(params.limit_passes + 1):
                qdot, damped = _law(model, jac_m, jac_v, w_inv, pm_cmd, pv_cmd, params)
                outward = (w_inv > 0.0) & (((q <= lo) & (qdot < 0.0)) | ((q >= hi) & (qdot > 0.0)))
                if attempt == params.limit_passes or not outward.any():
                    break
                w_inv = np.where(outward, 0.0, w_inv)
            speed = np.abs(qdot).max(axis=-1)
            too_fast = speed > params.max_joint_speed_rad_s
            qdot = (
                qdot
                * np.where(
                    too_fast, params.max_joint_speed_rad_s / np.where(too_fast, speed, 1.0), 1.0
                )[:, None]
            )
            finite = np.all(np.isfinite(qdot), axis=-1)
            step = moving & finite
            q_new = q + h[:, None] * qdot
            q_clip = np.clip(q_new, lo, hi)
            hit = np.any(q_clip != q_new, axis=-1)
            q = np.where(step[:, None], q_clip, q)
            flags |= np.where(moving & damped, int(Flag.DAMPED), 0)
            flags |= np.where(moving & too_fast, int(Flag.SPEED_CLAMPED), 0)
            flags |= np.where(moving & clamped, int(Flag.ERROR_CLAMPED), 0)
            flags |= np.where(step & hit, int(Flag.AT_LIMIT), 0)
            flags |= np.where(moving & ~finite, int(Flag.NONFINITE), 0)
            stopped |= moving & ~finite
            moving &= finite
        out[:, i + 1] = q
    last = np.clip(batch.n_samples - 1, 0, t_max - 1)
    rows = np.arange(n)
    e_m, e_v, _, _ = measure(q, batch.ft_des_m[rows, last], batch.image_des[rows, last])
    err_m_max = np.maximum(err_m_max, np.linalg.norm(e_m, axis=-1))
    err_v_max = np.maximum(err_v_max, np.linalg.norm(e_v, axis=-1))
    missed = (tracks_m & (err_m_max > params.tolerance_m)) | (
        tracks_v & (err_v_max > params.tolerance_image)
    )
    flags |= np.where(missed, int(Flag.TASK_ERROR), 0)
    return SimulationResult(out, flags, err_m_max, err_v_max)
