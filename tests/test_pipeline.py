"""`mocapik run`: outputs per the data contract, cache, lock, reproducibility, CLI (issues 5-7)."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from mocapik.cli.main import app
from mocapik.joints import JOINT_IDS, JOINT_NAMES
from mocapik.pipeline.cache import LockedError, run_lock
from mocapik.pipeline.config import ConfigError, load_config
from mocapik.pipeline.runner import RunError, run_pipeline
from mocapik.synth import SynthOptions, generate, write_dataset

TABLES = ("table2_rms.csv", "table3_end_posture.csv", "anova.csv", "trial_errors.csv",
          "visual_weights.csv", "quarantine.csv")  # fmt: skip
PAPER_COLUMNS = ["joint", "name", "noncoordinated_mean_deg", "noncoordinated_se_deg",
                 "coordinated_mean_deg", "coordinated_se_deg", "p_coordination",
                 "p_coordination_x_height", "p_coordination_x_eccentricity"]  # fmt: skip


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("pipe") / "small"
    write_dataset(generate(SynthOptions(subjects=3, repetitions=1, seed=3,
                                        artifacts="realistic")), out)  # fmt: skip
    return out


@pytest.fixture(scope="module")
def first_run(small: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("pipe") / "out"
    result = run_pipeline(small, out)
    assert result.stages_run == ["ingest", "reconstruct", "weights", "simulate", "evaluate",
                                 "statistics", "report"]  # fmt: skip
    return out


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_outputs_follow_the_contract(first_run: Path) -> None:
    for name in TABLES:
        assert (first_run / "tables" / name).is_file(), name
    for name in ("joint_angles.parquet", "simulated.parquet"):
        assert (first_run / "data" / name).is_file()
    for name in ("table2_rms.csv", "table3_end_posture.csv"):
        table = pd.read_csv(first_run / "tables" / name)
        assert list(table.columns[: len(PAPER_COLUMNS)]) == PAPER_COLUMNS
        assert list(table["joint"]) == list(JOINT_IDS)
        assert list(table["name"]) == list(JOINT_NAMES)
    errors = pd.read_csv(first_run / "tables" / "trial_errors.csv")
    assert list(errors.columns[:10]) == ["subject_id", "trial_id", "target_azimuth_deg",
                                         "target_height", "target_distance_cm", "repetition",
                                         "model", "joint", "rms_deg", "end_error_deg"]  # fmt: skip
    assert set(errors["model"]) == {"manual", "visual", "coordinated", "noncoordinated"}
    q = pd.read_csv(first_run / "tables" / "quarantine.csv")
    assert list(q.columns) == ["subject_id", "trial_id", "file", "stage", "reason"]
    assert len(q) >= 1  # the realistic artifacts lose at least one trial
    sim = pd.read_parquet(first_run / "data" / "simulated.parquet")
    assert list(sim.columns[:4]) == ["subject_id", "trial_id", "model", "time_s"]
    assert set(sim["model"]) == {"manual", "visual", "coordinated"}
    anova = pd.read_csv(first_run / "tables" / "anova.csv")
    assert {
        "F",
        "df_effect",
        "df_error",
        "p",
        "eps_gg",
        "p_gg",
        "eps_hf",
        "p_hf",
        "mauchly_w",
        "partial_eta_sq",
        "p_holm",
    } <= set(anova.columns)
    assert anova["effect"].nunique() == 15
    prov = json.loads((first_run / "provenance.json").read_text())
    assert prov["counts"]["trials_set_aside"] == len(q[q.stage == "ingest"].trial_id.unique())
    for rel, digest in prov["outputs"].items():
        assert _digest(first_run / rel) == digest


def test_report_is_self_contained(first_run: Path) -> None:
    text = (first_run / "report.html").read_text()
    assert text.count("data:image/png;base64,") >= 6
    assert "Table 2" in text and "Table 3" in text and "Provenance" in text
    for bad in ('src="http', "href=", 'src="file', "<script src", "<link"):
        assert bad not in text


def test_rerun_is_cached_and_one_parameter_reruns_its_stages(small: Path, first_run: Path,
                                                             tmp_path: Path) -> None:  # fmt: skip
    out = tmp_path / "out"
    shutil.copytree(first_run, out)
    again = run_pipeline(small, out)
    assert again.stages_run == []
    changed = run_pipeline(small, out, load_config(overrides=["simulate.alpha=0.5"]))
    assert changed.stages_run == ["simulate", "evaluate", "statistics", "report"]
    back = run_pipeline(small, out)  # the original parameters: everything cached again
    assert back.stages_run == []
    for name in TABLES:
        assert _digest(out / "tables" / name) == _digest(first_run / "tables" / name), name


def test_same_inputs_give_byte_identical_tables(small: Path, first_run: Path,
                                                tmp_path: Path) -> None:  # fmt: skip
    second = run_pipeline(small, tmp_path / "again")
    assert second.stages_run  # computed from scratch
    for name in TABLES:
        assert _digest(tmp_path / "again" / "tables" / name) == _digest(
            first_run / "tables" / name
        ), name


def test_lock_refuses_a_second_run(small: Path, tmp_path: Path) -> None:
    out = tmp_path / "locked"
    with run_lock(out):
        with pytest.raises(LockedError, match="another mocapik run"):
            run_pipeline(small, out)


def test_out_of_another_dataset_is_refused(small: Path, first_run: Path, tmp_path: Path) -> None:
    other = tmp_path / "other"
    shutil.copytree(small, other)
    toml = (other / "dataset.toml").read_text().replace('name = "', 'name = "other-', 1)
    (other / "dataset.toml").write_text(toml)
    out = tmp_path / "out"
    shutil.copytree(first_run, out)
    with pytest.raises(RunError, match="holds the results of another dataset"):
        run_pipeline(other, out)


def test_config_errors_name_the_key() -> None:
    with pytest.raises(ConfigError, match=r"\[simulate\] has no key 'alfa'"):
        load_config(overrides=["simulate.alfa=1"])
    with pytest.raises(ConfigError, match="must be float, got str"):
        load_config(overrides=["simulate.alpha=high"])
    with pytest.raises(ConfigError, match="unknown table"):
        load_config(overrides=["nope.x=1"])


def test_cli_run_prints_the_report_path_last(small: Path, first_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "cli"
    shutil.copytree(first_run, out)
    result = CliRunner().invoke(app, ["run", str(small), "--out", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    assert result.output.strip().splitlines()[-1] == str(out / "report.html")
    bad = CliRunner().invoke(app, ["run", str(tmp_path / "nowhere"), "--out", str(out)])
    assert bad.exit_code == 2
    assert "no such dataset directory" in bad.output


def test_python_api(small: Path, first_run: Path, tmp_path: Path) -> None:
    import mocapik

    out = tmp_path / "api"
    shutil.copytree(first_run, out)
    result = mocapik.run(small, out)
    assert result.report == out / "report.html" and result.stages_run == []


def test_sweep_shares_stages_and_writes_one_table(small: Path, tmp_path: Path) -> None:
    from mocapik.sweep import sweep

    path = sweep(small, tmp_path / "sw", ["simulate.alpha=0,1"])
    table = pd.read_csv(path)
    assert list(table["simulate.alpha"].unique()) == [0, 1]
    assert len(table) == 28
    cached = sorted(p.name.split("-")[0] for p in (tmp_path / "sw" / ".cache").glob("*.pkl"))
    assert cached.count("ingest") == 1 and cached.count("reconstruct") == 1
    assert cached.count("simulate") == 2
    at0 = table[table["simulate.alpha"] == 0].set_index("joint")
    # alpha = 0 turns Eq. 9 into the manual law: the two models agree on the manual joints.
    q1 = at0.loc["q1"]
    assert np.isclose(q1["coordinated_mean_deg"], q1["noncoordinated_mean_deg"])
    # ... identical errors, so no test and nothing significant (rounding had been tested).
    manual = ["q1", "q2", "q3", "qm4", "qm5", "qm6", "qm7", "qm8", "qm9"]
    assert at0.loc[manual, "p_coordination"].isna().all()
    assert not at0.loc[manual, "significant"].any()


def test_predict_a_new_target(small: Path, first_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "pred"
    shutil.copytree(first_run, out)
    result = CliRunner().invoke(app, ["predict", "--subject", f"{small}:S01", "--target", "0.45",
                                      "-0.35", "0.55", "--out", str(out), "--quiet"])  # fmt: skip
    assert result.exit_code == 0, result.output
    csv = Path(result.output.strip().splitlines()[-1])
    frame = pd.read_csv(csv)
    assert list(frame.columns) == ["time_s", *(f"{n}_deg" for n in JOINT_NAMES)]
    assert 0.3 <= frame["time_s"].iloc[-1] <= 3.0
    assert csv.with_name(csv.stem + ".mot").is_file() and csv.with_name(csv.stem + ".png").is_file()
    from mocapik.linkage import FT, forward_kinematics
    from mocapik.pipeline.runner import load_stage

    linkage = load_stage(small, out, "reconstruct").measured.linkages["S01"]
    end = np.deg2rad(frame.iloc[-1, 1:].to_numpy(np.float64))
    tip = forward_kinematics(linkage, end)[0][FT]
    assert np.linalg.norm(tip - np.array([0.45, -0.35, 0.55])) < 0.005
    bad = CliRunner().invoke(app, ["predict", "--subject", f"{small}:S99", "--target", "0.4",
                                   "0", "0.5", "--out", str(out)])  # fmt: skip
    assert bad.exit_code == 2 and "no reconstructed trials of subject 'S99'" in bad.output


def test_ingest_streams_per_subject_and_matches_memory(small: Path, first_run: Path) -> None:
    """Issue 8: the ingest stage keeps one file per subject, its cache entry holds no poses,
    and the streamed per-subject reconstruction equals the in-memory one."""
    from mocapik.ingest.load import IngestManifest, ingest
    from mocapik.pipeline.runner import ingest_folder, load_stage
    from mocapik.reconstruct.solve import reconstruct

    folder = ingest_folder(small, first_run)
    manifest = load_stage(small, first_run, "ingest")
    assert isinstance(manifest, IngestManifest) and not hasattr(manifest, "trials")
    assert sorted(p.name for p in folder.iterdir()) == sorted(manifest.files.values())
    assert len(manifest.files) == 3
    stored = [t for sid in manifest.files for t in manifest.subject_trials(folder, sid)]
    res = ingest(small)
    assert [(t.subject_id, t.trial_id) for t in stored] == [(t.subject_id, t.trial_id)
                                                            for t in res.trials]  # fmt: skip
    rec = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds)
    staged = load_stage(small, first_run, "reconstruct").measured
    np.testing.assert_array_equal(staged.q_rad, rec.q_rad)
    frame = pd.read_parquet(first_run / "data" / "joint_angles.parquet")
    np.testing.assert_array_equal(frame[list(JOINT_NAMES)].to_numpy(), rec.q_rad)
    np.testing.assert_array_equal(frame["residual_max_mm"].to_numpy(), rec.residual_max_mm)
    lengths = np.diff(rec.trial_start)
    assert list(frame["trial_id"]) == list(np.repeat([t.trial_id for t in res.trials], lengths))
