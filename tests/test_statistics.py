"""The statistics stage on trial-error tables: missing cells, Holm, Tables 2-3 (issue 6)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.multitest import multipletests

from mocapik.joints import JOINT_IDS
from mocapik.stats.tables import anova_table, mixed_model_sensitivity, paper_table


def _errors(n_subjects: int = 9, reps: int = 2, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for s in range(n_subjects):
        for az in range(0, 91, 15):
            for h in ("eye", "low"):
                for d in (60.0, 95.0):
                    for r in range(reps):
                        for m, shift in (("noncoordinated", 1.0), ("coordinated", 0.0)):
                            for j in JOINT_IDS:
                                v = 3 + shift * (j == "q3") + 0.01 * az + rng.normal(0, 0.5)
                                rows.append((f"S{s}", f"T{az}{h}{d}{r}", float(az), h, d, r, m,
                                             j, v, v - 3))  # fmt: skip
    return pd.DataFrame(rows, columns=["subject_id", "trial_id", "target_azimuth_deg",
                                       "target_height", "target_distance_cm", "repetition",
                                       "model", "joint", "rms_deg", "end_error_deg"])  # fmt: skip


def test_complete_design_and_holm() -> None:
    errors = _errors()
    anova = anova_table(errors)
    assert anova["effect"].nunique() == 15 and (anova["n_subjects"] == 9).all()
    coord = anova[(anova.measure == "rms") & (anova.effect == "coordination")]
    np.testing.assert_allclose(coord["p_holm"], multipletests(coord["p_reported"],
                                                              method="holm")[1])  # fmt: skip
    t2 = paper_table(errors, anova, "rms").set_index("joint")
    assert t2.loc["q3", "p_coordination"] < 1e-6 and t2.loc["q3", "significant"]
    assert t2.loc["q3", "noncoordinated_mean_deg"] == pytest.approx(
        t2.loc["q3", "coordinated_mean_deg"] + 1.0, abs=0.1)
    ecc = anova[(anova.effect == "eccentricity")]
    assert (ecc["correction"] == "GG").all() and ecc["eps_gg"].between(1 / 6, 1).all()


def test_missing_cells_drop_the_subject_and_say_so() -> None:
    errors = _errors()
    gone = (errors.subject_id == "S3") & (errors.target_azimuth_deg == 45) & \
        (errors.target_height == "low") & (errors.joint == "q3")  # fmt: skip
    anova = anova_table(errors[~gone])
    q3 = anova[(anova.joint == "q3") & (anova.measure == "rms")]
    assert (q3["n_subjects"] == 8).all() and (q3["subjects_dropped"] == "S3").all()
    assert q3["note"].str.contains("dropped \\(missing cells\\): S3").all()
    other = anova[(anova.joint == "q1") & (anova.measure == "rms")]
    assert (other["n_subjects"] == 9).all()
    sens = mixed_model_sensitivity(errors[~gone], anova)
    assert set(sens["joint"]) == {"q3"} and sens["note"].str.contains("sensitivity").all()
    rms = sens[sens.measure == "rms"].iloc[0]
    assert rms["n_subjects"] == 9 and rms["estimate_deg"] == pytest.approx(-1.0, abs=0.15)


def test_too_few_subjects_for_greenhouse_geisser() -> None:
    anova = anova_table(_errors(n_subjects=5))
    ecc = anova[anova.effect == "eccentricity"]
    assert (ecc["correction"] == "none").all()
    assert ecc["note"].str.contains("needs n - 1 >= df").all()


def test_holm_by_hand() -> None:
    # Holm (1979): sort p ascending, multiply the i-th smallest (0-based) by m - i, take the
    # running maximum, cap at 1. Worked by hand: 0.01 * 3 = 0.03, 0.03 * 2 = 0.06, then
    # 0.04 * 1 = 0.04 raised to the running maximum 0.06.
    from mocapik.stats.tables import holm

    np.testing.assert_allclose(holm(np.array([0.04, 0.01, 0.03])), [0.06, 0.03, 0.06],
                               rtol=0, atol=1e-15)  # fmt: skip
    np.testing.assert_allclose(holm(np.array([0.5, 0.6])), [1.0, 1.0])
    # And statsmodels' Holm, ties and all, as the oracle (few calls: each runs a full garbage
    # collection, 0.2 s in a busy test worker).
    rng = np.random.default_rng(3)
    for n in (1, 2, 5, 14, 28):
        for _ in range(3):
            p = rng.random(n) ** 3
            p[rng.integers(n)] = p[0]
            np.testing.assert_allclose(holm(p), multipletests(p, method="holm")[1], rtol=0,
                                       atol=1e-15)  # fmt: skip


def test_significance_follows_the_papers_rule_and_says_the_direction() -> None:
    errors = _errors()
    # q3: coordinated better by 1 degree (the generator); qm6: coordinated worse by 1 degree;
    # qm7: better by 0.01 degree, far below the noise; qv8: the two models identical.
    worse = (errors.joint == "qm6") & (errors.model == "coordinated")
    errors.loc[worse, "rms_deg"] += 1.0
    tiny = (errors.joint == "qm7") & (errors.model == "noncoordinated")
    errors.loc[tiny, "rms_deg"] += 0.01
    same = errors.joint == "qv8"
    non = errors[same & (errors.model == "noncoordinated")]["rms_deg"].to_numpy()
    errors.loc[same & (errors.model == "coordinated"), "rms_deg"] = non
    anova = anova_table(errors)
    t2 = paper_table(errors, anova, "rms").set_index("joint")
    assert t2.loc["q3", "significance"] == "improvement" and t2.loc["q3", "significant"]
    assert t2.loc["qm6", "significance"] == "worsening" and not t2.loc["qm6", "significant"]
    assert t2.loc["qm7", "significance"] == "" and not t2.loc["qm7", "significant"]
    assert np.isnan(t2.loc["qv8", "p_coordination"]) and not t2.loc["qv8", "significant"]
    assert "zero to numerical precision" in t2.loc["qv8", "note"]
    # The paired difference and its confidence interval, by hand for q3.
    sel = errors[errors.joint == "q3"].groupby(["model", "subject_id"])["rms_deg"].mean()
    diff = (sel["coordinated"] - sel["noncoordinated"]).to_numpy()
    from scipy import stats

    half = stats.t.ppf(0.975, len(diff) - 1) * diff.std(ddof=1) / np.sqrt(len(diff))
    assert t2.loc["q3", "difference_mean_deg"] == pytest.approx(diff.mean(), rel=1e-12)
    assert t2.loc["q3", "difference_ci_high_deg"] == pytest.approx(diff.mean() + half, rel=1e-12)
    assert 0 < t2.loc["q3", "partial_eta_sq_coordination"] <= 1
    assert 0 < t2.loc["q3", "generalized_eta_sq_coordination"] < t2.loc[
        "q3", "partial_eta_sq_coordination"]


def test_sensitivity_table_says_why_it_is_empty() -> None:
    errors = _errors(n_subjects=4, reps=1)
    table = mixed_model_sensitivity(errors, anova_table(errors))
    assert len(table) == 1 and "not needed: no joint's ANOVA dropped a subject" in table.note[0]


def test_a_factor_with_one_level_is_dropped_and_named() -> None:
    errors = _errors(n_subjects=6, reps=1)
    near = errors[errors.target_distance_cm == 60.0]  # one distance only
    anova = anova_table(near)
    assert not anova.effect.str.contains("distance").any()
    assert anova.effect.nunique() == 7  # coordination x height x eccentricity
    assert anova.note.str.contains(r"one level dropped from the design: distance \(60.0\)").all()
    assert (anova.levels == "coordination 2 x height 2 x eccentricity 7").all()
    t2 = paper_table(near, anova, "rms").set_index("joint")
    assert t2.loc["q3", "significant"]  # the coordination effect is still tested
    eye = near[near.target_height == "eye"]  # and one height
    anova = anova_table(eye)
    assert (anova.levels == "coordination 2 x eccentricity 7").all()
    assert set(anova.effect) == {"coordination", "eccentricity", "coordination:eccentricity"}


def test_per_subject_differences_are_what_the_tables_average() -> None:
    from mocapik.stats.tables import subject_differences

    errors = _errors(n_subjects=5, reps=2)
    diffs = subject_differences(errors)
    assert len(diffs) == 2 * 14 * 5
    t2 = paper_table(errors, anova_table(errors), "rms").set_index("joint")
    mine = diffs[diffs.measure == "rms"].groupby("joint")["difference_deg"].mean()
    np.testing.assert_allclose(mine.reindex(t2.index), t2["difference_mean_deg"], rtol=1e-12)
    q3 = diffs[(diffs.measure == "rms") & (diffs.joint == "q3")]
    assert (q3.difference_deg < 0).all()  # the generator makes coordination better on q3


def test_targets_anywhere_are_binned_into_the_levels_asked_for() -> None:
    from mocapik.design_bins import DesignBins
    from mocapik.stats.tables import binned

    errors = _errors(n_subjects=6, reps=1)
    rng = np.random.default_rng(2)
    # Each subject's targets a few degrees off the nominal azimuths, and not the same ones:
    # as levels, every cell would have one subject.
    jitter = {s: rng.uniform(-6, 6, 7) for s in errors.subject_id.unique()}
    az = errors.target_azimuth_deg.to_numpy()
    errors["target_azimuth_deg"] = np.clip(
        az + np.array([jitter[s][int(a // 15)] for s, a in zip(errors.subject_id, az,
                                                                strict=True)]), 0, 90)  # fmt: skip
    raw = anova_table(errors)
    assert (raw.n_subjects < 2).all()  # nobody has every cell
    bins = DesignBins(eccentricity_bins_deg=(0.0, 30.0, 60.0, 90.0))
    grouped = binned(errors, bins)
    assert sorted(grouped.target_azimuth_deg.unique()) == [15.0, 45.0, 75.0]
    anova = anova_table(grouped)
    assert (anova.n_subjects == 6).all()
    assert (anova.levels == "coordination 2 x height 2 x eccentricity 3 x distance 2").all()
    with pytest.raises(ValueError, match="two or more increasing edges"):
        DesignBins(distance_bins_cm=(95.0, 60.0))


def test_bins_are_a_statistics_parameter() -> None:
    from mocapik.pipeline.config import ConfigError, load_config, stage_params

    config = load_config(overrides=["statistics.eccentricity_bins_deg=[0, 45, 90]"])
    assert stage_params(config).statistics.eccentricity_bins_deg == (0.0, 45.0, 90.0)
    with pytest.raises(ConfigError, match="must be a list of numbers"):
        load_config(overrides=["statistics.distance_bins_cm=['near']"])
