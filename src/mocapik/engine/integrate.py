"""Public entry point of the engine: :func:`simulate` runs the compiled kernel."""

from __future__ import annotations

import numpy as np

from mocapik.engine import kernel
from mocapik.engine.params import (
    ENGINE_MODELS,
    MODEL_CODE,
    EngineError,
    EngineParams,
    Flag,
    Model,
    SimulationBatch,
    SimulationResult,
)
from mocapik.engine.pinv import normalised_inverse_weights
from mocapik.engine.reference import active_joints


def simulate(
    batch: SimulationBatch, model: Model, params: EngineParams | None = None
) -> SimulationResult:
    """Simulate every trial of ``batch`` with one model (``manual``, ``visual``, ``coordinated``).

    Same algorithm and results (to rounding) as
    :func:`mocapik.engine.reference.simulate_reference`, compiled.
    """
    if model not in ENGINE_MODELS:
        raise EngineError(f"unknown model {model!r}; expected one of {', '.join(ENGINE_MODELS)}")
    p = params if params is not None else EngineParams()
    n, t_max = batch.n_trials, batch.ft_des_m.shape[1]
    q_out = np.empty((n, t_max, 14))
    flags = np.zeros(n, dtype=np.int64)
    err_m = np.zeros(n)
    err_v = np.zeros(n)
    w_inv = normalised_inverse_weights(batch.weights, active_joints(model))
    tracks_m = model in ("manual", "coordinated", "sequential")
    tracks_v = model in ("visual", "sequential") or (model == "coordinated" and p.alpha != 0.0)
    kernel.simulate_trials(
        MODEL_CODE[model], batch.q0_rad, batch.ft_des_m, batch.image_des, batch.target_m,
        batch.dt_s, batch.n_samples, np.ascontiguousarray(w_inv), batch.joint_offset_m,
        batch.joint_axis, batch.landmark_offset_m, batch.limits_rad, float(p.alpha),
        float(p.gain_manual_per_s), float(p.gain_visual_per_s), int(p.substeps),
        kernel.PROJ_ANGULAR if p.projection == "angular" else kernel.PROJ_PINHOLE, float(p.k),
        float(p.manip_threshold_manual), float(p.lambda_max_manual),
        float(p.manip_threshold_visual), float(p.lambda_max_visual), float(p.max_error_m),
        float(p.max_error_image), float(p.max_joint_speed_rad_s), int(p.limit_passes),
        tracks_m, tracks_v, q_out, flags, err_m, err_v,
    )  # fmt: skip
    missed = (tracks_m & (err_m > p.tolerance_m)) | (tracks_v & (err_v > p.tolerance_image))
    flags |= np.where(missed, int(Flag.TASK_ERROR), 0)
    return SimulationResult(q_out, flags, err_m, err_v)


def compile_kernels() -> None:
    """Compile (or load from numba's cache) the engine's kernels.

    With the argument types the pipeline passes them: a tiny simulation and one image path.
    """
    from mocapik.engine.scenarios import reach_batch

    batch, _ = reach_batch(2, seed=0)
    simulate(batch, "coordinated")
    kernel.image_paths(np.zeros((2, 14)), np.arange(2, dtype=np.int64), batch.joint_offset_m,
                       batch.joint_axis, batch.landmark_offset_m, batch.target_m, 1.0,
                       kernel.PROJ_ANGULAR, np.empty((2, 2)))  # fmt: skip
