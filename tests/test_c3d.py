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
)
from mocapik.ingest.rigid import cluster_poses, rigid_fit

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


def test_the_compiled_cluster_fit_equals_the_svd_reference() -> None:
    rng = np.random.default_rng(3)
    t_n, c_n, k_n = 300, 4, 4
    ref = rng.normal(0, 0.05, (c_n, k_n, 3))
    ref[1, 3] = np.nan  # a cluster of 3 markers, padded
    ref[2, :, 2] = 0.0  # a planar cluster (its cross-covariance has rank 2)
    ref[2, 3] = np.nan
    rot = Rotation.random(t_n * c_n, random_state=2).as_matrix().reshape(t_n, c_n, 3, 3)
    centred = ref - np.nanmean(ref, axis=1, keepdims=True)
    cur = (rng.normal(0, 1, (t_n, c_n, 1, 3)) + np.einsum("tcab,ckb->tcka", rot, centred)
           + rng.normal(0, 2e-3, (t_n, c_n, k_n, 3)))  # fmt: skip
    cur[5, 0, 2] = np.nan  # one of four missing: fitted on three
    cur[7, 0, :2] = np.nan  # two missing: too few
    cur[9, 1, 0, 1] = np.nan  # one of three missing: too few
    quat, pos, rms = cluster_poses(ref, cur)
    r_ref, p_ref, rms_ref = rigid_fit(np.broadcast_to(ref, cur.shape).reshape(-1, k_n, 3),
                                      cur.reshape(-1, k_n, 3))  # fmt: skip
    quat, pos, rms = quat.reshape(-1, 4), pos.reshape(-1, 3), rms.reshape(-1)
    fitted = np.isfinite(rms_ref)
    assert np.array_equal(fitted, np.all(np.isfinite(quat), axis=1)) and (~fitted).sum() == 2
    np.testing.assert_allclose(np.linalg.norm(quat[fitted], axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(Rotation.from_quat(quat[fitted]).as_matrix(), r_ref[fitted],
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(pos[fitted], p_ref[fitted], atol=1e-12)
    np.testing.assert_allclose(rms[fitted], rms_ref[fitted], atol=1e-15)
    assert np.median(rms[fitted]) > 1e-3  # the noise is in the residual


def test_one_or_two_markers_place_the_pose_the_rest_interpolated() -> None:
    """A 3-marker cluster turning at a steady rate about a fixed axis (so slerp between two fits
    is the truth) and moving steadily: frames that see one or two of its markers get the true
    pose from them; a frame with none, a stretch the cleaning interpolates and one longer than
    PARTIAL_SPAN_S between fits stay gaps; a 4-marker cluster's frame with three seen keeps its
    rigid fit. With a wobble (slerp no longer the truth) the markers seen are still placed
    exactly: with two the turn about their line is the only thing interpolated."""
    from mocapik.ingest.partial_clusters import PARTIAL_SPAN_S, partial_poses

    rng = np.random.default_rng(4)
    t_n = 200
    time_s = np.arange(t_n) / 100.0
    ref = rng.normal(0.0, 0.05, (2, 4, 3))
    ref[0, 3] = np.nan  # a cluster of 3 markers, padded
    centred = ref - np.nanmean(ref, axis=1, keepdims=True)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    true_rot = Rotation.from_rotvec(np.outer(1.5 * time_s, axis))  # 1.5 rad/s
    true_pos = np.array([0.4, 0.1, 0.9]) + np.outer(time_s, [0.3, -0.2, 0.1])
    matrices = true_rot.as_matrix()  # (T, 3, 3)
    cur = true_pos[:, None, None] + np.einsum("tab,ckb->tcka", matrices, centred)  # (T, 2, 4, 3)
    cur[:, 0, 3] = np.nan
    cur[20:40, 0, 2] = np.nan  # two of three seen for 0.2 s
    cur[30:35, 0, 1] = np.nan  # one seen for 0.05 s inside it
    cur[36, 0, :3] = np.nan  # none seen
    cur[70:74, 0, 1] = np.nan  # two seen for 0.04 s: left to the cleaning's interpolation
    cur[100:100 + int(PARTIAL_SPAN_S * 100) + 5, 0, 0] = np.nan  # two seen, too long
    cur[150, 1, 2] = np.nan  # three of four: a rigid fit
    quat, pos, rms = cluster_poses(ref, cur)
    before = quat.copy()
    filled = partial_poses(ref, cur, quat, pos, rms, time_s)
    assert filled.tolist() == [19, 0]
    assert np.isnan(quat[36, 0]).all() and np.isnan(quat[100:150, 0]).all()
    assert np.isnan(quat[70:74, 0]).all()
    np.testing.assert_array_equal(quat[:, 1], before[:, 1])
    kept = np.r_[20:36, 37:40]
    got = Rotation.from_quat(quat[kept, 0])
    assert np.degrees((got.inv() * true_rot[kept]).magnitude()).max() < 1e-6
    np.testing.assert_allclose(pos[kept, 0], true_pos[kept], atol=1e-9)
    assert rms[kept, 0].max() < 1e-9

    def placed(frames: np.ndarray) -> np.ndarray:  # (n, 3 markers, 3)
        rot = Rotation.from_quat(quat[frames, 0]).as_matrix()
        return pos[frames, 0, None] + np.einsum("tab,kb->tka", rot, centred[0, :3])

    wobble = Rotation.from_rotvec(np.outer(0.2 * np.sin(2 * np.pi * 2.0 * time_s), [1, 0, 0]))
    turned = (true_rot * wobble).as_matrix()
    cur = true_pos[:, None, None] + np.einsum("tab,ckb->tcka", turned, centred)
    cur[:, 0, 3] = np.nan
    cur[20:40, 0, 2] = np.nan
    cur[30:35, 0, 1] = np.nan
    quat, pos, rms = cluster_poses(ref, cur)
    assert partial_poses(ref, cur, quat, pos, rms, time_s).tolist() == [20, 0]
    two, one = np.r_[20:30, 35:40], np.r_[30:35]
    np.testing.assert_allclose(placed(two)[:, :2], cur[two, 0, :2], atol=1e-9)
    np.testing.assert_allclose(placed(one)[:, 0], cur[one, 0, 0], atol=1e-9)
    truth = true_pos[two, None] + np.einsum("tab,kb->tka", turned[two], centred[0, :3])
    hidden_mm = 1000 * np.linalg.norm(placed(two)[:, 2] - truth[:, 2], axis=1)
    assert 0.01 < hidden_mm.max() < 10.0, hidden_mm.max()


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
    ({"landmarks": {"EJC": {"markers": "RELB"}}}, "must be a marker name, "),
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


def test_the_markers_table_may_name_a_shared_file(tmp_path: Path) -> None:
    from mocapik.ingest.metadata import read_spec
    from mocapik.ingest.problems import IngestError
    from mocapik.pipeline.cache import dataset_hash

    root, _ = tennis_dataset(tmp_path / "tennis")
    lab = tmp_path / "lab_markers.toml"  # outside the dataset: one lab's, for every dataset
    lab.write_text('[markers]\nfollow_pelvis = "heading"\n[markers.landmarks]\n'
                   'FT = { markers = ["RFIN"], offset_m = [0.05, 0.0, 0.0] }\n'
                   'EJC = { markers = ["RELB"], offset_m = [0.0, 0.04, 0.0] }\n')  # fmt: skip
    toml = (root / "dataset.toml").read_text()
    (root / "dataset.toml").write_text(
        toml + '[markers]\nfile = "../lab_markers.toml"\n[markers.landmarks]\n'
        'EJC = { markers = ["RELB"], offset_m = [0.0, 0.045, 0.0] }\n')  # fmt: skip
    spec = read_spec(root).markers
    assert spec.follow_pelvis == "heading"  # from the file
    assert spec.landmarks["FT"].offset_m == (0.05, 0.0, 0.0)  # from the file
    assert spec.landmarks["EJC"].offset_m == (0.0, 0.045, 0.0)  # dataset.toml's replaces it
    assert spec.landmarks["T1"] == PLUG_IN_GAIT.landmarks["T1"]  # the preset's
    # The run cache sees the shared file: a change to it is a new dataset.
    before = dataset_hash(root)
    lab.write_text(lab.read_text().replace("0.05", "0.06"))
    after = dataset_hash(root)
    assert after[0] != before[0] and "../lab_markers.toml" in after[1]
    named = r"\[markers\]\.file = '\.\./lab_markers\.toml'"
    lab.write_text("[markers\n")
    with pytest.raises(IngestError, match=named + ".*not valid TOML"):
        read_spec(root)
    lab.unlink()
    with pytest.raises(IngestError, match=named + ": cannot read"):
        read_spec(root)


def test_a_c3d_file_reads_with_its_labels_and_rate() -> None:
    c3d = read_marker_file(SERVE)
    assert c3d.xyz_m.shape == (1092, 39, 3) and "C7" in c3d.labels  # "Derrick:" stripped
    assert np.isclose(c3d.time_s[1], 0.02)


def test_a_c3d_file_cut_short_is_refused_with_both_frame_counts(tmp_path: Path) -> None:
    """ezc3d reads a file whose end is missing (an interrupted copy) without a word, with
    the frames it finds; the header's own count (frames 1-1092 here) tells it is cut short.
    The whole file, and the rotation example, read as before."""
    from mocapik.ingest.c3d_file import C3DError, declared_frames, read_c3d

    assert declared_frames(SERVE) == 1092 == read_c3d(SERVE).points_m.shape[2]
    rotations = DATA / "C3DRotationExample.c3d"
    content = read_c3d(rotations, rotations=True)
    assert content.rotations is not None
    assert declared_frames(rotations) == content.rotations.shape[-1]
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(SERVE.read_bytes()[: SERVE.stat().st_size // 2])
    with pytest.raises(C3DError, match=r"cut short: its header lists 1092 frames, \d+ are in it"):
        read_c3d(cut)
    with pytest.raises(MarkerError, match="cut short"):
        read_marker_file(cut)


def test_a_marker_labelled_twice_is_refused_naming_its_columns() -> None:
    """Two columns under one label the [markers] table uses: which is the marker? (The last
    had been taken without a word.) A label used by nothing may repeat."""
    from mocapik.ingest.markers import MarkerTrial

    trial = MarkerTrial(np.arange(3.0), ("A1", "A2", "A1", "X", "X"), np.zeros((3, 5, 3)))
    with pytest.raises(MarkerError, match=r"A1 \(the torso cluster\) are labelled more than "
                                          r"once in the file \(A1 in columns 1, 3\)"):
        trial.get(("A1", "A2"), "the torso cluster")
    assert trial.get(("A2",), "the torso cluster").shape == (3, 1, 3)


def test_a_label_in_another_letter_case_says_how_the_file_spells_it() -> None:
    from mocapik.ingest.markers import MarkerTrial

    trial = MarkerTrial(np.arange(3.0), ("rsho", "RELB"), np.zeros((3, 2, 3)))
    with pytest.raises(MarkerError, match=r"marker\(s\) RSHO, RWRA \(the arm\) are not in the "
                                          r"file \(labels are case-sensitive: the file spells "
                                          r"RSHO as rsho\); it has rsho, RELB"):
        trial.get(("RSHO", "RELB", "RWRA"), "the arm")
    from mocapik.ingest.segments import SegmentTrial

    segments = SegmentTrial(np.arange(3.0), ("TORSO", "head"), np.zeros((3, 2, 3)),
                            np.zeros((3, 2, 3, 3)))  # fmt: skip
    with pytest.raises(MarkerError, match=r"segment 'torso' is not in the file's ROTATION group "
                                          r"\(labels are case-sensitive: the file spells torso as "
                                          r"TORSO\); it has TORSO, head"):
        segments.index("torso")


def test_a_marker_file_at_another_rate_than_the_datasets_is_refused_naming_both() -> None:
    """A C3D at 50 Hz in a 100 Hz dataset had its every other sample 'filled' as a gap."""
    from mocapik.ingest.reader import check_rate
    from mocapik.ingest.records import TrialError

    time = np.repeat(np.arange(100) / 50.0, 3)  # three clusters' records per frame
    rows = np.column_stack([time, np.tile([1.0, 2.0, 3.0], 100), np.zeros((300, 7))])
    with pytest.raises(TrialError, match=r"the file is sampled at 50 Hz \(its own rate\), but "
                                         r"\[tracker\]\.sampling_hz is 100"):
        check_rate(rows, 100.0)
    check_rate(rows, 50.0)
    check_rate(rows, 49.0)  # within 5 %: a camera's 59.94 Hz against 60 passes too
    rounded = rows.copy()  # a TRC's Time column at 120 Hz with two decimals: 0.01, 0.02, 0.03
    rounded[:, 0] = np.round(np.repeat(np.arange(100) / 120.0, 3), 2)
    check_rate(rounded, 120.0)
    # At 100 Hz with two of the three clusters hidden in 60 % of the frames (heavy occlusion):
    # their steps are two frames or more, the best-seen cluster's one. It was refused as 50 Hz.
    at_100 = rows.copy()
    at_100[:, 0] = np.repeat(np.arange(100) / 100.0, 3)
    hidden = (np.random.default_rng(2).random(300) < 0.6) & (at_100[:, 1] != 1.0)
    check_rate(at_100[~hidden], 100.0)
    with pytest.raises(TrialError, match="sampled at 100 Hz"):
        check_rate(at_100[~hidden], 50.0)


def test_trc_reader(tmp_path: Path) -> None:
    c3d = read_marker_file(SERVE)
    path = tmp_path / "serve.trc"
    path.write_text(trc_text("serve", c3d.time_s, c3d.xyz_m, 50.0, c3d.labels))
    trc = read_marker_file(path)
    assert trc.labels == c3d.labels
    np.testing.assert_allclose(trc.xyz_m, c3d.xyz_m, atol=1e-12)
    np.testing.assert_allclose(trc.time_s, c3d.time_s, atol=1e-9)
    lines = path.read_text().splitlines(keepends=True)
    for keep in (len(lines) - 300, len(lines) - 1):  # cut at a line's end, or within the last
        cut = tmp_path / "cut.trc"
        cut.write_text("".join(lines[:keep]) + (lines[keep][:40] if keep < len(lines) - 1
                                                else ""))  # fmt: skip
        with pytest.raises(MarkerError, match=r"cut short: its header lists 1092 frames, \d+ are"):
            read_marker_file(cut)


def test_a_trc_row_ending_early_reads_its_missing_markers_as_unseen(tmp_path: Path) -> None:
    """Exporters drop a row's trailing empty fields where its last markers are unseen; old
    main refused the file ("not a TRC file (ValueError ...)")."""
    c3d = read_marker_file(SERVE)
    xyz = c3d.xyz_m.copy()
    xyz[100:140, -2:] = np.nan  # the last two markers unseen for 0.8 s
    path = tmp_path / "serve.trc"
    path.write_text(trc_text("serve", c3d.time_s, xyz, 50.0, c3d.labels))
    lines = path.read_text().splitlines()
    first = next(k for k, line in enumerate(lines) if line.startswith("1\t"))  # frame 1
    head, rows = lines[:first], lines[first:]
    rows[100:140] = [r.replace("nan", "").rstrip("\t") for r in rows[100:140]]
    assert all(len(r.split("\t")) == len(rows[0].split("\t")) - 6 for r in rows[100:140])
    path.write_text("\n".join(head + rows) + "\n")
    trc = read_marker_file(path)
    np.testing.assert_array_equal(np.isnan(trc.xyz_m), np.isnan(xyz))
    np.testing.assert_allclose(trc.xyz_m, xyz, atol=1e-12)


def test_a_c3d_gap_written_as_zeros_is_unseen(tmp_path: Path) -> None:
    """Exporters that drop the residual write a gap as (0, 0, 0) (ezc3d#128); old main took
    the lab origin for the marker's place."""
    import ezc3d

    c3d = ezc3d.c3d(str(SERVE))
    points = c3d["data"]["points"]
    points[:3, 0, 100:140] = 0.0  # the first marker at the origin for 0.8 s, residual 0
    c3d["data"]["points"] = points
    assert (c3d["data"]["meta_points"]["residuals"][0, 0, 100:140] >= 0).all()
    path = tmp_path / "zeros.c3d"
    c3d.write(str(path))
    read, original = read_marker_file(path), read_marker_file(SERVE)
    assert np.isnan(read.xyz_m[100:140, 0]).all()
    np.testing.assert_array_equal(read.xyz_m[:100], original.xyz_m[:100])
    np.testing.assert_array_equal(read.xyz_m[140:], original.xyz_m[140:])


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


def _one_subject_dataset(root: Path, name: str, kind: str, rate_hz: float, heading_rad: float,
                         stature_cm: float) -> np.ndarray:  # fmt: skip
    """dataset.toml and subjects.csv of a one-subject recording.

    L is the lab turned by ``-heading_rad`` about z (so that the subject faces +x); returns
    that rotation (lab -> L).
    """
    rot = Rotation.from_euler("z", -heading_rad).as_matrix()
    rows = ", ".join("[" + ", ".join(repr(float(v)) for v in r) + "]" for r in rot)
    (root / "dataset.toml").write_text(
        f'name = "{name}"\nformat_version = 1\n[units]\nlength = "m"\nangle = "deg"\n'
        f'[tracker]\nkind = "{kind}"\nsampling_hz = {rate_hz!r}\n'
        f"[transmitter]\nrotation = [{rows}]\ntranslation = [0.0, 0.0, 0.0]\n"
        "[seat]\nhip_point = [0.0, 0.0, 0.0]\n")  # fmt: skip
    subjects = pd.DataFrame({"subject_id": ["S1"], "sex": ["m"], "age_years": [30],
                             "stature_cm": [stature_cm]})  # fmt: skip
    subjects.to_csv(root / "subjects.csv", index=False)
    return np.asarray(rot)


def tennis_dataset(root: Path) -> tuple[Path, np.ndarray]:
    """The serve as a c3d-markers dataset, L turned so the subject faces +x at the start; its
    first 0.8 s (standing still, arms hanging) as the static trial."""
    (root / "raw" / "S1").mkdir(parents=True)
    shutil.copy(SERVE, root / "raw" / "S1" / "serve.c3d")
    t = read_marker_file(SERVE)
    pelvis = t.get(("LASI", "RASI", "LPSI", "RPSI"), "")
    forward = (pelvis[0, 0] + pelvis[0, 1] - pelvis[0, 2] - pelvis[0, 3]) / 2
    rot = _one_subject_dataset(root, "tennis", "c3d-markers", 50.0,
                               float(np.arctan2(forward[1], forward[0])), 180)  # fmt: skip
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
    # Measured: median 19.3 mm, max 69 mm (a standing serve turns the whole body, which the
    # seated linkage's fixed base cannot); the static second fits at 0.4 mm.
    assert np.median(angles["residual_rms_mm"]) < 25.0
    assert angles["residual_rms_mm"].iloc[:40].mean() < 2.0
    times, elbow = _marker_elbow_deg(SERVE, rot)
    marker = np.interp(angles["time_s"], times, elbow)
    ik = np.degrees(angles["elbow_flexion"].to_numpy())
    # Measured: r = 0.98; RMS 24 degrees where the angle at RELB exceeds 20 (the issue's
    # target is 5: not met; RELB sits 6 cm lateral of the GH-wrist line, docs/recordings.md).
    assert np.corrcoef(ik, marker)[0, 1] > 0.95
    table = pd.read_csv(out / "tables" / "calibration.csv")
    assert set(table["source"]) == {"static"}


def test_a_sample_stops_where_what_is_left_is_below_the_tolerance(tmp_path: Path) -> None:
    """The solver's convergence test (a step below tolerance_rad, or steps contracting so that
    what is left is) on the serve, where large residuals make Gauss-Newton converge linearly:
    every determined joint within 0.02 degree of a solve to 1e-9 rad. Measured 0.004 (a rule
    1000 times too loose: 4.3 degrees). Without following the heading the fit is poor enough
    (19 mm, 69 at worst) that samples end in other minima: 11-13 degrees either way."""
    from dataclasses import replace

    from mocapik.ingest.load import ingest
    from mocapik.joints import joint_index
    from mocapik.pipeline.config import load_config, stage_params
    from mocapik.reconstruct.solve import reconstruct

    root, _ = tennis_dataset(tmp_path / "tennis")
    with (root / "dataset.toml").open("a") as toml:  # as docs/recordings.md fits the serve
        toml.write('[markers]\nfollow_pelvis = "heading"\n')
    params = stage_params(load_config(overrides=["reconstruct.limits=anatomical"])).reconstruct
    ing = ingest(root)
    solves = [reconstruct(ing.trials, ing.anthropometry, ing.dataset.spec.birds,
                          replace(params, tolerance_rad=tol)) for tol in (1e-5, 1e-9)]  # fmt: skip
    split = (joint_index("neck_horizontal"), joint_index("head_axial_rotation"))
    determined = [j for j in range(14) if j not in split]
    gap = np.rad2deg(np.abs(solves[0].q_rad - solves[1].q_rad))[:, determined]
    assert gap.max() < 0.02
    assert solves[0].iterations.mean() < 0.5 * solves[1].iterations.mean()


def _body_lean_deg(path: Path, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The C7-to-hip line's forward lean from the vertical, in the pelvis's own sagittal plane
    (its heading per frame) [deg], as a change from the first 0.8 s (the static stretch)."""
    t = read_marker_file(path)
    pelvis = t.get(("LASI", "RASI", "LPSI", "RPSI"), "") @ rot.T
    up = t.get(("C7",), "")[:, 0] @ rot.T - hip_point(pelvis)
    forward = (pelvis[:, 0] + pelvis[:, 1] - pelvis[:, 2] - pelvis[:, 3]) / 2
    forward[:, 2] = 0.0
    forward /= np.linalg.norm(forward, axis=1)[:, None]
    lean = np.degrees(np.arctan2(np.sum(up * forward, axis=1), up[:, 2]))
    return t.time_s, lean - lean[t.time_s < 0.8].mean()


def test_following_the_pelvis_heading_takes_a_standing_turn_off_the_trunk(
        tmp_path: Path) -> None:  # fmt: skip
    from typer.testing import CliRunner

    from mocapik.cli.main import app

    root, rot = tennis_dataset(tmp_path / "tennis")
    with (root / "dataset.toml").open("a") as toml:
        toml.write('[markers]\nfollow_pelvis = "heading"\n')
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["reconstruct", str(root), "--out", str(out), "--quiet",
                                      "--set", "reconstruct.limits=anatomical"])  # fmt: skip
    assert result.exit_code == 0, result.output
    angles = pd.read_parquet(out / "data" / "joint_angles.parquet")
    times, lean = _body_lean_deg(SERVE, rot)
    marker = np.interp(angles["time_s"], times, lean)
    trunk = -np.degrees(angles["torso_extension"].to_numpy())
    trunk -= trunk[angles["time_s"].to_numpy() < 0.8].mean()
    # Measured: 1.1 degrees RMS (r = 0.9996) over a lean of -27..67 degrees; without following
    # the heading 8.9 (the serve turns the body, and a lean in L splits into lateral bend).
    assert np.sqrt(np.mean((trunk - marker) ** 2)) < 3.0
    # Measured: median 17.7 mm, largest 43 mm (19.3 and 69 without following it).
    assert np.median(angles["residual_rms_mm"]) < 19.0
    assert angles["residual_rms_mm"].max() < 60.0
    notes = pd.read_csv(out / "tables" / "trial_notes.csv")
    assert list(notes.columns) == ["subject_id", "trial_id", "note"]
    said = " ".join(notes.loc[notes["trial_id"] == "serve", "note"])
    assert "pelvis heading followed: turns of up to" in said
    assert "upper_arm cluster: rigid-fit residual median" in said


def test_the_heading_is_found_and_turned_back_about_any_vertical() -> None:
    from mocapik.ingest.heading import heading_rad, turns_back

    up = np.array([0.0, -1.0, 1.0]) / np.sqrt(2.0)  # a lab whose vertical is not its z
    turned = np.radians(np.linspace(-170.0, 400.0, 60))  # past +-180: unwrapped
    start = np.cross(up, [1.0, 0.0, 0.0])
    forward = Rotation.from_rotvec(turned[:, None] * up).apply(start)
    forward[7] = np.nan  # a frame without the pelvis
    heading = heading_rad(forward, up)
    seen = np.isfinite(heading)
    assert not seen[7] and seen.sum() == 59
    np.testing.assert_allclose(np.diff(heading[seen]), np.diff(turned[seen]), atol=1e-12)
    back = turns_back(heading, float(heading[0]), up)
    faced = np.einsum("tij,tj->ti", back[seen], forward[seen])
    np.testing.assert_allclose(faced, np.broadcast_to(forward[0], faced.shape), atol=1e-12)
    assert np.isnan(back[7]).all()


def test_following_the_heading_needs_the_pelvis() -> None:
    from mocapik.ingest.markers import marker_spec
    from mocapik.ingest.segments import segment_spec

    with pytest.raises(MarkerError, match="needs the pelvis markers"):
        marker_spec({"follow_pelvis": "heading", "pelvis": []})
    with pytest.raises(MarkerError, match="follow_pelvis 'yaw': expected one of none, heading"):
        marker_spec({"follow_pelvis": "yaw"})
    with pytest.raises(MarkerError, match="needs a pelvis segment"):
        segment_spec({"follow_pelvis": "heading", "pelvis": ""})
    assert segment_spec({"follow_pelvis": "heading"}).follow_pelvis == "heading"


ROTATIONS = DATA / "C3DRotationExample.c3d"  # Apache-2.0, see tests/data/README.md


def test_segment_poses_read_from_the_rotation_group() -> None:
    from mocapik.ingest.segments import read_segment_file

    t = read_segment_file(ROTATIONS)
    assert t.pos_m.shape == (340, 21, 3) and "r_uarm" in t.labels  # "_4X4" dropped
    k = t.index("r_larm")
    finite = np.isfinite(t.rot[:, k, 0, 0])
    rot = t.rot[finite, k]
    np.testing.assert_allclose(np.einsum("tji,tjk->tik", rot, rot), np.eye(3)[None] * np.ones(
        (len(rot), 1, 1)), atol=1e-5)  # fmt: skip
    # Origins at joint centres: the forearm's (EJC) 29 cm from the upper arm's (GH).
    gap = np.linalg.norm(t.pos_m[finite, k] - t.pos_m[finite, t.index("r_uarm")], axis=1)
    assert np.allclose(gap, gap[0], atol=1e-3) and 0.25 < gap[0] < 0.35


def segments_dataset(root: Path) -> Path:
    """The Theia3D file as a c3d-segments dataset, L facing the pelvis's forward (its y)."""
    from mocapik.ingest.segments import read_segment_file

    (root / "raw" / "S1").mkdir(parents=True)
    shutil.copy(ROTATIONS, root / "raw" / "S1" / "move.c3d")
    t = read_segment_file(ROTATIONS)
    pelvis, hand = t.index("pelvis"), t.index("r_hand")
    seen = np.flatnonzero(np.isfinite(t.pos_m[:, pelvis, 0]) & np.isfinite(t.pos_m[:, hand, 0]))
    forward = t.rot[seen[0], pelvis][:, 1]
    rot = _one_subject_dataset(root, "theia", "c3d-segments", 85.0,
                               float(np.arctan2(forward[1], forward[0])), 175)  # fmt: skip
    end = rot @ (t.pos_m[seen[-1], hand] - t.pos_m[seen[-1], pelvis])
    pd.DataFrame({
        "subject_id": ["S1"], "trial_id": ["move"], "file": ["raw/S1/move.c3d"],
        "target_azimuth_deg": [round(float(np.degrees(np.arctan2(-end[1], end[0]))))],
        "target_height": ["low"], "target_distance_cm": [60], "target_x": [end[0]],
        "target_y": [end[1]], "target_z": [end[2]], "repetition": [1],
        "onset_s": [float(t.time_s[seen[0]])], "offset_s": [float(t.time_s[seen[-1]])]},
    ).to_csv(root / "trials.csv", index=False)  # fmt: skip
    return root


def test_a_real_markerless_export_calibrates_from_its_segment_frames(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from mocapik.cli.main import app

    root = segments_dataset(tmp_path / "theia")
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["reconstruct", str(root), "--out", str(out), "--quiet",
                                      "--set", "reconstruct.limits=anatomical"])  # fmt: skip
    assert result.exit_code == 0, result.output
    angles = pd.read_parquet(out / "data" / "joint_angles.parquet")
    assert len(angles) > 300
    # Measured: median 15.4 mm, largest 30 mm (the hand is rigid with the forearm in the
    # linkage; the file's wrist bends). With the template's directions instead it was 35 mm,
    # three joints pinned at their limits, and the trial set aside.
    assert np.median(angles["residual_rms_mm"]) < 20.0
    table = pd.read_csv(out / "tables" / "calibration.csv")
    assert set(table["source"]) == {"segment frames"}
    gh = table.set_index("landmark").loc["GH"]
    assert gh["y_mm"] < -100  # the right shoulder lies to the right of SC (-y), as it should


def test_the_segments_table_is_checked() -> None:
    from mocapik.ingest.segments import segment_spec

    with pytest.raises(MarkerError, match="unknown key"):
        segment_spec({"axis": []})
    with pytest.raises(MarkerError, match="must be a rotation"):
        segment_spec({"axes": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]})
    with pytest.raises(MarkerError, match="a segment label"):
        segment_spec({"landmarks": {"FT": {"segment": 3}}})


def test_synthetic_marker_clusters_reconstruct_to_the_truth(tmp_path: Path) -> None:
    from mocapik.synth import SynthOptions, generate, write_dataset

    root = tmp_path / "c3d"
    options = SynthOptions(subjects=2, repetitions=1, geometry="departing", static=True, seed=4,
                           format="c3d-markers")
    write_dataset(generate(options), root)
    assert not (root / "landmarks.csv").exists() and len(list((root / "raw").rglob("*.c3d")))
    # Measured: every determined joint within 1.03 degree RMS, head orientation 0.44.
    _reconstructs_to_the_truth(root)


def test_skin_motion_slides_each_marker_with_its_joint(tmp_path: Path) -> None:
    """--skin-motion: every marker moves off its rigid place by G phi (SkinMotion), phi the
    segment's turn relative to its parent's: for the forearm, the elbow's flexion."""
    from mocapik.synth import SynthError, SynthOptions, generate, write_dataset

    base = {"subjects": 1, "repetitions": 1, "seed": 2, "format": "c3d-markers",
            "static": True, "geometry": "departing"}  # fmt: skip
    write_dataset(generate(SynthOptions(**base)), tmp_path / "rigid")  # type: ignore[arg-type]
    write_dataset(generate(SynthOptions(**base, skin_motion_m_per_rad=0.01)),  # type: ignore[arg-type]
                  tmp_path / "skin")  # fmt: skip
    assert "skin_motion_m_per_rad = 0.01" in (tmp_path / "skin/truth/generator.toml").read_text()
    held = [read_marker_file(tmp_path / d / "raw/S01/static.c3d").xyz_m for d in ("rigid", "skin")]
    # The static trial holds the zero posture: only the tracker's 0.5-degree noise turns phi.
    assert np.nanmax(np.linalg.norm(held[1] - held[0], axis=-1)) < 0.5e-3
    truth = pd.read_parquet(tmp_path / "skin/truth/joint_angles.parquet")
    ratios = []
    for trial in ("T001", "T002", "T003"):
        rigid, skin = (read_marker_file(tmp_path / d / f"raw/S01/{trial}.c3d")
                       for d in ("rigid", "skin"))  # fmt: skip
        assert skin.labels == rigid.labels
        tr = truth[truth.trial_id == trial]
        elbow = np.abs(np.interp(skin.time_s, tr.time_s, tr.elbow_flexion))
        moving = elbow > 0.5
        for name in ("FOREARM1", "FOREARM2", "FOREARM3", "FOREARM4", "WJC", "HAND1", "FT"):
            k = skin.labels.index(name)
            slid = np.linalg.norm(skin.xyz_m[:, k] - rigid.xyz_m[:, k], axis=-1)
            ratio = slid[moving] / elbow[moving]  # |G u|: the same in every sample
            assert np.std(ratio) < 0.1 * np.mean(ratio) + 2e-4, (name, ratio)
            ratios.append(np.mean(ratio))
    # |G u| over the markers: RMS m_per_rad in expectation (10 mm/rad), 7 markers' draws.
    assert 0.005 < np.sqrt(np.mean(np.square(ratios))) < 0.015, ratios
    with pytest.raises(SynthError, match="needs --format c3d-markers"):
        SynthOptions(format="ndi", skin_motion_m_per_rad=0.01)
    with pytest.raises(SynthError, match="--skin-motion must be"):
        SynthOptions(format="c3d-markers", skin_motion_m_per_rad=-0.01)


def test_cluster_orientations_average_the_skin_motion_landmark_markers_carry(
        tmp_path: Path) -> None:  # fmt: skip
    """With 10 mm/rad of skin motion on every marker, fitting the clusters' orientations
    (4 markers each) beats fitting the single landmark markers alone."""
    from mocapik.reconstruct.params import ReconstructParams
    from mocapik.synth import SynthOptions, generate, write_dataset

    from .conftest import DETERMINED, truth_errors

    root = tmp_path / "skin"
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, geometry="departing",
                                        static=True, seed=4, format="c3d-markers",
                                        skin_motion_m_per_rad=0.01)), root)  # fmt: skip
    rms, head, ing, rec = truth_errors(root)
    assert not ing.problems
    # Measured (orientation_weight_markers 1): determined joints 0.2-5.9 degrees RMS (mean 3.2;
    # upperarm_axial_rotation the worst), head 3.3, landmark residual median 7.8 mm (at 0.5:
    # 6.9 worst, head 3.1, 7.4 mm).
    assert max(rms[j] for j in DETERMINED) < 9.0 and head < 4.5, (rms, head)
    assert 4.0 < np.median(rec.residual_rms_mm) < 12.0
    # Measured: landmarks alone 17.4 degrees on upperarm_axial_rotation, head 5.7.
    alone, head_alone, _, _ = truth_errors(root, ReconstructParams(orientation_weight_markers=0.0))
    assert alone["upperarm_axial_rotation"] > 1.5 * rms["upperarm_axial_rotation"]
    assert head_alone > head
    # The clusters' own default weight (1) against the sensors' (0.5): the worst joint 5.9 against
    # 6.9 degrees, the mean 3.2 against 3.4.
    half, _, _, _ = truth_errors(root, ReconstructParams(orientation_weight_markers=0.5))
    assert max(rms[j] for j in DETERMINED) < max(half[j] for j in DETERMINED) - 0.5
    assert np.mean([rms[j] for j in DETERMINED]) < np.mean([half[j] for j in DETERMINED])


def test_plug_in_gaits_segments_keep_the_sensors_weight(tmp_path: Path) -> None:
    """Plug-in Gait's markers sit on the landmarks: its segments are not technical clusters,
    and the sensors' orientation_weight (0.5) fits them better than the clusters' (1) when the
    skin slides (5 mm per radian, 2 departing subjects)."""
    from mocapik.reconstruct.params import ReconstructParams
    from mocapik.synth import SynthOptions, generate, write_dataset

    from .conftest import DETERMINED, truth_errors

    root = tmp_path / "pig"
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, geometry="departing",
                                        static=True, seed=8, format="c3d-markers",
                                        marker_set="plug-in-gait", skin_motion_m_per_rad=0.005,
                                        occlusion=0.05)), root)  # fmt: skip
    rms, _, ing, _ = truth_errors(root)
    assert not ing.dataset.spec.birds_are_technical_clusters
    forced, _, _, _ = truth_errors(root, ReconstructParams(orientation_weight=1.0))
    mean = np.mean([rms[j] for j in DETERMINED])
    # Measured: 1.26 against 1.48 degrees (3 subjects: 1.25 against 1.50).
    assert mean < np.mean([forced[j] for j in DETERMINED]), (rms, forced)


