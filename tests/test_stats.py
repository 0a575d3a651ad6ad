"""Repeated-measures ANOVA against published values, statsmodels and pingouin."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mocapik.stats import orthonormal_contrasts, rm_anova

DATA = Path(__file__).parent / "data"


def _cells(frame: pd.DataFrame, subject: str, factors: list[str], dv: str) -> np.ndarray:
    means = frame.groupby([subject, *factors])[dv].mean()
    levels = [sorted(frame[f].unique()) for f in factors]
    index = pd.MultiIndex.from_product([sorted(frame[subject].unique()), *levels])
    shape = (frame[subject].nunique(), *(len(x) for x in levels))
    return means.reindex(index).to_numpy().reshape(shape)


def test_contrasts_are_orthonormal_and_orthogonal_to_the_mean() -> None:
    for k in (2, 3, 7):
        c = orthonormal_contrasts(k)
        np.testing.assert_allclose(c.T @ c, np.eye(k - 1), atol=1e-12)
        np.testing.assert_allclose(c.sum(axis=0), 0.0, atol=1e-12)


def test_maxwell_delaney_table_12_1_published_values() -> None:
    frame = pd.read_csv(DATA / "maxwell_delaney_2004_table12_1.csv")
    y = _cells(frame, "id", ["angle", "noise"], "rt")
    res = {e.effect: e for e in rm_anova(y, ("angle", "noise"))}
    angle, noise, inter = res["angle"], res["noise"], res["angle:noise"]
    assert (angle.df_effect, angle.df_error) == (2, 18)
    assert (noise.df_effect, noise.df_error) == (1, 9)
    for eff, f, ss, ss_err, p in (
        (angle, 40.7191011, 289920, 64080, 2.086763e-07),
        (noise, 33.7659574, 285660, 76140, 2.559737e-04),
        (inter, 45.3103448, 105120, 20880, 9.424093e-08),
    ):
        assert eff.f == pytest.approx(f, abs=5e-8)
        assert eff.ss_effect == pytest.approx(ss, rel=1e-12)
        assert eff.ss_error == pytest.approx(ss_err, rel=1e-12)
        assert eff.p == pytest.approx(p, rel=5e-7)
    assert angle.eps_gg == pytest.approx(0.9616365, abs=5e-8)
    assert inter.eps_gg == pytest.approx(0.9039771, abs=5e-8)
    assert angle.p_gg == pytest.approx(3.401705e-07, rel=5e-7)
    assert inter.p_gg == pytest.approx(3.453931e-07, rel=5e-7)


def test_statsmodels_three_way_data_set_reproduces_ez() -> None:
    frame = pd.read_csv(DATA / "statsmodels_anova_rm_test_data.csv")
    y = _cells(frame, "id", ["A", "B", "D"], "DV")
    res = {e.effect: e for e in rm_anova(y, ("A", "B", "D"))}
    expected = {"A": 8.7650709, "B": 8.4985785, "D": 20.5076546, "A:B": 0.8457797,
                "A:D": 21.7593382, "B:D": 6.2416695, "A:B:D": 5.4253359}  # fmt: skip
    for name, f in expected.items():
        assert res[name].f == pytest.approx(f, abs=5e-7), name


def _random_design(seed: int, n: int = 9) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for s in range(n):
        subj = rng.normal(0, 1)
        for c in range(2):
            for h in range(2):
                for e in range(7):
                    for d in range(2):
                        value = subj + 0.3 * c + 0.2 * c * h + 0.05 * e * c + rng.normal(0, 1)
                        rows.append((f"s{s}", c, h, e, d, value))
    return pd.DataFrame(rows, columns=["subject", "coord", "height", "ecc", "dist", "y"])


def test_four_way_design_equals_statsmodels_anovarm() -> None:
    from statsmodels.stats.anova import AnovaRM

    frame = _random_design(1)
    factors = ["coord", "height", "ecc", "dist"]
    ours = {e.effect: e for e in rm_anova(_cells(frame, "subject", factors, "y"), tuple(factors))}
    table = AnovaRM(frame, "y", "subject", within=factors).fit().anova_table
    assert len(ours) == len(table) == 15
    for name, row in table.iterrows():
        eff = ours[str(name)]
        assert eff.f == pytest.approx(row["F Value"], rel=1e-9)
        assert eff.df_effect == row["Num DF"] and eff.df_error == row["Den DF"]
        assert eff.p == pytest.approx(row["Pr > F"], rel=1e-7, abs=1e-14)


# pingouin 0.7 calls a pandas API that pandas 3.1 deprecates; not our code.
@pytest.mark.filterwarnings("ignore:The inplace keyword")
def test_collapsed_two_way_equals_pingouin_with_corrections() -> None:
    import pingouin as pg
    frame = _random_design(2)
    collapsed = frame.groupby(["subject", "coord", "ecc"], as_index=False)["y"].mean()
    y = _cells(collapsed, "subject", ["coord", "ecc"], "y")
    ours = {e.effect: e for e in rm_anova(y, ("coord", "ecc"))}
    theirs = pg.rm_anova(collapsed, dv="y", within=["coord", "ecc"], subject="subject",
                         correction=True)  # fmt: skip
    theirs = theirs.set_index("Source")
    assert ours["coord"].f == pytest.approx(theirs.loc["coord", "F"], rel=1e-9)
    assert ours["coord:ecc"].f == pytest.approx(theirs.loc["coord * ecc", "F"], rel=1e-9)
    assert ours["ecc"].eps_gg == pytest.approx(theirs.loc["ecc", "eps"], rel=1e-9)
    one = pg.rm_anova(collapsed, dv="y", within="ecc", subject="subject", correction=True)
    y1 = _cells(collapsed, "subject", ["ecc"], "y")
    (ecc,) = rm_anova(y1, ("ecc",))
    assert ecc.f == pytest.approx(one["F"].iloc[0], rel=1e-9)
    assert ecc.p_gg == pytest.approx(one["p_GG_corr"].iloc[0], rel=1e-9)
    assert ecc.mauchly_w == pytest.approx(one["W_spher"].iloc[0], rel=1e-9)
    assert ecc.mauchly_p == pytest.approx(one["p_spher"].iloc[0], rel=1e-9)
    hf = pg.epsilon(collapsed, dv="y", within="ecc", subject="subject", correction="hf")
    assert ecc.eps_hf == pytest.approx(min(1.0, hf), rel=1e-9)


def test_coordination_effect_on_balanced_data_matches_pingouin_collapsed() -> None:
    """The 4-way coordination and coordination x height equal the collapsed 2-way (pingouin)."""
    import pingouin as pg
    frame = _random_design(3)
    factors = ("coord", "height", "ecc", "dist")
    ours = {e.effect: e for e in rm_anova(_cells(frame, "subject", list(factors), "y"), factors)}
    collapsed = frame.groupby(["subject", "coord", "height"], as_index=False)["y"].mean()
    theirs = pg.rm_anova(collapsed, dv="y", within=["coord", "height"], subject="subject")
    theirs = theirs.set_index("Source")
    assert ours["coord"].f == pytest.approx(theirs.loc["coord", "F"], rel=1e-9)
    assert ours["coord:height"].f == pytest.approx(theirs.loc["coord * height", "F"], rel=1e-9)


def test_missing_cells_and_tiny_samples_are_refused_or_flagged() -> None:
    y = np.random.default_rng(0).normal(size=(5, 2, 7))
    res = {e.effect: e for e in rm_anova(y, ("a", "b"))}
    assert np.isnan(res["b"].eps_gg)  # 7 levels need n - 1 >= 6
    y[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="missing"):
        rm_anova(y, ("a", "b"))


@pytest.mark.filterwarnings("ignore:The inplace keyword")
def test_generalized_eta_squared_equals_pingouin_and_r_ez() -> None:
    # pingouin's ng2 is R ez / afex's ges (Bakeman 2005) for within-subject designs.
    import pingouin as pg

    frame = pd.read_csv(DATA / "maxwell_delaney_2004_table12_1.csv")
    y = _cells(frame, "id", ["angle", "noise"], "rt")
    ours = {e.effect: e.generalized_eta_sq for e in rm_anova(y, ("angle", "noise"))}
    theirs = pg.rm_anova(frame, dv="rt", within=["angle", "noise"], subject="id",
                         effsize="ng2").set_index("Source")["ng2"]  # fmt: skip
    assert ours["angle"] == pytest.approx(theirs["angle"], rel=1e-9)
    assert ours["noise"] == pytest.approx(theirs["noise"], rel=1e-9)
    assert ours["angle:noise"] == pytest.approx(theirs["angle * noise"], rel=1e-9)


def test_identical_conditions_are_no_effect_not_a_significant_one() -> None:
    # Two identical models: their differences are rounding (1e-16 of the data); a test of
    # them gave F = 77, p = 1e-5 before. Noise of 1e-15 relative stands for that rounding.
    rng = np.random.default_rng(4)
    y = rng.gamma(3.0, 1.0, (8, 1, 2, 3))
    y = np.concatenate([y, y * (1 + 1e-15 * rng.standard_normal(y.shape))], axis=1)
    res = {e.effect: e for e in rm_anova(y, ("coord", "height", "ecc"))}
    for name in ("coord", "coord:height", "coord:ecc", "coord:height:ecc"):
        assert np.isnan(res[name].f) and np.isnan(res[name].p), name
        assert "zero to numerical precision" in res[name].note
        assert np.isnan(res[name].generalized_eta_sq)
    assert np.isfinite(res["height"].f) and res["height"].note == ""
    # A real difference, however small against the data, is tested.
    y[:, 1] += 1e-6 * rng.standard_normal(y[:, 1].shape)
    assert np.isfinite(rm_anova(y, ("coord", "height", "ecc"))[0].f)


def test_the_distributions_are_scipy_stats_to_the_bit() -> None:
    """mocapik.stats.distributions (scipy.special, so that a run needs no scipy.stats) gives
    scipy.stats' numbers exactly, below the support too."""
    from scipy import stats

    from mocapik.stats.distributions import chi2_sf, f_sf, t_ppf, t_sf

    rng = np.random.default_rng(11)
    for _ in range(2000):
        x, a, b = rng.exponential(3.0), rng.uniform(0.3, 30.0), rng.uniform(0.5, 300.0)
        assert f_sf(x, a, b) == stats.f.sf(x, a, b)
        assert chi2_sf(x, a) == stats.chi2.sf(x, a)
        t, p = rng.normal(0.0, 3.0), rng.uniform(0.5, 0.9999)
        assert t_sf(t, b) == stats.t.sf(t, b)
        assert t_ppf(p, b) == stats.t.ppf(p, b)
    assert f_sf(-1.0, 2, 5) == stats.f.sf(-1.0, 2, 5) == 1.0
    assert chi2_sf(-3.0, 5) == stats.chi2.sf(-3.0, 5) == 1.0
    assert np.isnan(f_sf(np.nan, 2, 5)) and np.isnan(chi2_sf(np.nan, 5))
