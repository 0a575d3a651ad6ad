"""Calibration: each subject's linkage from its static trial, checked against the known truth."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mocapik.anthropometry import from_stature
from mocapik.ingest.calibration import TEMPLATE_WARNING_M
from mocapik.ingest.load import ingest
from mocapik.joints import LANDMARKS, joint_index
from mocapik.linkage import (
    build_linkage,
    forward_kinematics,
    head_in_torso,
    rotation_angle_rad,
    zero_posture,
)
from mocapik.synth import SynthOptions, generate, write_dataset

from .conftest import DETERMINED, departing_linkage, truth_errors


@pytest.fixture(scope="module")
def departing(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """2 subjects whose geometry departs from the template, one static trial each, noise on."""
    out = tmp_path_factory.mktemp("cal") / "departing"
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, geometry="departing",
                                        static=True, seed=4)), out)  # fmt: skip
    return out


def _without_static(root: Path, out: Path) -> Path:
    shutil.copytree(root, out)
    trials = pd.read_csv(out / "trials.csv", dtype=str, keep_default_na=False)
    trials[trials["kind"] != "static"].to_csv(out / "trials.csv", index=False)
    for path in (out / "raw").rglob("static.csv"):
        path.unlink()
    return out


def _errors(root: Path) -> tuple[dict[str, float], float, pd.DataFrame]:
    """Per joint RMS error [deg] against the truth, head orientation's [deg], calibration."""
    rms, head, ing, _ = truth_errors(root)
    return rms, head, ing.calibration


def test_zero_posture_geometry_round_trips() -> None:
    template = build_linkage(stature_m=1.7)
    again = build_linkage(from_stature(1.7, zero_posture_m=zero_posture(template)))
    np.testing.assert_allclose(again.joint_offset_m, template.joint_offset_m, atol=1e-12)
    np.testing.assert_allclose(again.landmark_offset_m, template.landmark_offset_m, atol=1e-12)
    lk = departing_linkage()
    held = np.asarray(lk.anthropometry.zero_posture_m)
    np.testing.assert_allclose(forward_kinematics(lk, np.zeros(14))[0], held, atol=1e-12)
    gap = np.linalg.norm(held - zero_posture(build_linkage(stature_m=1.7)), axis=1)
    assert gap.max() > 0.03  # it does depart


def test_head_orientation_in_torso_ignores_the_torso_and_sees_the_head() -> None:
    rng = np.random.default_rng(0)
    q = rng.normal(0, 0.3, (20, 14))
    lk = departing_linkage()
    _, rot = forward_kinematics(lk, q)
    # The torso frame is joint 2's; the head's is EYE's parent frame.
    eye_in_torso = np.einsum("nji,njk->nik", _torso_rot(lk, q), rot[:, LANDMARKS.index("EYE")])
    expected = head_in_torso(q, lk.joint_axis) @ lk.landmark_rot_to_parent[LANDMARKS.index("EYE")]
    np.testing.assert_allclose(eye_in_torso, expected, atol=1e-12)
    turned = q.copy()
    turned[:, joint_index("head_tilt")] += 0.1
    np.testing.assert_allclose(rotation_angle_rad(head_in_torso(q, lk.joint_axis),
                                                  head_in_torso(turned, lk.joint_axis)), 0.1,
                               atol=1e-9)  # fmt: skip


def _torso_rot(lk: object, q: np.ndarray) -> np.ndarray:
    from mocapik.linkage import joint_frames

    return joint_frames(lk, q)[1][:, 2]  # type: ignore[arg-type]


def test_static_calibration_meets_the_targets_and_the_template_is_worse(
        departing: Path, tmp_path: Path) -> None:  # fmt: skip
    calibrated, head, table = _errors(departing)
    # Measured (seed 4): every determined joint within 0.9 degree, head orientation 0.3.
    for name in DETERMINED:
        limit = 3.0 if name == "upperarm_axial_rotation" else 1.5
        assert calibrated[name] < limit, (name, calibrated[name])
    assert head < 1.5
    assert set(table["source"]) == {"static"}
    template, head_t, table_t = _errors(_without_static(departing, tmp_path / "no-static"))
    assert set(table_t["source"]) == {"template"}
    # Without the static trial the directions are the template's: measured 3-17 degrees off.
    assert max(template[n] for n in DETERMINED) > 3 * max(calibrated[n] for n in DETERMINED)
    assert head_t > 3.0 * head


def test_the_calibration_table_names_departing_landmarks(departing: Path) -> None:
    table = ingest(departing).calibration
    assert len(table) == 2 * 10 and set(table["relative_to"]) <= set(LANDMARKS)
    far = table[table["departure_mm"] > TEMPLATE_WARNING_M * 1000]
    assert len(far) > 0
    for row in far.itertuples():
        assert row.landmark in row.warning and "cm from where the stature template" in row.warning
    near = table[table["departure_mm"] <= TEMPLATE_WARNING_M * 1000]
    assert not near["warning"].str.contains("template").any()
    assert (table["static_residual_mm"] < 5).all()  # the subject held still (tracker noise)


