"""Repeated-measures ANOVA of a fully within-subject design, with sphericity corrections.

For an effect (a set of factors), each subject's cell means are projected on orthonormal
contrasts: Helmert-type contrasts (orthogonal to the constant) for the effect's factors and the
normalised mean for the others. With ``z_s`` (n x p) the projected scores,

    SS_effect = n |mean(z)|^2,   SS_error = sum_s |z_s - mean(z)|^2,
    F = (SS_effect / p) / (SS_error / ((n - 1) p)),

the univariate repeated-measures F (it equals statsmodels' AnovaRM on balanced data). The
covariance S of ``z`` gives Greenhouse-Geisser ``eps = tr(S)^2 / (p tr(S^2))``, Huynh-Feldt
``(n p eps - 2) / (p (n - 1 - p eps))`` capped at 1 (as R's car and pingouin compute it), and
Mauchly's W = det(S) / (tr(S) / p)^p with the chi-square approximation
``-(n - 1 - (2 p^2 + p + 2) / (6 p)) ln W`` on ``p (p + 1) / 2 - 1`` degrees of freedom and
the second-order term of R's ``mauchly.test``.
Corrections need ``n - 1 >= p`` (otherwise S is singular and they are reported as NaN).
Effect sizes: partial eta squared ``SS_effect / (SS_effect + SS_error)`` and generalized eta
squared (as R's afex reports it, ``ges``).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapik.stats.distributions import chi2_sf, f_sf

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Effect:
    """One tested effect (all values NaN where not defined)."""

    effect: str
    df_effect: float
    df_error: float
    ss_effect: float
    ss_error: float
    f: float
    p: float
    eps_gg: float
    p_gg: float
    eps_hf: float
    p_hf: float
    mauchly_w: float
    mauchly_p: float
    partial_eta_sq: float
    generalized_eta_sq: float = float("nan")
    note: str = ""


def orthonormal_contrasts(k: int) -> FloatArray:
    """(k, k-1) orthonormal columns orthogonal to the constant vector."""
    basis = np.eye(k)[:, : k - 1] - np.eye(k)[:, 1:k]  # successive differences
    q, _ = np.linalg.qr(basis)
    return np.asarray(q, dtype=np.float64)


def _project(y: FloatArray, effect: tuple[int, ...]) -> FloatArray:
    """Scores (n, p) of the subjects' cell means y (n, k1, ..., km) for ``effect``."""
    z = y
    for axis in range(y.ndim - 1, 0, -1):
        k = y.shape[axis]
        mat = orthonormal_contrasts(k) if (axis - 1) in effect else np.full((k, 1), k**-0.5)
        z = np.moveaxis(np.tensordot(z, mat, axes=([axis], [0])), -1, axis)
    return z.reshape(y.shape[0], -1)


# Scores smaller than this fraction of the cell means' RMS are rounding, not differences: two
# identical conditions give scores of 1e-16 of the data, any real difference far more.
NUMERICAL_ZERO = 1e-9
NO_DIFFERENCE = ("no test: the differences this effect contrasts are zero to numerical "
                 "precision (identical conditions)")  # fmt: skip


