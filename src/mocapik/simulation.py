"""Stage 4, simulate: each trial under the manual, visual and coordinated models.

Each trial starts from its reconstructed posture at movement onset; the manual task follows
the measured fingertip path and the visual task the target's image coordinates seen from the
reconstructed head at each sample, on the measurement's time base from onset to offset, with
closed-loop (CLIK) feedback. W is the trial's from the leave-one-subject-out regression.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.engine import EngineParams, SimulationBatch, kernel, simulate
from mocapik.engine.params import MODELS, Flag
from mocapik.joints import JOINT_NAMES
from mocapik.measured import MeasuredTrials

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class SimulatedTrials:
    """Simulated angles of every trial under every model.

    Attributes:
        models: model names, order of axis 0 below.
        q_rad: (3, n, T, 14) angles [rad]; past a trial's ``n_samples`` its last posture.
        n_samples: (n,) samples of each trial's movement.
        flags: (3, n) :class:`mocapik.engine.Flag` bit masks.
        max_error_m: (3, n) largest fingertip error [m]; max_error_image likewise.
    """

    models: tuple[str, ...]
    q_rad: FloatArray
    n_samples: IntArray
    flags: IntArray
    max_error_m: FloatArray
    max_error_image: FloatArray


def movement_batch(
    measured: MeasuredTrials, weights: FloatArray, params: EngineParams
) -> SimulationBatch:
    """The engine's input for every trial's movement (onset to offset)."""
    table = measured.table
    n = len(table)
    onset = table["onset_index"].to_numpy(np.int64)
    lengths = (table["offset_index"].to_numpy(np.int64) - onset + 1).astype(np.int64)
    t_max = int(lengths.max())
    subj = table["subject_id"].to_numpy()
    joff = np.stack([measured.linkages[s].joint_offset_m for s in subj])
    loff = np.stack([measured.linkages[s].landmark_offset_m for s in subj])
    limits = np.stack([measured.linkages[s].limits_rad for s in subj])
    targets = table[["target_x_m", "target_y_m", "target_z_m"]].to_numpy(np.float64)
    # Sample k of trial i, padded by repeating the last sample (the engine ignores the rest).
    k = np.minimum(np.arange(t_max)[None, :], lengths[:, None] - 1)
    rows = (measured.trial_start[:-1, None] + onset[:, None] + k).reshape(-1)
    trial = np.repeat(np.arange(n), t_max)
    image = np.empty((len(rows), 2))
    kernel.image_paths(np.ascontiguousarray(measured.q_rad[rows]), trial, joff, loff, targets,
                       float(params.k), kernel.PROJ_ANGULAR if params.projection == "angular"
                       else kernel.PROJ_PINHOLE, image)  # fmt: skip
    return SimulationBatch(
        q0_rad=measured.q_rad[measured.trial_start[:-1] + onset],
        ft_des_m=measured.fingertip_m[rows].reshape(n, t_max, 3),
        image_des=image.reshape(n, t_max, 2), target_m=targets,
        dt_s=np.full(n, 1.0 / measured.sampling_hz), n_samples=lengths, weights=weights,
        joint_offset_m=joff, landmark_offset_m=loff, limits_rad=limits,
    )  # fmt: skip


def simulate_trials(measured: MeasuredTrials, weights: FloatArray, params: EngineParams,
                    threads: int = 3) -> SimulatedTrials:  # fmt: skip
    """All three models for every trial (the models in up to ``threads`` threads at once)."""
    batch = movement_batch(measured, weights, params)
    # The kernel releases the GIL: one thread per model.
    with ThreadPoolExecutor(max_workers=max(1, min(threads, len(MODELS)))) as pool:
        results = list(pool.map(lambda m: simulate(batch, m, params), MODELS))
    return SimulatedTrials(
        models=MODELS,
        q_rad=np.stack([r.q_rad for r in results]),
        n_samples=batch.n_samples,
        flags=np.stack([r.flags for r in results]),
        max_error_m=np.stack([r.max_error_m for r in results]),
        max_error_image=np.stack([r.max_error_image for r in results]),
    )


def simulated_frame(measured: MeasuredTrials, sim: SimulatedTrials) -> pd.DataFrame:
    """``data/simulated.parquet``: one row per trial x model x sample, angles in [rad]."""
    table = measured.table
    n, t_max = sim.q_rad.shape[1], sim.q_rad.shape[2]
    valid = (np.arange(t_max)[None, :] < sim.n_samples[:, None]).reshape(-1)
    onset = table["onset_index"].to_numpy(np.int64)
    rows = (measured.trial_start[:-1, None] + onset[:, None] + np.arange(t_max)[None, :])
    time = measured.time_s[np.minimum(rows.reshape(-1), len(measured.time_s) - 1)][valid]
    trial = np.repeat(np.arange(n), t_max)[valid]
    n_models = len(sim.models)
    frame = pd.DataFrame(
        sim.q_rad.reshape(n_models, n * t_max, 14)[:, valid].reshape(-1, 14),
        columns=list(JOINT_NAMES),
    )
    frame.insert(0, "time_s", np.tile(time, n_models))
    frame.insert(0, "model", np.repeat(np.array(sim.models), len(time)))
    frame.insert(0, "trial_id", np.tile(table["trial_id"].to_numpy()[trial], n_models))
    frame.insert(0, "subject_id", np.tile(table["subject_id"].to_numpy()[trial], n_models))
    return frame


def flag_table(
    measured: MeasuredTrials, sim: SimulatedTrials, params: EngineParams
) -> pd.DataFrame:
    """One row per trial x model: flags by name, largest task errors, and whether it failed.

    A model fails on a trial when the integration broke down (NONFINITE) or its primary task
    missed by more than the tolerance: the fingertip for ``manual`` and ``coordinated``, the
    gaze for ``visual``. The coordinated model's gaze is its secondary task (Eq. 9 pursues it
    in the null space only, and only fully at alpha = 1), so a gaze miss there is flagged
    (TASK_ERROR) but is not a failure.
    """
    rows = []
    table = measured.table
    for m, model in enumerate(sim.models):
        for i in range(len(table)):
            f = Flag(int(sim.flags[m, i]))
            rows.append({
                "subject_id": table["subject_id"].iat[i], "trial_id": table["trial_id"].iat[i],
                "model": model, "flags": int(f),
                "flag_names": "|".join(x.name or "" for x in Flag if x in f),
                "failed": bool(f & Flag.NONFINITE) or (
                    sim.max_error_image[m, i] > params.tolerance_image if model == "visual"
                    else sim.max_error_m[m, i] > params.tolerance_m),
                "max_fingertip_error_mm": float(sim.max_error_m[m, i] * 1000.0),
                "max_image_error": float(sim.max_error_image[m, i]),
            })  # fmt: skip
    return pd.DataFrame(rows)
