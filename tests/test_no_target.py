"""Reaches listed without a target: reconstructed (their joint angles), not modelled."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from mocapik.pipeline.runner import RunError, run_pipeline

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
    with pytest.raises(RunError, match=r"none of the \d+ reconstructed trials has a target, so "
                       r"no model can be run: `mocapik reconstruct` writes their joint angles"):
        run_pipeline(copy_of, tmp_path / "run")
