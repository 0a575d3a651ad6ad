"""Reconstructions that cannot be right are set aside or flagged, and the limits are chosen."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mocapik.ingest.cleaning import CleaningParams
from mocapik.ingest.load import ingest
from mocapik.joints import joint_index
from mocapik.limits import ANATOMICAL_DEG, SEATED_REACH_DEG, LimitsError, limits_deg
from mocapik.reconstruct.params import ReconstructParams
from mocapik.reconstruct.quality import assess, limit_shares
from mocapik.reconstruct.solve import reconstruct


def _params(name: str, **kw: float) -> ReconstructParams:
    table = limits_deg(name)
    return ReconstructParams(limits=name, limits_deg=tuple(map(tuple, table.tolist())), **kw)


def test_limit_presets_and_files(tmp_path: Path) -> None:
    np.testing.assert_array_equal(limits_deg("seated-reach"), SEATED_REACH_DEG)
    assert (ANATOMICAL_DEG[:, 0] <= SEATED_REACH_DEG[:, 0]).all()  # anatomical is wider
    assert (ANATOMICAL_DEG[:, 1] >= SEATED_REACH_DEG[:, 1]).all()
    good = tmp_path / "mine.toml"
    good.write_text("torso_extension = [-100, 20]\nelbow_flexion = [-5.0, 160.0]\n")
    mine = limits_deg(str(good))
    assert mine[joint_index("torso_extension")].tolist() == [-100.0, 20.0]
    assert mine[joint_index("neck_vertical")].tolist() == SEATED_REACH_DEG[9].tolist()
    for text, expect in (("elbow = [0, 90]\n", "unknown joint 'elbow'"),
                         ("elbow_flexion = [90, 0]\n", "min < max"),
                         ("elbow_flexion = [true, 3]\n", "min < max")):  # fmt: skip
        good.write_text(text)
        with pytest.raises(LimitsError, match=re.escape(expect)):
            limits_deg(str(good))
    with pytest.raises(LimitsError, match="expected one of seated-reach, anatomical"):
        limits_deg("loose")


def test_shares_at_the_limits_by_hand() -> None:
    limits = np.deg2rad(SEATED_REACH_DEG)
    q = np.zeros((10, 14))
    q[:3, 0] = limits[0, 0]  # 3 of 10 samples of trial 0 at the lower torso limit
    q[7:, 8] = limits[8, 1]  # the last 3 (trial 1's) at the upper elbow limit
    shares = limit_shares(q, np.array([0, 5, 10]), limits)
    assert shares[0, 0, 0] == pytest.approx(0.6) and shares[1, 8, 1] == pytest.approx(0.6)
    assert shares[0, 8, 1] == 0 and shares[1, 0].sum() == 0
    assert shares[:, 8, 0].tolist() == [1.0, 0.4]  # a straight elbow is at its lower limit


def _leaning(src: Path, dst: Path, degrees: float) -> Path:
    """The dataset with the whole recording turned forward about the hip point (a lean)."""
    shutil.copytree(src, dst)
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    turn = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # +z (up) toward +x
    text = (dst / "dataset.toml").read_text()
    rot = re.search(r"rotation = (\[\[.*\]\])", text)
    trans = re.search(r"translation = (\[.*\])", text)
    assert rot is not None and trans is not None
    new_rot = turn @ np.array(eval(rot.group(1)))
    new_trans = turn @ np.array(eval(trans.group(1)))
    text = text.replace(rot.group(0), f"rotation = {new_rot.tolist()}")
    text = text.replace(trans.group(0), f"translation = {new_trans.tolist()}")
    (dst / "dataset.toml").write_text(text)
    return dst


def test_a_trunk_leaning_far_forward_is_pinned_with_seated_limits_and_fits_anatomical(
    tiny_clean: Path, tmp_path: Path
) -> None:
    ds = _leaning(tiny_clean, tmp_path / "lean", 75.0)
    res = ingest(ds, CleaningParams(max_target_miss_m=10.0))  # the targets did not lean
    assert len(res.trials) == 56
    seated = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds,
                         _params("seated-reach"))  # fmt: skip
    keep, problems, table = assess(res.trials, seated, np.deg2rad(SEATED_REACH_DEG), 25.0)
    torso = table[table.name == "torso_extension"]
    assert torso.flagged.all() and torso.share_at_lower.median() > 0.9
    assert not keep.any()  # the fit is far off: every trial set aside, with its reason
    assert "at a joint limit in a share of the samples: torso_extension" in problems[0].message
    assert "worst landmark" in problems[0].message
    wide = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds,
                       _params("anatomical"))  # fmt: skip
    keep, problems, table = assess(res.trials, wide, np.deg2rad(ANATOMICAL_DEG), 25.0)
    assert keep.all() and not problems
    assert not table[table.name == "torso_extension"].flagged.any()
    assert float(np.median(wide.residual_rms_mm)) < 1.0  # noise-free data: an exact fit
    lean = np.rad2deg(np.median(wide.q_rad[:, joint_index("torso_extension")]))
    assert lean < -60.0


def test_a_head_landmark_copied_from_another_is_set_aside_naming_it(
    tiny_clean: Path, tmp_path: Path
) -> None:
    ds = tmp_path / "copied"
    shutil.copytree(tiny_clean, ds)
    lm = pd.read_csv(ds / "landmarks.csv", dtype=str, keep_default_na=False)
    mine = lm.subject_id == "S02"
    tragion = lm[mine & (lm.landmark == "TRL")][["x", "y", "z"]].to_numpy()
    lm.loc[mine & (lm.landmark == "TRR"), ["x", "y", "z"]] = tragion  # the left one, twice
    lm.to_csv(ds / "landmarks.csv", index=False)
    res = ingest(ds)
    rec = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds)
    keep, problems, _ = assess(res.trials, rec, np.deg2rad(SEATED_REACH_DEG), 25.0)
    s01 = np.array([t.subject_id == "S01" for t in res.trials])
    assert keep[s01].all()
    assert not keep[~s01].any()
    assert all(re.search(r"worst landmark (TRR|TRL)", p.message) for p in problems)


def test_the_gate_and_the_limits_table_in_a_run(tiny_realistic: Path, tmp_path: Path) -> None:
    from mocapik.pipeline.config import load_config
    from mocapik.pipeline.runner import run_pipeline

    out = tmp_path / "out"
    config = load_config(overrides=["reconstruct.max_residual_mm=0.1"])
    with pytest.raises(Exception, match="no trial is left after the reconstruction"):
        run_pipeline(tiny_realistic, out, config, until="reconstruct")
    q = pd.read_csv(out / "tables" / "quarantine.csv")
    fit = q[q.stage == "reconstruct"]
    assert len(fit) + len(q[q.stage == "ingest"].trial_id.dropna().unique()) == 56
    assert fit.reason.str.contains("more than reconstruct.max_residual_mm = 0.1").all()
    run_pipeline(tiny_realistic, out, load_config(), until="reconstruct")
    limits = pd.read_csv(out / "tables" / "joint_limits.csv")
    assert len(limits) == len(fit) * 14
    assert {"share_at_lower", "share_at_upper", "flagged"} <= set(limits.columns)
    angles = pd.read_parquet(out / "data" / "joint_angles.parquet")
    assert {"residual_EYE_mm", "residual_FT_mm"} <= set(angles.columns)
    assert "residual_HPT_mm" not in angles.columns
    trials = pd.read_csv(out / "data" / "trials.csv", keep_default_na=False)
    assert "joints_at_limit" in trials.columns
