"""The statistics stage on trial-error tables: missing cells, Holm, Tables 2-3 (issue 6)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.multitest import multipletests

from mocapik.joints import JOINT_IDS
from mocapik.statistics import anova_table, mixed_model_sensitivity, paper_table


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
    from mocapik.statistics import holm

    np.testing.assert_allclose(holm(np.array([0.04, 0.01, 0.03])), [0.06, 0.03, 0.06],
                               rtol=0, atol=1e-15)  # fmt: skip
    np.testing.assert_allclose(holm(np.array([0.5, 0.6])), [1.0, 1.0])
