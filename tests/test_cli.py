"""The command line, run in-process (typer's CliRunner) and once as a subprocess."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
from typer.testing import CliRunner

from mocapik.cli.main import app
from mocapik.linkage import build_linkage, forward_kinematics

runner = CliRunner()


def test_help_in_subprocess() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "mocapik", "--help"], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0
    assert "model" in done.stdout


def test_console_entry_keeps_exit_codes_and_output(tmp_path: Path) -> None:
    # The entry point skips the interpreter's teardown: codes and messages must survive it.
    def entry(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "mocapik", *args], capture_output=True,
                              text=True, check=False)  # fmt: skip

    version = entry("--version")
    assert version.returncode == 0 and version.stdout.startswith("mocapik ")
    missing = entry("run", str(tmp_path / "absent"), "--out", str(tmp_path / "out"))
    assert missing.returncode == 2
    assert "no such dataset directory" in missing.stderr
    assert entry("no-such-command").returncode == 2


def test_model_export_urdf_loads_in_pinocchio(tmp_path: Path) -> None:
    out = tmp_path / "linkage.urdf"
    result = runner.invoke(
        app, ["model", "export", "--format", "urdf", "--stature-cm", "160", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert result.output.strip().endswith(str(out))
    model = pin.buildModelFromUrdf(str(out))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    ft = data.oMf[model.getFrameId("FT")].translation
    expected = forward_kinematics(build_linkage(stature_m=1.60), np.zeros(14))[0][6]
    np.testing.assert_allclose(ft, expected, atol=1e-12)


def test_model_export_subject(tmp_path: Path) -> None:
    dataset = tmp_path / "study"
    dataset.mkdir()
    (dataset / "subjects.csv").write_text(
        "subject_id,sex,age_years,stature_cm\nS01,f,23,158.0\nS02,m,25,181.5\n"
    )
    out = tmp_path / "s02.urdf"
    result = runner.invoke(app, ["model", "export", "--subject", f"{dataset}:S02", str(out)])
    assert result.exit_code == 0, result.output
    assert "has no dataset.toml: the stature template scaled to 181.5 cm, not a calibrated " \
        "linkage" in " ".join(result.output.split())
    model = pin.buildModelFromUrdf(str(out))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    t1 = data.oMf[model.getFrameId("T1")].translation
    assert t1[2] == build_linkage(stature_m=1.815).joint_offset_m[9][2]


def test_model_export_errors(tmp_path: Path) -> None:
    result = runner.invoke(app, ["model", "export", "--format", "sdf", str(tmp_path / "x")])
    assert result.exit_code == 2
    assert "unknown --format 'sdf'; expected one of urdf" in result.output
    result = runner.invoke(app, ["model", "export", "--stature-cm", "1.75", str(tmp_path / "x")])
    assert "--stature-cm must be within [100, 250] cm, got 1.75" in result.output
    result = runner.invoke(
        app, ["model", "export", "--subject", f"{tmp_path}:S09", str(tmp_path / "x")]
    )
    assert result.exit_code == 2
    assert "subjects.csv: not found" in result.output
    assert not (tmp_path / "x").exists()


def test_model_export_subject_of_a_dataset_is_its_calibrated_linkage(tmp_path: Path) -> None:
    from mocapik.ingest.load import ingest
    from mocapik.linkage import zero_posture
    from mocapik.synth import SynthOptions, generate, write_dataset

    root = tmp_path / "ds"
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, geometry="departing",
                                        static=True, seed=8)), root)  # fmt: skip
    out = tmp_path / "s01.urdf"
    result = runner.invoke(app, ["model", "export", "--subject", f"{root}:S01", str(out)])
    assert result.exit_code == 0, result.output
    assert f"note: subject S01 of {root}: calibrated from its static trial" in result.output
    model = pin.buildModelFromUrdf(str(out))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    ing = ingest(root)
    calibrated = zero_posture(build_linkage(ing.anthropometry["S01"]))
    template = zero_posture(build_linkage(stature_m=ing.anthropometry["S01"].stature_m))
    from mocapik.joints import LANDMARKS

    for k, name in enumerate(LANDMARKS):
        at = data.oMf[model.getFrameId(name)].translation
        np.testing.assert_allclose(at, calibrated[k], atol=1e-9)
    gh = LANDMARKS.index("GH")
    assert np.linalg.norm(calibrated[gh] - template[gh]) > 0.01  # not the template
    missing = runner.invoke(app, ["model", "export", "--subject", f"{root}:S07", str(out)])
    assert missing.exit_code == 2
    assert "no usable reach trials of subject 'S07'" in missing.output
