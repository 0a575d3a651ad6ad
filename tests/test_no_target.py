"""Reaches listed without a target: reconstructed (their joint angles), not modelled."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from mocapik.pipeline.runner import run_pipeline
from mocapik.pipeline.stages import NoTargetError

TARGET_COLUMNS = ["target_azimuth_deg", "target_height", "target_distance_cm", "target_x",
                  "target_y", "target_z", "repetition"]  # fmt: skip


def _blank(root: Path, n: int | None) -> list[tuple[str, str]]:
    """Empty the target columns of the first ``n`` reaches (all with None); their keys."""
    trials = pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)
    reach = trials.index[trials["kind"].isin(["", "reach"])] if "kind" in trials else trials.index
    chosen = list(reach if n is None else reach[:n])
    trials.loc[chosen, TARGET_COLUMNS] = ""
    trials.to_csv(root / "trials.csv", index=False)
    return list(zip(trials.loc[chosen, "subject_id"], trials.loc[chosen, "trial_id"],
                    strict=True))


def test_reaches_without_a_target_are_reconstructed_and_not_modelled(copy_of: Path,
                                                                     tmp_path: Path) -> None:
    blank = _blank(copy_of, 2)
    result = run_pipeline(copy_of, tmp_path / "out")
    assert result.counts["trials_without_target"] == 2
    def keys(frame: pd.DataFrame) -> set[tuple[str, str]]:
        return set(zip(frame["subject_id"], frame["trial_id"], strict=True))

    angles = keys(pd.read_parquet(tmp_path / "out" / "data" / "joint_angles.parquet",
                                  columns=["subject_id", "trial_id"]))  # fmt: skip
    errors = keys(pd.read_csv(tmp_path / "out" / "tables" / "trial_errors.csv"))
    simulated = keys(pd.read_parquet(tmp_path / "out" / "data" / "simulated.parquet",
                                     columns=["subject_id", "trial_id"]))  # fmt: skip
    for key in blank:
        assert key in angles and key not in errors and key not in simulated
    assert len(errors) == result.counts["trials_reconstructed"] - 2 == len(angles) - 2


def test_a_folder_of_recordings_only_reconstructs(copy_of: Path, tmp_path: Path) -> None:
    from mocapik.check import check_dataset

    _blank(copy_of, None)
    report = check_dataset(copy_of, quick=True)
    assert not report.problems
    assert any("without a target: joint angles only, not modelled" in line
               for line in report.summary)  # fmt: skip
    done = run_pipeline(copy_of, tmp_path / "angles", until="reconstruct")
    assert done.counts["trials_without_target"] == done.counts["trials_reconstructed"] > 0
    assert (tmp_path / "angles" / "data" / "joint_angles.parquet").is_file()
    with pytest.raises(NoTargetError, match=r"none of the \d+ reconstructed trials has a target, "
                       r"so no model can be run: `mocapik reconstruct` writes their joint "
                       r"angles"):
        run_pipeline(copy_of, tmp_path / "run")


def test_a_whole_run_of_recordings_without_targets_ends_at_their_angles(
    copy_of: Path, tmp_path: Path
) -> None:
    """``mocapik run`` on data without targets gives what they hold: exit 0, the joint angles,
    and what stopped it; ``mocapik simulate``, which asks for the models by name, refuses."""
    from typer.testing import CliRunner

    from mocapik.cli.main import app

    _blank(copy_of, None)
    runner = CliRunner()
    done = runner.invoke(app, ["run", str(copy_of), "--out", str(tmp_path / "run")])
    assert done.exit_code == 0, done.output
    assert done.output.strip().splitlines()[-1].endswith("joint_angles.parquet")
    assert "stopped after reconstruct: none of the" in " ".join(done.output.split())
    assert (tmp_path / "run" / "data" / "joint_angles.parquet").is_file()
    assert not (tmp_path / "run" / "report.html").exists()
    refused = runner.invoke(app, ["simulate", str(copy_of), "--out", str(tmp_path / "sim")])
    assert refused.exit_code == 2
    assert "has a target, so no model can be run" in " ".join(refused.output.split())
