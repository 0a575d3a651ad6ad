"""``mocapik power``: designs checked, every study cached per seed, the tables and the curve."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from mocapik.cli.main import app
from mocapik.power import Design, PowerError, Study, like, run_study, studies, verdict_table


def test_a_design_that_cannot_be_judged_is_refused() -> None:
    with pytest.raises(PowerError, match="at least 2"):
        Design(subjects=(1,))
    with pytest.raises(PowerError, match="expected some of"):
        Design(truths=("sequential",))
    with pytest.raises(PowerError, match="at least 1"):
        Design(seeds=0)


def test_a_larger_design_reuses_every_study_already_run(tmp_path: Path) -> None:
    small = studies(Design(subjects=(4,), seeds=2), tmp_path)
    large = studies(Design(subjects=(4, 6), seeds=5), tmp_path)
    assert {s.path for s in small} < {s.path for s in large}
    assert len(large) == 2 * 5 * 3
    assert len({s.path for s in large}) == len(large)


def test_a_study_with_an_outcome_is_not_run_again(tmp_path: Path) -> None:
    path = tmp_path / "seed0.json"
    kept = {"truth": "coordinated", "subjects": 10, "verdict": "coordinated", "table2": {},
            "table3": {}}  # fmt: skip
    path.write_text(json.dumps(kept))
    study = Study("coordinated", 10, 3, 1.0, 0, str(path))
    assert run_study(study) == kept  # a paper-size study would take a minute


def test_a_damaged_outcome_is_run_again(tmp_path: Path) -> None:
    path = tmp_path / "seed0.json"
    path.write_text("{cut off")  # a run killed while writing it (outcomes are atomic; a disk)
    outcome = run_study(Study("joint-space", 2, 1, 1.0, 0, str(path)))
    assert outcome["verdict"] in {"coordinated", "noncoordinated", "neither", "undecided"}
    assert json.loads(path.read_text()) == outcome


def test_the_confusion_table_counts_verdicts_per_truth() -> None:
    seeds = pd.DataFrame({"truth": ["coordinated"] * 4 + ["joint-space"] * 2,
                          "subjects": [10] * 6,
                          "verdict": ["coordinated", "coordinated", "undecided", "neither",
                                      "neither", "coordinated"]})  # fmt: skip
    table = verdict_table(seeds).set_index("truth")
    assert table.loc["coordinated", "p_coordinated"] == 0.5
    assert table.loc["coordinated", "p_undecided"] == 0.25
    assert table.loc["coordinated", "p_right"] == 0.5
    assert table.loc["joint-space", "p_right"] == 0.5  # neither is the right verdict there
    assert table.loc["joint-space", "expected_verdict"] == "neither"


def test_power_runs_each_study_to_a_verdict_and_reuses_it(tmp_path: Path) -> None:
    out = tmp_path / "power"
    args = ["power", "--subjects", "2", "--repetitions", "1", "--seeds", "1", "--truth",
            "joint-space", "--out", str(out), "--workers", "1"]  # fmt: skip
    first = CliRunner().invoke(app, args)
    assert first.exit_code == 0, first.output
    assert "joint-space truth, 2 subjects, 1 seeds" in first.output
    verdicts = pd.read_csv(out / "power_verdicts.csv")
    assert list(verdicts["truth"]) == ["joint-space"]
    shares = verdicts[["p_coordinated", "p_noncoordinated", "p_neither", "p_undecided"]]
    assert shares.sum(axis=1).tolist() == [1.0]
    joints = pd.read_csv(out / "power_joints.csv")
    assert set(joints["table"]) == {2, 3} and len(joints) == 28
    assert (out / "power.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (seed_file,) = (out / "seeds").glob("*/seed0.json")
    outcome = json.loads(seed_file.read_text())
    assert outcome["verdict"] in {"coordinated", "noncoordinated", "neither", "undecided"}
    assert outcome["verdict"] == verdicts["expected_verdict"][0] or outcome["reason"]
    stamp = seed_file.stat().st_mtime_ns
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0, again.output
    assert seed_file.stat().st_mtime_ns == stamp  # read back, not run again
    assert pd.read_csv(out / "power_verdicts.csv").equals(verdicts)


def test_a_noise_free_pilot_gives_less_noise_than_the_default(tiny_clean: Path,
                                                              tmp_path: Path) -> None:  # fmt: skip
    pilot = like(tiny_clean, tmp_path)
    assert (pilot.subjects, pilot.repetitions) == (2, 1)
    assert 0.0 < pilot.residual_mm < pilot.reference_residual_mm
    assert pilot.noise_scale == round(pilot.residual_mm / pilot.reference_residual_mm, 2)
    # Its peak-speed regression's error against a synthetic study's: the weights' spread.
    assert pilot.spread > 0.0 and pilot.reference_spread > 0.0
    assert pilot.variability_scale == round(pilot.spread / pilot.reference_spread, 2)


def test_the_variability_scale_spreads_the_synthetic_weights() -> None:
    from mocapik.synth import SynthOptions, generate

    def spread(scale: float) -> float:
        ds = generate(SynthOptions(subjects=6, repetitions=1, seed=1, variability_scale=scale))
        return float(np.std([s.log_weight_offset for s in ds.subjects]))

    base = spread(1.0)
    assert spread(0.0) == 0.0
    assert spread(2.0) == pytest.approx(2.0 * base, rel=1e-12)  # the same draws, scaled
