"""Manual weights fitted to the measured trials (``weights.manual = "fit"``).

As Zhang, Kuo & Chaffin fitted theirs: a small set of joint-group weights that best reproduces
the movements.

Groups: torso (q1-q3), clavicle (qm4, qm5), shoulder (qm6-qm8), elbow (qm9, fixed at 1: only
ratios matter). The objective is the mean time-normalised RMS error of the manual model over
the nine manual joints, on every ``subsample``-th trial; Nelder-Mead on the log-weights from the
regression's ratios. Leave-one-subject-out: each subject's weights come from a fit without it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.optimize import minimize

from mocapik.engine.integrate import simulate
from mocapik.engine.params import EngineParams, SimulationBatch
from mocapik.evaluate import normalise_time
from mocapik.joints import MANUAL
from mocapik.measured import MeasuredTrials

FloatArray = NDArray[np.float64]
GROUPS = {"torso": (0, 1, 2), "clavicle": (3, 4), "shoulder": (5, 6, 7), "elbow": (8,)}
FREE = ("torso", "clavicle", "shoulder")  # the elbow's weight is the unit


def group_weights(base: FloatArray, log_w: FloatArray) -> FloatArray:
    """``base`` (n, 14) with the manual joints set from the group log-weights (3,).

    Rescaled so the manual joints keep each trial's geometric mean (the scale the visual joints
    share with them in the coordinated model).
    """
    w = base.copy()
    manual = list(MANUAL)
    mean_log = np.mean(np.log(base[:, manual]), axis=1, keepdims=True)
    values = np.zeros(9)
    for g, name in enumerate(FREE):
        values[list(GROUPS[name])] = log_w[g]
    values -= values.mean()
    w[:, manual] = np.exp(mean_log + values[None, :])
    return w


def _objective(log_w: FloatArray, batch: SimulationBatch, meas: list[FloatArray],
               params: EngineParams) -> float:  # fmt: skip
    w_batch = SimulationBatch(**{**batch.__dict__, "weights": group_weights(batch.weights, log_w)})
    sim = simulate(w_batch, "manual", params)
    errs = []
    for i, m in enumerate(meas):
        k = len(m)
        d = normalise_time(sim.q_rad[i, :k, :9]) - normalise_time(m[:, :9])
        errs.append(np.sqrt(np.mean(d**2, axis=0)))
    return float(np.mean(errs))


def fit_manual_weights(
    measured: MeasuredTrials,
    batch: SimulationBatch,
    params: EngineParams,
    subsample: int = 4,
    max_evaluations: int = 60,
) -> tuple[dict[str, FloatArray], pd.DataFrame]:
    """Group log-weights per left-out subject, and a table of the fits."""
    table = measured.table
    sid = table["subject_id"].to_numpy()
    meas = [measured.q_rad[measured.movement(i)] for i in range(len(table))]
    fits: dict[str, FloatArray] = {}
    rows = []
    for s in sorted(set(sid)):
        train = np.flatnonzero(sid != s)[::subsample]
        sub = batch.select(train)
        start = np.array([np.mean(np.log(batch.weights[train][:, list(GROUPS[g])])) for g in FREE])
        start -= np.mean(np.log(batch.weights[train][:, list(GROUPS["elbow"])]))
        res = minimize(_objective, start, args=(sub, [meas[i] for i in train], params),
                       method="Nelder-Mead",
                       options={"maxfev": max_evaluations, "xatol": 0.02,
                                "fatol": 1e-5})  # fmt: skip
        fits[s] = np.asarray(res.x, dtype=np.float64)
        rows.append({"left_out_subject": s, **{f"log_weight_{g}": float(v)
                                               for g, v in zip(FREE, res.x, strict=True)},
                     "log_weight_elbow": 0.0, "train_rms_deg": float(np.rad2deg(res.fun)),
                     "evaluations": int(res.nfev), "train_trials": len(train)})  # fmt: skip
    return fits, pd.DataFrame(rows)
