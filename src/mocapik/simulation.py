"""Stage 4, simulate: each trial under the manual, visual and coordinated models.

Each trial starts from its reconstructed posture at movement onset; the manual task follows
the measured fingertip path and the visual task the target's image coordinates seen from the
reconstructed head at each sample, on the measurement's time base from onset to offset, with
closed-loop (CLIK) feedback. W is the trial's from the leave-one-subject-out regression.
"""

from __future__ import annotations

import itertools
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.engine import kernel
from mocapik.engine.integrate import simulate
from mocapik.engine.params import MODELS, EngineParams, Flag, SimulationBatch
from mocapik.measured import MeasuredTrials
from mocapik.measured_store import Measured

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

    def path(self, model: str, i: int) -> FloatArray:
        """(n_samples[i], 14) trial ``i``'s angles under ``model`` [rad]."""
        return self.q_rad[self.models.index(model), i, : int(self.n_samples[i])]

    def chunks(self) -> list[tuple[int, int]]:
        """The trials in one run, ``[(0, n)]`` (as a stored simulation's files)."""
        return [(0, len(self.n_samples))]

    def movement_rows(self, model: int, start: int, stop: int) -> FloatArray:
        """(samples, 14) trials ``[start, stop)``'s movements under ``models[model]``."""
        return movement_rows(self.q_rad[model, start:stop], self.n_samples[start:stop])

    def part(self, start: int, stop: int) -> SimulatedTrials:
        """Trials ``[start, stop)`` (views, not copies)."""
        return SimulatedTrials(self.models, self.q_rad[:, start:stop], self.n_samples[start:stop],
                               self.flags[:, start:stop], self.max_error_m[:, start:stop],
                               self.max_error_image[:, start:stop])  # fmt: skip


def movement_rows(q: FloatArray, n_samples: IntArray) -> FloatArray:
    """(sum(n_samples), 14): of each trial's (T, 14) angles in ``q``, its first ``n_samples``."""
    trial = np.repeat(np.arange(len(n_samples)), n_samples)
    step = np.arange(int(n_samples.sum())) - np.repeat(np.cumsum(n_samples) - n_samples, n_samples)
    out: FloatArray = q[trial, step]
    return out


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
    jax = np.stack([measured.linkages[s].joint_axis for s in subj])
    loff = np.stack([measured.linkages[s].landmark_offset_m for s in subj])
    limits = np.stack([measured.linkages[s].limits_rad for s in subj])
    targets = np.ascontiguousarray(table[["target_x_m", "target_y_m", "target_z_m"]]
                                   .to_numpy(np.float64))  # C order, as compile_kernels's
    # Sample k of trial i, padded by repeating the last sample (the engine ignores the rest).
    k = np.minimum(np.arange(t_max)[None, :], lengths[:, None] - 1)
    rows = (measured.trial_start[:-1, None] + onset[:, None] + k).reshape(-1)
    trial = np.repeat(np.arange(n), t_max)
    image = np.empty((len(rows), 2))
    kernel.image_paths(np.ascontiguousarray(measured.q_rad[rows]), trial, joff, jax, loff, targets,
                       float(params.k), kernel.PROJ_ANGULAR if params.projection == "angular"
                       else kernel.PROJ_PINHOLE, image)  # fmt: skip
    return SimulationBatch(
        q0_rad=measured.q_rad[measured.trial_start[:-1] + onset],
        ft_des_m=measured.fingertip_m[rows].reshape(n, t_max, 3),
        image_des=image.reshape(n, t_max, 2), target_m=targets,
        dt_s=np.full(n, 1.0 / measured.sampling_hz), n_samples=lengths, weights=weights,
        joint_offset_m=joff, landmark_offset_m=loff, limits_rad=limits, joint_axis=jax,
    )  # fmt: skip