def test_a_bad_static_trial_is_set_aside_and_the_template_used(departing: Path,
                                                               tmp_path: Path) -> None:  # fmt: skip
    root = tmp_path / "short"
    shutil.copytree(departing, root)
    path = root / "raw" / "S01" / "static.csv"
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:201]) + "\n")  # 40 samples per bird: 0.4 s
    ing = ingest(root)
    mine = [p for p in ing.problems if p.trial_id == "static"]
    assert len(mine) == 1 and "too short" in mine[0].message and "template" in mine[0].message
    sources = ing.calibration.drop_duplicates("subject_id").set_index("subject_id")["source"]
    assert sources.to_dict() == {"S01": "template", "S02": "static"}
    assert all(t.trial_id != "static" for t in ing.trials)


def test_an_unknown_trial_kind_is_refused_by_row(departing: Path, tmp_path: Path) -> None:
    root = tmp_path / "kind"
    shutil.copytree(departing, root)
    trials = pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)
    trials.loc[3, "kind"] = "statik"
    trials.to_csv(root / "trials.csv", index=False)
    ing = ingest(root)
    bad = [p for p in ing.problems if p.column == "kind"]
    assert len(bad) == 1 and bad[0].row == 5 and "'statik'" in bad[0].message


def test_static_trials_are_never_analysed(departing: Path, tmp_path: Path) -> None:
    from mocapik.pipeline.runner import run_pipeline

    out = tmp_path / "out"
    run_pipeline(departing, out)
    angles = pd.read_parquet(out / "data" / "joint_angles.parquet", columns=["trial_id"])
    errors = pd.read_csv(out / "tables" / "trial_errors.csv", usecols=["trial_id"])
    assert "static" not in set(angles["trial_id"]) | set(errors["trial_id"])
    table = pd.read_csv(out / "tables" / "calibration.csv")
    assert set(table["source"]) == {"static"}
    assert "Calibration (calibration.csv)" in (out / "report.html").read_text()


def _without_head_sensor(root: Path, out: Path) -> Path:
    shutil.copytree(root, out)
    toml = (out / "dataset.toml").read_text()
    (out / "dataset.toml").write_text(toml.replace('2 = "head"\n', ""))
    lm = pd.read_csv(out / "landmarks.csv", dtype=str, keep_default_na=False)
    lm[~lm["landmark"].isin(["HNJ", "EYE", "TRL", "TRR"])].to_csv(out / "landmarks.csv",
                                                                  index=False)  # fmt: skip
    for path in (out / "raw").rglob("*.csv"):
        lines = path.read_text().splitlines()
        kept = [line for line in lines[1:] if line.split(",")[1] != "2"]
        path.write_text("\n".join([lines[0], *kept]) + "\n")
    return out


def test_without_a_head_sensor_the_manual_model_runs_alone_and_the_report_says_why(
        departing: Path, tmp_path: Path) -> None:  # fmt: skip
    from typer.testing import CliRunner

    from mocapik.cli.main import app

    root = _without_head_sensor(departing, tmp_path / "nohead")
    runner = CliRunner()
    rec = runner.invoke(app, ["reconstruct", str(root), "--out", str(tmp_path / "a"), "--quiet"])
    assert rec.exit_code == 0, rec.output
    angles = pd.read_parquet(tmp_path / "a" / "data" / "joint_angles.parquet")
    assert len(set(angles["trial_id"])) == 28 and angles["residual_EYE_mm"].isna().all()
    assert angles["residual_rms_mm"].median() < 3.0  # over the arm's and torso's landmarks
    table = pd.read_csv(tmp_path / "a" / "tables" / "calibration.csv")
    head = table[table["landmark"].isin(["HNJ", "EYE", "TRL", "TRR"])]
    assert head["warning"].str.contains("not tracked").all()
    run = runner.invoke(app, ["run", str(root), "--out", str(tmp_path / "b"), "--quiet"])
    assert run.exit_code == 0, run.output
    errors = pd.read_csv(tmp_path / "b" / "tables" / "trial_errors.csv")
    assert set(errors["model"]) == {"manual"} and not errors["joint"].str.startswith("qv").any()
    table2 = pd.read_csv(tmp_path / "b" / "tables" / "table2_rms.csv")
    assert list(table2["joint"])[:3] == ["q1", "q2", "q3"] and len(table2) == 14
    assert table2["coordinated_mean_deg"].isna().all() and table2["p_coordination"].isna().all()
    assert table2["noncoordinated_mean_deg"].iloc[:9].notna().all()
    assert table2["note"].str.contains("no head sensor").all()
    report = (tmp_path / "b" / "report.html").read_text()
    assert "The manual model alone (no head sensor)" in report
    assert "Coordinated against non-coordinated" not in report