def test_the_heads_orientation_beats_the_rigid_fits_of_its_clusters(tmp_path: Path) -> None:
    """Clusters sliding 2 mm per radian, 5 % occlusions: the head's orientation in the torso
    from the fit is at least as close to the truth as the two clusters' rigid fits composed
    (each segment's frame from its cluster's bird, the static trial's mounting removed)."""
    from mocapik.joints import JOINT_NAMES
    from mocapik.linkage import head_in_torso, rotation_angle_rad
    from mocapik.synth import SynthOptions, generate, write_dataset

    from .conftest import truth_errors

    root = tmp_path / "optical"
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, geometry="departing",
                                        static=True, seed=7, format="c3d-markers",
                                        skin_motion_m_per_rad=0.002, occlusion=0.05)), root)
    _, head, ing, rec = truth_errors(root)
    truth = pd.read_parquet(root / "truth" / "joint_angles.parquet")
    order = {seg: k for k, (_, seg) in enumerate(sorted(ing.dataset.spec.birds.items()))}
    squares, n = 0.0, 0
    for t in ing.trials:
        tr = truth[(truth.subject_id == t.subject_id) & (truth.trial_id == t.trial_id)]
        q_true = np.stack([np.interp(t.poses.time_s, tr.time_s, tr[c]) for c in JOINT_NAMES], 1)
        mount = np.asarray(ing.anthropometry[t.subject_id].birds_zero)[:, 3:].reshape(-1, 3, 3)
        torso, head_frame = (t.poses.rot_bird_to_L[:, order[s]] @ mount[order[s]].T
                             for s in ("torso", "head"))  # fmt: skip
        rigid = np.swapaxes(torso, 1, 2) @ head_frame
        axes = rec.linkages[t.subject_id].joint_axis
        squares += float(np.sum(rotation_angle_rad(rigid, head_in_torso(q_true, axes)) ** 2))
        n += len(q_true)
    rigid_deg = float(np.degrees(np.sqrt(squares / n)))
    # Measured: 0.71 against 0.83 degrees RMS (seeds 1, 3 and 7 of 4 subjects: 0.81 / 1.06,
    # 1.12 / 1.41, 0.91 / 1.08).
    assert head <= rigid_deg, (head, rigid_deg)