def simulate_trials(measured: MeasuredTrials, weights: FloatArray, params: EngineParams,
                    threads: int = 3, models: tuple[str, ...] = MODELS,
                    ) -> SimulatedTrials:  # fmt: skip
    """The ``models`` (all three by default) for every trial, in up to ``threads`` threads.

    The work is split by model and, with more than one thread, into four runs of trials per
    thread, taken in turn: the threads finish together even when another process shares a
    core with one of them. Each trial's result does not depend on the split (the kernel is
    per trial).
    """
    batch = movement_batch(measured, weights, params)
    n, t_max = batch.n_trials, batch.ft_des_m.shape[1]
    threads = max(1, threads)
    q = np.empty((len(models), n, t_max, 14))
    flags = np.zeros((len(models), n), dtype=np.int64)
    err_m, err_v = np.zeros((len(models), n)), np.zeros((len(models), n))
    runs = 1 if threads == 1 else 4 * threads
    cuts = np.linspace(0, n, min(runs, n) + 1).round().astype(int) if n else np.zeros(1, int)
    tasks = [(m, int(a), int(b)) for m in range(len(models))
             for a, b in itertools.pairwise(cuts) if b > a]  # fmt: skip

    def run(task: tuple[int, int, int]) -> None:
        m, a, b = task
        r = simulate(batch.select(slice(a, b)), models[m], params)  # type: ignore[arg-type]
        q[m, a:b], flags[m, a:b], err_m[m, a:b], err_v[m, a:b] = (
            r.q_rad,
            r.flags,
            r.max_error_m,
            r.max_error_image,
        )

    # The kernel releases the GIL, so threads run in parallel.
    with ThreadPoolExecutor(max_workers=threads) as pool:
        list(pool.map(run, tasks))
    return SimulatedTrials(models=models, q_rad=q, n_samples=batch.n_samples, flags=flags,
                           max_error_m=err_m, max_error_image=err_v)  # fmt: skip


class Outcomes(Protocol):
    """What a simulation says of each trial beside its angles (SimulatedTrials's names)."""

    @property
    def models(self) -> tuple[str, ...]:
        """Model names, axis 0 of the others."""

    @property
    def flags(self) -> IntArray:
        """(models, n) :class:`mocapik.engine.Flag` bit masks."""

    @property
    def max_error_m(self) -> FloatArray:
        """(models, n) largest fingertip error [m]."""

    @property
    def max_error_image(self) -> FloatArray:
        """(models, n) largest gaze error (image units)."""


def flag_table(measured: Measured, sim: Outcomes, params: EngineParams) -> pd.DataFrame:
    """One row per trial x model: flags by name, largest task errors, and whether it failed.

    A model fails on a trial when the integration broke down (NONFINITE) or its primary task
    missed by more than the tolerance: the fingertip for ``manual`` and ``coordinated``, the
    gaze for ``visual``. The coordinated model's gaze is its secondary task (Eq. 9 pursues it
    in the null space only, and only fully at alpha = 1), so a gaze miss there is flagged
    (TASK_ERROR) but is not a failure.
    """
    table = measured.table
    n, k = len(table), len(sim.models)
    names = {int(f): "|".join(x.name or "" for x in Flag if x in Flag(int(f)))
             for f in np.unique(sim.flags)}  # fmt: skip
    visual = np.array([m == "visual" for m in sim.models])[:, None]
    missed = np.where(visual, sim.max_error_image > params.tolerance_image,
                      sim.max_error_m > params.tolerance_m)  # fmt: skip
    flags = sim.flags.astype(np.int64)
    return pd.DataFrame({
        "subject_id": np.tile(table["subject_id"].to_numpy(), k),
        "trial_id": np.tile(table["trial_id"].to_numpy(), k),
        "model": np.repeat(np.array(sim.models, dtype=object), n),
        "flags": flags.reshape(-1),
        "flag_names": [names[int(f)] for f in flags.reshape(-1)],
        "failed": ((flags & int(Flag.NONFINITE)) != 0).reshape(-1) | missed.reshape(-1),
        "max_fingertip_error_mm": (sim.max_error_m * 1000.0).reshape(-1),
        "max_image_error": sim.max_error_image.reshape(-1),
    })  # fmt: skip
