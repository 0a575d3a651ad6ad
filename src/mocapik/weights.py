"""Stage 3, weights: peak joint speeds regressed on target location, and the W they give.

The paper's method for the visual subsystem (and, by default, for the manual one): for every
trial and joint, the peak angular speed over the movement; its logarithm is regressed on the
target's place (design below: speeds are positive and their effects multiplicative, so a
log-linear model keeps every prediction positive); the predicted speed ``v`` at a target gives
the joint's weight ``W_ii = v^-exponent`` (a joint that moves fast is cheap). The default
exponent is 1, not the 2 first proposed: under the weighted pseudo-inverse
``qdot = W^-1 J^T (J W^-1 J^T)^-1 xdot`` a joint's speed scales as ``1 / W_ii``, so
``W_ii = 1 / v_i`` reproduces the regression's speed ratios while ``1 / v_i^2`` squares them
(measured on the built-in dataset, q3 RMS error non-coordinated vs coordinated: 4.77 vs 4.11
degrees, p = 0.32, with exponent 2; 5.11 vs 2.49 degrees, p = 0.002, with exponent 1). Fits are
leave-one-subject-out: a subject's weights never come from its own trials.

Design columns: intercept, ``a = azimuth / 90 deg``, ``a^2``, ``low`` (target 50 cm below eye
level), ``far`` (95 cm rather than 60 cm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.errors import MocapikError
from mocapik.joints import JOINT_IDS, JOINT_NAMES, MANUAL, VISUAL
from mocapik.measured_store import Measured

FloatArray = NDArray[np.float64]

TERMS = ("intercept", "azimuth", "azimuth_sq", "low", "far")
MIN_PEAK_SPEED_RAD_S = 1e-3  # a joint that does not move at all: log of this floor


class WeightsError(MocapikError):
    """The weights cannot be estimated (too few subjects or trials)."""


@dataclass(frozen=True)
class WeightsParams:
    """The ``[weights]`` table of the pipeline config.

    Attributes:
        manual: "regression" (peak-speed regression, default), "fixed", or "fit" (group
            weights fitted to the trials, leave-one-subject-out: :mod:`mocapik.weight_fit`).
        visual: "regression" (the paper's method, default) or "fixed", for q1-q3 and qv4-qv8.
        exponent: ``W_ii = v^-exponent`` for predicted peak speed v [rad/s].
        fixed: the 14 weights used by a "fixed" subsystem. Only ratios within a model matter,
            but a fixed subsystem beside a regressed one shares q1-q3 with it: give fixed
            weights on the regression's scale then (1 / predicted peak speed in rad/s).
    """

    manual: str = "regression"
    visual: str = "regression"
    exponent: float = 1.0
    fixed: tuple[float, ...] = (8.0, 10.0, 6.0, 4.0, 5.0, 1.0, 1.5, 2.0, 1.0, 8.0, 6.0, 4.0,
                                12.0, 4.0)  # fmt: skip

    def __post_init__(self) -> None:
        if self.manual not in ("regression", "fixed", "fit"):
            raise WeightsError(f"weights.manual must be regression, fixed or fit, got "
                               f"{self.manual!r}")  # fmt: skip
        if self.visual not in ("regression", "fixed"):
            raise WeightsError(f"weights.visual must be regression or fixed, got "
                               f"{self.visual!r}")  # fmt: skip
        if len(self.fixed) != 14 or not all(np.isfinite(self.fixed)) or min(self.fixed) <= 0:
            raise WeightsError("weights.fixed must be 14 positive numbers")
        if not np.isfinite(self.exponent) or self.exponent <= 0:
            raise WeightsError(f"weights.exponent must be positive, got {self.exponent}")


def design(azimuth_deg: FloatArray, low: FloatArray, far: FloatArray) -> FloatArray:
    """Design matrix (n, 5) of :data:`TERMS`."""
    a = np.asarray(azimuth_deg, dtype=np.float64) / 90.0
    ones = np.ones_like(a)
    return np.stack([ones, a, a * a, np.asarray(low, float), np.asarray(far, float)], axis=1)


def trial_design(table: pd.DataFrame) -> FloatArray:
    """The design matrix of a trial table (trials.csv columns)."""
    return design(
        table["target_azimuth_deg"].to_numpy(np.float64),
        (table["target_height"] == "low").to_numpy(np.float64),
        (table["target_distance_cm"].to_numpy(np.float64) > 77.5).astype(np.float64),
    )


def peak_speeds(measured: Measured) -> FloatArray:
    """Peak |dq/dt| [rad/s] of every trial and joint over its movement, (n, 14), read-only.

    :attr:`MeasuredTrials.peak_speed_rad_s`: computed once per trials object.
    """
    return measured.peak_speed_rad_s


def _fit(x: FloatArray, y: FloatArray) -> FloatArray:
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    return np.asarray(coef, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class SpeedModel:
    """The fitted regression of log peak speed, all joints at once.

    Attributes:
        coef: (5, 14) coefficients of :data:`TERMS` on log(peak speed [rad/s]).
        r2: (14,) coefficient of determination (log scale, all subjects).
        cv_rmse: (14,) leave-one-subject-out RMS prediction error (log scale).
        loso_coef: subject id -> (5, 14) coefficients fitted without that subject.
        exponent: the speed-to-weight exponent.
        note: how the fit departs from the paper's (one subject: fitted on all its trials,
            no leave-one-out; terms the targets do not span: minimum-norm coefficients).
    """

    coef: FloatArray
    r2: FloatArray
    cv_rmse: FloatArray
    loso_coef: dict[str, FloatArray]
    exponent: float
    note: str = ""

    def weights(self, x: FloatArray, subject_id: str | None = None) -> FloatArray:
        """W diagonal (n, 14) at design rows ``x``; with a subject, from its LOSO fit."""
        coef = self.coef if subject_id is None else self.loso_coef[subject_id]
        speed = np.exp(x @ coef)
        return np.asarray(speed ** (-self.exponent), dtype=np.float64)

    def predicted_speed(self, x: FloatArray, subject_id: str | None = None) -> FloatArray:
        """Predicted peak speed [rad/s], (n, 14)."""
        coef = self.coef if subject_id is None else self.loso_coef[subject_id]
        return np.asarray(np.exp(x @ coef), dtype=np.float64)


def _unspanned(x: FloatArray) -> list[str]:
    """The terms of :data:`TERMS` that the rows of ``x`` do not determine (in order)."""
    missing, rank = [], 0
    for k in range(x.shape[1]):
        new = int(np.linalg.matrix_rank(x[:, : k + 1]))
        if new == rank:
            missing.append(TERMS[k])
        rank = new
    return missing


def fit_speed_model(measured: Measured, params: WeightsParams) -> SpeedModel:
    """Fit the regression on every subject and leave-one-subject-out.

    With one subject the regression is fitted on all its trials (there is no one to leave
    out); terms the targets do not span (all targets at one distance, say) get minimum-norm
    coefficients: the weights at the targets measured are still determined. ``note`` says
    which applies.

    Raises:
        WeightsError: no trials.
    """
    table = measured.table
    if not len(table):
        raise WeightsError("the speed regression needs at least one reconstructed trial")
    x = trial_design(table)
    y = np.log(np.maximum(peak_speeds(measured), MIN_PEAK_SPEED_RAD_S))
    subjects = sorted(table["subject_id"].unique())
    notes = []
    if len(subjects) < 2:
        notes.append("one subject: fitted on all its trials, no leave-one-subject-out")
    missing = _unspanned(x)
    if missing:
        notes.append(f"the targets do not determine {', '.join(missing)}: minimum-norm "
                     "coefficients (weights hold at the targets measured only)")  # fmt: skip
    coef = _fit(x, y)
    resid = y - x @ coef
    ss_tot = np.sum((y - y.mean(axis=0)) ** 2, axis=0)
    r2 = 1.0 - np.sum(resid**2, axis=0) / np.where(ss_tot > 0, ss_tot, np.nan)
    loso: dict[str, FloatArray] = {}
    cv_err = np.empty_like(y)
    sid = table["subject_id"].to_numpy()
    for s in subjects:
        mine = sid == s
        others = ~mine
        loso[s] = _fit(x[others], y[others]) if others.any() else coef
        cv_err[mine] = y[mine] - x[mine] @ loso[s] if others.any() else np.nan
    cv_rmse = np.sqrt(np.mean(cv_err**2, axis=0))
    return SpeedModel(coef, r2, cv_rmse, loso, params.exponent, "; ".join(notes))


def fixed_speed_model(measured: Measured, params: WeightsParams) -> SpeedModel:
    """The weights ``params.fixed`` as a model, without any regression (both fixed).

    Its predicted speed is the one whose weight is the fixed one (``v = W^(-1/exponent)``),
    the same at every target.
    """
    coef = np.zeros((len(TERMS), 14))
    coef[0] = -np.log(np.asarray(params.fixed, dtype=np.float64)) / params.exponent
    nan = np.full(14, np.nan)
    subjects = sorted(str(s) for s in measured.table["subject_id"].unique())
    return SpeedModel(coef, nan, nan, {s: coef for s in subjects}, params.exponent,
                      "weights.manual = weights.visual = fixed: weights.fixed, no regression")


def trial_weights(measured: Measured, model: SpeedModel, params: WeightsParams) -> FloatArray:
    """Each trial's W diagonal (n, 14) from its subject's leave-one-out fit (or fixed, manual)."""
    table = measured.table
    x = trial_design(table)
    w = np.empty((len(table), 14))
    for s, idx in table.groupby("subject_id", sort=True).indices.items():
        w[idx] = model.weights(x[idx], str(s))
    fixed = np.asarray(params.fixed, dtype=np.float64)
    if params.manual == "fixed":
        manual_only = [j for j in MANUAL if j not in VISUAL]
        w[:, manual_only] = fixed[manual_only]
    if params.visual == "fixed":
        w[:, list(VISUAL)] = fixed[list(VISUAL)]
    return w


def weights_table(model: SpeedModel, joints: tuple[int, ...]) -> pd.DataFrame:
    """``tables/visual_weights.csv`` (or the manual one): per joint and target of the design.

    One row per joint x target (7 azimuths x 2 heights x 2 distances): the joint's fitted
    coefficients, R^2 and cross-validated error (log scale), the predicted peak speed [deg/s],
    and the weight W_ii (all-subject fit; normalised so the subsystem's weights at each target
    have geometric mean 1, since only their ratios matter).
    """
    az = np.repeat(np.arange(0.0, 91.0, 15.0), 4)
    low = np.tile([0.0, 0.0, 1.0, 1.0], 7)
    far = np.tile([0.0, 1.0, 0.0, 1.0], 7)
    x = design(az, low, far)
    speed = model.predicted_speed(x)[:, list(joints)]
    w = speed ** (-model.exponent)
    w = w / np.exp(np.mean(np.log(w), axis=1, keepdims=True))
    rows = []
    for k, j in enumerate(joints):
        for t in range(len(az)):
            rows.append({
                "joint": JOINT_IDS[j], "name": JOINT_NAMES[j],
                "target_azimuth_deg": az[t], "target_height": "low" if low[t] else "eye",
                "target_distance_cm": 95.0 if far[t] else 60.0,
                "predicted_peak_speed_deg_s": float(np.rad2deg(speed[t, k])),
                "weight": float(w[t, k]),
                **{f"coef_{term}": float(model.coef[i, j]) for i, term in enumerate(TERMS)},
                "r2_log": float(model.r2[j]), "cv_rmse_log": float(model.cv_rmse[j]),
                "note": model.note,
            })  # fmt: skip
    return pd.DataFrame(rows)