def test_the_pipeline_weighs_optical_clusters_with_their_own_weight(tmp_path: Path) -> None:
    """`mocapik reconstruct` on a c3d-markers dataset fits with orientation_weight_markers, and
    orientation_weight (the sensors') leaves it alone."""
    from typer.testing import CliRunner

    from mocapik.cli.main import app
    from mocapik.ingest.load import ingest
    from mocapik.joints import JOINT_NAMES
    from mocapik.reconstruct.params import ReconstructParams
    from mocapik.reconstruct.solve import reconstruct
    from mocapik.synth import SynthOptions, generate, write_dataset

    root = tmp_path / "optical"
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, geometry="departing",
                                        static=True, seed=5, format="c3d-markers",
                                        skin_motion_m_per_rad=0.005)), root)  # fmt: skip
    ing = ingest(root)
    assert ing.dataset.spec.birds_are_technical_clusters

    def direct(weight: float) -> np.ndarray:
        rec = reconstruct(ing.trials, ing.anthropometry, ing.dataset.spec.birds,
                          ReconstructParams(orientation_weight=weight))  # fmt: skip
        return rec.q_rad

    def run(*sets: str) -> np.ndarray:
        out = tmp_path / f"out{len(list(tmp_path.iterdir()))}"
        args = ["reconstruct", str(root), "--out", str(out), "--quiet"]
        result = CliRunner().invoke(app, args + [a for s in sets for a in ("--set", s)])
        assert result.exit_code == 0, result.output
        angles = pd.read_parquet(out / "data" / "joint_angles.parquet")
        return angles[list(JOINT_NAMES)].to_numpy()

    at_one, at_half = direct(1.0), direct(0.5)
    assert np.abs(at_one - at_half).max() > 1e-3  # the weight matters here
    default = run()
    assert np.abs(default - at_one).max() < 1e-6
    assert np.abs(run("reconstruct.orientation_weight_markers=0.5") - at_half).max() < 1e-6
    assert np.abs(run("reconstruct.orientation_weight=2") - default).max() == 0.0


