"""Optical markers in: C3D (ezc3d) and TRC files, clusters to virtual birds, a real recording."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from mocapik.export import trc_text
from mocapik.ingest.markers import (
    PLUG_IN_GAIT,
    MarkerError,
    hip_point,
    marker_spec,
    read_marker_file,
    rigid_fit,
)

DATA = Path(__file__).parent / "data"
SERVE = DATA / "kinematics_tennis_serve.c3d"  # Apache-2.0, see tests/data/README.md


def test_rigid_fit_recovers_a_known_motion_with_a_marker_missing() -> None:
    rng = np.random.default_rng(0)
    ref = rng.normal(0, 0.05, (4, 3))
    rot = Rotation.random(20, random_state=1).as_matrix()
    pos = rng.normal(0, 1, (20, 3))
    cur = pos[:, None] + np.einsum("tab,kb->tka", rot, ref - ref.mean(axis=0))
    cur[5, 2] = np.nan  # one marker missing: the three others still fit
    cur[7, :2] = np.nan  # two missing: too few
    r, p, rms = rigid_fit(ref, cur)
    ok = np.arange(20) != 7
    np.testing.assert_allclose(r[ok], rot[ok], atol=1e-9)
    np.testing.assert_allclose(p[ok], pos[ok], atol=1e-9)
    assert np.all(rms[ok] < 1e-9) and np.isnan(r[7]).all() and np.isnan(rms[7])


def test_hip_point_follows_harrington() -> None:
    # ASIS 0.24 m apart at x = 0.1, PSIS 0.15 m behind them: PW 0.24, PD 0.15.
    pelvis = np.array([[[0.1, 0.12, 1.0], [0.1, -0.12, 1.0], [-0.05, 0.04, 1.0],
                        [-0.05, -0.04, 1.0]]])  # fmt: skip
    expected = [0.1 - 0.24 * 0.15 - 0.0099, 0.0, 1.0 - 0.30 * 0.24 - 0.0109]
    np.testing.assert_allclose(hip_point(pelvis)[0], expected, atol=1e-12)


@pytest.mark.parametrize(("table", "expect"), [
    ({"presett": "x"}, "unknown key(s) presett in [markers]"),
    ({"preset": "helen-hayes"}, "[markers].preset 'helen-hayes'"),
    ({"clusters": {"torso": ["C7", "T10"]}}, "must list 3 or more marker names"),
    ({"clusters": {"pelvis": ["A", "B", "C"]}}, "[markers.clusters].pelvis: not a segment"),
    ({"landmarks": {"ELBOW": "RELB"}}, "[markers.landmarks].ELBOW: not a landmark"),
    ({"landmarks": {"EJC": {"markers": "RELB"}}}, "must be a marker name or"),
    ({"preset": "none"}, "does not define T1"),
])  # fmt: skip
def test_the_markers_table_is_checked(table: dict[str, object], expect: str) -> None:
    with pytest.raises(MarkerError) as err:
        marker_spec(table)
    assert expect in str(err.value)


def test_entries_replace_the_presets() -> None:
    spec = marker_spec({"landmarks": {"FT": {"markers": ["RFIN"], "offset_m": [0.05, 0, 0]}}})
    assert spec.landmarks["FT"].offset_m == (0.05, 0.0, 0.0)
    assert spec.landmarks["T1"] == PLUG_IN_GAIT.landmarks["T1"]


def test_a_c3d_file_reads_with_its_labels_and_rate() -> None:
    c3d = read_marker_file(SERVE)
    assert c3d.xyz_m.shape == (1092, 39, 3) and "C7" in c3d.labels  # "Derrick:" stripped
    assert np.isclose(c3d.time_s[1], 0.02)


def test_trc_reader(tmp_path: Path) -> None:
    c3d = read_marker_file(SERVE)
    path = tmp_path / "serve.trc"
    path.write_text(trc_text("serve", c3d.time_s, c3d.xyz_m, 50.0, c3d.labels))
    trc = read_marker_file(path)
    assert trc.labels == c3d.labels
    np.testing.assert_allclose(trc.xyz_m, c3d.xyz_m, atol=1e-12)
    np.testing.assert_allclose(trc.time_s, c3d.time_s, atol=1e-9)


def _marker_elbow_deg(path: Path, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The elbow angle straight from the markers (GH by Rab's rule, RELB, the wrist bar)."""
    t = read_marker_file(path)

    def g(m: str) -> np.ndarray:
        return np.asarray(t.get((m,), "")[:, 0] @ rot.T)

    acromions = np.linalg.norm(g("LSHO") - g("RSHO"), axis=1)
    gh = g("RSHO") - 0.17 * acromions[:, None] * np.array([0.0, 0.0, 1.0])
    upper, fore = gh - g("RELB"), (g("RWRA") + g("RWRB")) / 2 - g("RELB")
    cos = np.sum(upper * fore, 1) / np.linalg.norm(upper, axis=1) / np.linalg.norm(fore, axis=1)
    return t.time_s, 180.0 - np.degrees(np.arccos(np.clip(cos, -1, 1)))