def effect_test(y: FloatArray, effect: tuple[int, ...], name: str) -> Effect:
    """The effect of factors ``effect`` (axis numbers of ``y`` minus 1).

    An effect whose contrasts are all zero to numerical precision (relative to the cell
    means' size) is not tested: F, p and the corrections are NaN and ``note`` says why.
    """
    n = y.shape[0]
    y = np.asarray(y, dtype=np.float64)
    z = _project(y, effect)
    p = z.shape[1]
    df_eff, df_err = float(p), float((n - 1) * p)
    nan = float("nan")
    scale = float(np.sqrt(np.mean(y**2)))
    if float(np.max(np.abs(z), initial=0.0)) <= NUMERICAL_ZERO * scale:
        return Effect(name, df_eff, df_err, 0.0, 0.0, nan, nan, nan, nan, nan, nan, nan, nan,
                      nan, nan, NO_DIFFERENCE)  # fmt: skip
    mean = z.mean(axis=0)
    ss_eff = float(n * mean @ mean)
    dev = z - mean
    ss_err = float(np.sum(dev**2))
    f = (ss_eff / df_eff) / (ss_err / df_err) if ss_err > 0 else np.nan
    pval = f_sf(f, df_eff, df_err) if np.isfinite(f) else np.nan
    eta = ss_eff / (ss_eff + ss_err) if ss_eff + ss_err > 0 else np.nan
    eps_gg = eps_hf = p_gg = p_hf = w = p_w = nan
    if p == 1:
        eps_gg = eps_hf = 1.0
        p_gg = p_hf = pval
    elif n - 1 >= p and ss_err > 0:
        s = dev.T @ dev / (n - 1)
        tr = float(np.trace(s))
        eps_gg = tr**2 / (p * float(np.trace(s @ s)))
        eps_hf = min(1.0, (n * p * eps_gg - 2.0) / (p * (n - 1 - p * eps_gg)))
        if (n - 1 - p * eps_gg) <= 0:
            eps_hf = 1.0
        p_gg = f_sf(f, df_eff * eps_gg, df_err * eps_gg)
        p_hf = f_sf(f, df_eff * eps_hf, df_err * eps_hf)
        k = int(np.prod([y.shape[i + 1] for i in effect]))
        w, p_w = _mauchly(s, n - 1, k)
    return Effect(name, df_eff, df_err, ss_eff, ss_err, float(f), pval, eps_gg, p_gg, eps_hf,
                  p_hf, w, p_w, float(eta))  # fmt: skip


def _mauchly(s: FloatArray, df: int, k: int) -> tuple[float, float]:
    """Mauchly's W and its p value with R's second-order term (``mauchly.test``).

    ``k`` is the number of conditions of the effect; R uses it (not p) in one place of the
    second-order term, and so do we, to give R's p values.
    """
    d = s.shape[0]
    sign, logdet = np.linalg.slogdet(s)
    log_w = logdet - d * np.log(np.trace(s) / d) if sign > 0 else -np.inf
    if not np.isfinite(log_w):
        return 0.0, 0.0
    f = 1.0 - (2 * d**2 + d + 2) / (6 * d * df)
    w2 = (d + 2) * (d - 1) * (d - 2) * (2 * d**3 + 6 * d**2 + 3 * k + 2) / (288 * (df * d * f) ** 2)
    chi2 = -df * f * log_w
    dof = d * (d + 1) / 2 - 1
    p1 = chi2_sf(chi2, dof)
    p2 = chi2_sf(chi2, dof + 4)
    return float(np.exp(log_w)), p1 + w2 * (p2 - p1)


def rm_anova(y: FloatArray, factors: tuple[str, ...]) -> list[Effect]:
    """Every main effect and interaction of a within-subject design.

    Args:
        y: subjects' cell means, (n_subjects, k_1, ..., k_m), complete (no NaN).
        factors: the m factor names; interactions are named ``a:b``.

    Raises:
        ValueError: wrong shape, missing cells, or fewer than two subjects.
    """
    y = np.asarray(y, dtype=np.float64)
    if y.ndim != len(factors) + 1:
        raise ValueError(f"y has {y.ndim - 1} factor axes but {len(factors)} factor names")
    if not np.all(np.isfinite(y)):
        raise ValueError("y has missing (non-finite) cells; drop those subjects first")
    if y.shape[0] < 2:
        raise ValueError("a repeated-measures ANOVA needs at least 2 subjects")
    out = []
    for order in range(1, len(factors) + 1):
        for combo in itertools.combinations(range(len(factors)), order):
            out.append(effect_test(y, combo, ":".join(factors[i] for i in combo)))
    # Generalized eta squared (Olejnik & Algina 2003; afex's ges): with every factor measured,
    # SS_effect / (SS_effect + SS_subjects + the error SS of every effect).
    subject_means = y.reshape(y.shape[0], -1).mean(axis=1)
    cells = y[0].size
    ss_subjects = float(cells * np.sum((subject_means - subject_means.mean()) ** 2))
    errors = ss_subjects + sum(e.ss_error for e in out)
    return [dataclasses.replace(e, generalized_eta_sq=(
        e.ss_effect / (e.ss_effect + errors) if not e.note else float("nan")))
        for e in out]  # fmt: skip