def test_synthetic_segment_poses_are_anatomical_and_reconstruct_to_the_truth(
        tmp_path: Path) -> None:  # fmt: skip
    from mocapik.ingest.segments import read_segment_file
    from mocapik.synth import SynthOptions, generate, write_dataset
    from mocapik.synth.sensors import TRANSMITTER_ROT_TO_L

    root = tmp_path / "segments"
    options = SynthOptions(subjects=2, repetitions=1, geometry="departing", static=True, seed=4,
                           format="c3d-segments")
    write_dataset(generate(options), root)
    assert 'kind = "c3d-segments"' in (root / "dataset.toml").read_text()
    assert not (root / "landmarks.csv").exists()
    # The static trial holds the zero posture: every segment frame is parallel to L there
    # (the transmitter's rotation aside), to within the tracker's 0.5-degree noise.
    held = read_segment_file(root / "raw" / "S01" / "static.c3d")
    assert {"torso", "head", "upper_arm", "forearm", "hand", "GH", "FT"} <= set(held.labels)
    rot_l = np.einsum("ij,tsjk->tsik", TRANSMITTER_ROT_TO_L, held.rot)
    off = np.degrees(np.arccos(np.clip((np.trace(rot_l, axis1=2, axis2=3) - 1) / 2, -1, 1)))
    assert np.median(off) < 1.0 and off.max() < 3.0, (np.median(off), off.max())
    # Measured: every determined joint within 1.06 degree RMS, head orientation 0.44.
    _reconstructs_to_the_truth(root)