def tennis_dataset(root: Path) -> tuple[Path, np.ndarray]:
    """The serve as a c3d-markers dataset, L turned so the subject faces +x at the start; its
    first 0.8 s (standing still, arms hanging) as the static trial."""
    (root / "raw" / "S1").mkdir(parents=True)
    shutil.copy(SERVE, root / "raw" / "S1" / "serve.c3d")
    t = read_marker_file(SERVE)
    pelvis = t.get(("LASI", "RASI", "LPSI", "RPSI"), "")
    forward = (pelvis[0, 0] + pelvis[0, 1] - pelvis[0, 2] - pelvis[0, 3]) / 2
    heading = float(np.arctan2(forward[1], forward[0]))
    rot = Rotation.from_euler("z", -heading).as_matrix()
    rows = ", ".join("[" + ", ".join(repr(float(v)) for v in r) + "]" for r in rot)
    (root / "dataset.toml").write_text(
        'name = "tennis"\nformat_version = 1\n[units]\nlength = "m"\nangle = "deg"\n'
        '[tracker]\nkind = "c3d-markers"\nsampling_hz = 50.0\n'
        f"[transmitter]\nrotation = [{rows}]\ntranslation = [0.0, 0.0, 0.0]\n"
        "[seat]\nhip_point = [0.0, 0.0, 0.0]\n")  # fmt: skip
    pd.DataFrame({"subject_id": ["S1"], "sex": ["m"], "age_years": [30],
                  "stature_cm": [180]}).to_csv(root / "subjects.csv", index=False)  # fmt: skip
    end = rot @ (t.get(("RFIN",), "")[-1, 0] - hip_point(pelvis)[-1])
    azimuth = round(float(np.degrees(np.arctan2(-end[1], end[0]))))
    trials = pd.DataFrame({
        "subject_id": ["S1", "S1"], "trial_id": ["serve", "static"],
        "file": ["raw/S1/serve.c3d"] * 2, "target_azimuth_deg": [azimuth, ""],
        "target_height": ["low", ""], "target_distance_cm": [60, ""],
        "target_x": [end[0], ""], "target_y": [end[1], ""], "target_z": [end[2], ""],
        "repetition": [1, ""], "onset_s": [0.0, 0.0], "offset_s": [float(t.time_s[-1]), 0.8],
        "kind": ["reach", "static"]})  # fmt: skip
    trials.to_csv(root / "trials.csv", index=False)
    return root, rot


def test_a_real_plug_in_gait_serve_reconstructs(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from mocapik.cli.main import app

    root, rot = tennis_dataset(tmp_path / "tennis")
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["reconstruct", str(root), "--out", str(out), "--quiet",
                                      "--set", "reconstruct.limits=anatomical"])  # fmt: skip
    assert result.exit_code == 0, result.output
    angles = pd.read_parquet(out / "data" / "joint_angles.parquet")
    assert len(angles) == 1092 and set(angles["trial_id"]) == {"serve"}
    # Measured: median 18.5 mm, max 130 mm (a standing serve turns the whole body, which the
    # seated linkage's fixed base cannot); the static second fits at 0.4 mm.
    assert np.median(angles["residual_rms_mm"]) < 25.0
    assert angles["residual_rms_mm"].iloc[:40].mean() < 2.0
    times, elbow = _marker_elbow_deg(SERVE, rot)
    marker = np.interp(angles["time_s"], times, elbow)
    ik = np.degrees(angles["elbow_flexion"].to_numpy())
    # Measured: r = 0.98; RMS 14.6 degrees where the marker angle exceeds 20 (the issue's
    # target is 5: not met, see the note).
    assert np.corrcoef(ik, marker)[0, 1] > 0.95
    table = pd.read_csv(out / "tables" / "calibration.csv")
    assert set(table["source"]) == {"static"}
