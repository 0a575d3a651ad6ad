"""The tail probabilities and quantiles of the F, chi-squared and Student t distributions.

The special functions that scipy.stats' distributions call for these very values (the same
numbers to the bit, tested against scipy.stats), without importing scipy.stats: its import is
slow and falls in a run's serial part, where nothing else needs it.
"""

from __future__ import annotations

from scipy import special


def f_sf(f: float, df_num: float, df_den: float) -> float:
    """P(F > ``f``) for F(``df_num``, ``df_den``) (``scipy.stats.f.sf``)."""
    return 1.0 if f < 0.0 else float(special.fdtrc(df_num, df_den, f))


def chi2_sf(x: float, df: float) -> float:
    """P(X > ``x``) for chi-squared with ``df`` degrees of freedom (``scipy.stats.chi2.sf``)."""
    return 1.0 if x < 0.0 else float(special.chdtrc(df, x))


def t_sf(t: float, df: float) -> float:
    """P(T > ``t``) for Student's t with ``df`` degrees of freedom (``scipy.stats.t.sf``)."""
    return float(special.stdtr(df, -t))


def t_ppf(p: float, df: float) -> float:
    """The ``p`` quantile of Student's t with ``df`` degrees of freedom (``scipy.stats.t.ppf``)."""
    return float(special.stdtrit(df, p))