def _reconstructs_to_the_truth(root: Path) -> None:
    """The two synthetic subjects (56 reaches, static trials) within the reconstruction targets."""
    from .conftest import DETERMINED, truth_errors

    rms, head, ing, rec = truth_errors(root)
    assert len(ing.trials) == 56 and not ing.problems
    assert set(ing.calibration["source"]) == {"static"}
    assert max(rms[j] for j in DETERMINED) < 1.5, rms
    assert head < 1.5
    assert np.median(rec.residual_rms_mm) < 2.0


def test_a_landmark_offset_is_in_the_axes_of_l_whichever_way_the_lab_points(
        tmp_path: Path) -> None:  # fmt: skip
    """The tennis lab faces the subject along its y: the preset's EJC, 3.5 cm medial of RELB,
    must come out along L's y (the subject's left), not along the lab's y."""
    from mocapik.ingest.load import subject_marker_model, subject_tasks
    from mocapik.joints import LANDMARKS

    root, rot = tennis_dataset(tmp_path / "tennis")
    assert abs(rot[1, 1]) < 0.2  # the lab's y is far from L's y here
    task = subject_tasks(root).tasks[0]
    model = subject_marker_model(task.spec, task.static_rows, task.rows)
    index, offset = model.landmark_table
    bird = next(b for b, seg in model.birds.items() if seg == "upper_arm")
    centroid = model.shapes[bird].mean(axis=0)  # the bird's origin at the reference posture
    t = read_marker_file(SERVE)
    relb = np.nanmedian(t.get(("RELB",), "")[t.time_s <= 0.8, 0], axis=0)
    ejc = centroid + offset[LANDMARKS.index("EJC")]  # both in the reference's shifted lab frame
    assert index[LANDMARKS.index("EJC")] == list(model.birds).index(bird)
    shift = model.hip_target_m - hip_point(np.nanmedian(
        t.get(("LASI", "RASI", "LPSI", "RPSI"), "")[t.time_s <= 0.8], axis=0)[None])[0]
    np.testing.assert_allclose(rot @ (ejc - relb - shift), [0.0, 0.035, 0.0], atol=1e-9)


