"""The study's verdict (mocapik.verdict, docs/verdict.md): each outcome, the scores, the power."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mocapik.evaluate import normalise_time
from mocapik.joints import N_JOINTS
from mocapik.measured import MeasuredTrials
from mocapik.simulation import SimulatedTrials
from mocapik.verdict import (
    SCORE_COLUMNS,
    VerdictParams,
    decide,
    path_scores,
    subjects_for_power,
)


def _scores(n_subjects: int, *, coordinated: float, noncoordinated: float, ratio_c: float,
            ratio_n: float, spread: float = 0.05, seed: int = 0) -> pd.DataFrame:  # fmt: skip
    """Per-trial scores [deg] with the given means: shared joints, path ratios to baselines."""
    rng = np.random.default_rng(seed)
    rows = []
    for s in range(n_subjects):
        subject = rng.normal(1.0, 0.1)
        for t in range(20):
            c = coordinated * subject * rng.lognormal(0.0, spread)
            n = noncoordinated * subject * rng.lognormal(0.0, spread)
            c_path = 3.0 * subject * rng.lognormal(0.0, spread)
            n_path = 3.2 * subject * rng.lognormal(0.0, spread)
            rows.append((f"S{s:02d}", f"T{t:03d}", c_path, n_path,
                         c_path / ratio_c * rng.lognormal(0.0, spread),
                         n_path / ratio_n * rng.lognormal(0.0, spread), c, n))  # fmt: skip
    return pd.DataFrame(rows, columns=list(SCORE_COLUMNS))


@pytest.mark.parametrize(("kwargs", "expected"), [
    ({"coordinated": 2.0, "noncoordinated": 3.0, "ratio_c": 0.65, "ratio_n": 0.8}, "coordinated"),
    ({"coordinated": 3.0, "noncoordinated": 2.0, "ratio_c": 0.7, "ratio_n": 0.64},
     "noncoordinated"),
    ({"coordinated": 2.5, "noncoordinated": 2.5, "ratio_c": 1.01, "ratio_n": 1.03}, "neither"),
    ({"coordinated": 2.0, "noncoordinated": 3.0, "ratio_c": 1.02, "ratio_n": 1.05}, "neither"),
    ({"coordinated": 2.5, "noncoordinated": 2.5, "ratio_c": 0.65, "ratio_n": 0.66}, "undecided"),
    ({"coordinated": 2.0, "noncoordinated": 3.0, "ratio_c": 0.9, "ratio_n": 0.95}, "undecided"),
])  # fmt: skip
def test_each_verdict_follows_the_rule(kwargs: dict[str, float], expected: str) -> None:
    row = decide(_scores(10, **kwargs)).iloc[0]
    assert row["verdict"] == expected, row["reason"]
    assert row["alpha"] == 0.05 and row["margin"] == 0.10
    assert row["path_joints"].split() == ["q1", "q2", "q3", "qm4", "qm5", "qm6", "qm7", "qm8",
                                          "qm9"]  # fmt: skip
    assert row["compared_joints"] == "q1 q2 q3"
    c = kwargs["ratio_c"]
    assert row["coordinated_path_ratio"] == pytest.approx(c, rel=0.03)
    assert row["coordinated_path_ratio_low"] < row["coordinated_path_ratio"]
    assert row["coordinated_path_ratio"] < row["coordinated_path_ratio_high"]


def test_undecided_says_what_would_decide_it() -> None:
    scores = _scores(3, coordinated=2.4, noncoordinated=2.5, ratio_c=0.65, ratio_n=0.66,
                     spread=0.5)  # fmt: skip
    row = decide(scores).iloc[0]
    assert row["verdict"] == "undecided"
    assert "subjects would give 80% power" in row["reason"]


def test_one_subject_is_undecided_with_the_reason() -> None:
    row = decide(_scores(1, coordinated=2.0, noncoordinated=3.0, ratio_c=0.6,
                         ratio_n=0.8)).iloc[0]  # fmt: skip
    assert row["verdict"] == "undecided" and "at least 2" in row["reason"]


def test_the_margin_is_a_parameter() -> None:
    scores = _scores(10, coordinated=2.0, noncoordinated=3.0, ratio_c=0.85, ratio_n=0.9)
    assert decide(scores, VerdictParams(margin=0.05)).iloc[0]["verdict"] == "coordinated"
    assert decide(scores, VerdictParams(margin=0.30)).iloc[0]["verdict"] == "neither"


def test_subjects_for_power_agrees_with_statsmodels() -> None:
    from statsmodels.stats.power import TTestPower

    rng = np.random.default_rng(4)
    for effect in (0.4, 0.8, 1.5):
        diff = rng.normal(0.0, 1.0, 12)
        diff = (diff - diff.mean()) / diff.std(ddof=1) + effect  # exactly that effect size
        n = subjects_for_power(diff, 0.05)
        oracle = TTestPower().solve_power(effect_size=effect, alpha=0.05, power=0.8,
                                          alternative="two-sided")  # fmt: skip
        assert n == int(np.ceil(oracle)), (effect, n, oracle)
    assert subjects_for_power(np.zeros(5), 0.05) is None


def _trials(rng: np.random.Generator) -> tuple[MeasuredTrials, SimulatedTrials]:
    """Three trials of different lengths, random paths, two subjects."""
    lengths, pads = np.array([40, 55, 40]), np.array([5, 3, 7])
    total = lengths + 2 * pads
    start = np.concatenate([[0], np.cumsum(total)])
    q = np.cumsum(rng.normal(0.0, 0.01, (int(start[-1]), N_JOINTS)), axis=0)
    table = pd.DataFrame({"subject_id": ["S1", "S1", "S2"], "trial_id": ["A", "B", "C"],
                          "onset_index": pads, "offset_index": pads + lengths - 1})
    measured = MeasuredTrials(table=table, time_s=np.zeros(len(q)), q_rad=q,
                              fingertip_m=np.zeros((len(q), 3)), residual_rms_mm=np.zeros(len(q)),
                              residual_max_mm=np.zeros(len(q)), trial_start=start, linkages={},
                              sampling_hz=100.0)  # fmt: skip
    sim_q = rng.normal(0.0, 0.2, (3, 3, int(lengths.max()), N_JOINTS))
    sim = SimulatedTrials(models=("manual", "visual", "coordinated"), q_rad=sim_q,
                          n_samples=lengths, flags=np.zeros((3, 3), np.int64),
                          max_error_m=np.zeros((3, 3)), max_error_image=np.zeros((3, 3)))
    return measured, sim


def test_path_scores_match_a_trial_by_trial_loop() -> None:
    measured, sim = _trials(np.random.default_rng(9))
    scores = path_scores(measured, sim, np.array([True, False, True]))
    assert list(scores["trial_id"]) == ["A", "C"]
    for row in scores.itertuples(index=False):
        i = ["A", "B", "C"].index(row.trial_id)
        on = measured.trial_start[i] + measured.table["onset_index"][i]
        k = int(measured.table["offset_index"][i] - measured.table["onset_index"][i] + 1)
        meas = measured.q_rad[on:on + k, :9]
        for model, index in (("coordinated", 2), ("noncoordinated", 0)):
            pred = sim.q_rad[index, i, :k, :9]
            tau = np.linspace(0.0, 1.0, k)[:, None]
            s = tau**3 * (10 - 15 * tau + 6 * tau**2)
            base = meas[0] + (pred[-1] - meas[0]) * s
            rms = [np.sqrt(np.mean((np.interp(np.linspace(0, 1, 101), np.linspace(0, 1, k),
                                               p[:, j]) -
                                     np.interp(np.linspace(0, 1, 101), np.linspace(0, 1, k),
                                               meas[:, j]))**2)) for j in range(9)
                   for p in [pred]]  # fmt: skip
            rms_base = np.sqrt(np.mean((normalise_time(base) - normalise_time(meas))**2, axis=0))
            assert getattr(row, f"{model}_deg") == pytest.approx(np.rad2deg(np.mean(rms)),
                                                                 rel=1e-12)
            assert getattr(row, f"{model}_shared_deg") == pytest.approx(
                np.rad2deg(np.mean(rms[:3])), rel=1e-12)
            assert getattr(row, f"{model}_joint_space_deg") == pytest.approx(
                np.rad2deg(rms_base.mean()), rel=1e-12)