def test_segment_poses_with_empty_point_units_are_read_in_the_unit_dataset_toml_gives(
        tmp_path: Path) -> None:  # fmt: skip
    """Segment poses (a ROTATION group) whose POINT:UNITS is empty are read as mm, C3D's
    default, unless ``[segments].point_units`` says otherwise; with it, the same poses as the
    files that declare their unit. init cannot judge their unit from a segment's span, so it
    lists them as an edit."""
    import ezc3d

    from mocapik.ingest.load import ingest
    from mocapik.ingest.segments import read_segment_file
    from mocapik.survey.init import init_dataset
    from mocapik.synth import SynthOptions, generate, write_dataset

    root = tmp_path / "segments"
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, static=True, seed=4,
                                        format="c3d-segments", length_unit="m")), root)
    before = ingest(root)
    files = sorted((root / "raw").rglob("*.c3d"))
    declared = read_segment_file(files[0])
    for file in files:
        c3d = ezc3d.c3d(str(file))
        assert c3d["parameters"]["POINT"]["UNITS"]["value"] == ["m"]
        c3d["parameters"]["POINT"]["UNITS"]["value"] = [""]
        c3d.write(str(file))
    np.testing.assert_allclose(read_segment_file(files[0]).pos_m, declared.pos_m / 1000.0)
    np.testing.assert_array_equal(read_segment_file(files[0], "m").pos_m, declared.pos_m)
    toml = root / "dataset.toml"
    toml.write_text(toml.read_text().replace("[segments]\n", '[segments]\npoint_units = "m"\n', 1))
    after = ingest(root)
    assert not after.problems
    for a, b in zip(before.trials, after.trials, strict=True):
        np.testing.assert_array_equal(a.landmarks_m, b.landmarks_m)
    survey = init_dataset(root / "raw", tmp_path / "ds")
    said = [e for e in survey.edits if "[segments].point_units" in e]
    assert len(said) == 1 and said[0].startswith(f"{len(files)} C3D file(s) leave POINT:UNITS "
                                                 "empty"), survey.edits
