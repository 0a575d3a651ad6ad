"""``mocapik init``: a dataset from a folder of recordings, each value with its evidence."""

from __future__ import annotations

import hashlib
import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from mocapik.cli.main import app
from mocapik.survey.init import InitError, init_dataset, subject_ids
from mocapik.synth import SynthOptions, generate, write_dataset

HERE = Path(__file__).parent
SERVE = HERE / "data" / "kinematics_tennis_serve.c3d"


def _tree_digest(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        h.update(p.relative_to(root).as_posix().encode())
        if p.is_file():
            h.update(p.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def optical(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A lab's optical folder: clusters of their own (4 markers each), 2 mm of skin motion per
    radian, 5 % of marker samples missing, a static file per subject, and a targets.csv."""
    root = tmp_path_factory.mktemp("optical")
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, seed=4, format="c3d-markers",
                                        skin_motion_m_per_rad=0.002, occlusion=0.05,
                                        geometry="departing", static=True)), root / "synth")
    shutil.copytree(root / "synth" / "raw", root / "raw")
    trials = pd.read_csv(root / "synth" / "trials.csv")
    reaches = trials[trials["kind"] == "reach"].copy()
    reaches["file"] = reaches["file"].str.removeprefix("raw/")
    for axis in "xyz":  # the synthetic targets are in inches; the folder's in metres
        reaches[f"target_{axis}"] = reaches[f"target_{axis}"] * 0.0254
    reaches[["file", "target_azimuth_deg", "target_height", "target_distance_cm", "target_x",
             "target_y", "target_z", "repetition"]].to_csv(root / "raw" / "targets.csv",
                                                            index=False)  # fmt: skip
    return root


def test_an_optical_folder_gives_its_clusters_static_trials_and_frame(optical: Path,
                                                                     tmp_path: Path) -> None:
    before = _tree_digest(optical / "raw")
    survey = init_dataset(optical / "raw", tmp_path / "ds")
    assert _tree_digest(optical / "raw") == before  # RAW_DIR never changes
    doc = tomllib.loads((tmp_path / "ds" / "dataset.toml").read_text())
    truth = tomllib.loads((optical / "synth" / "dataset.toml").read_text())
    assert doc["tracker"] == {"kind": "c3d-markers", "sampling_hz": 100.0}
    assert doc["units"]["length"] == "m"
    # The rigid groups are exactly the clusters, each named for its segment.
    assert doc["markers"]["clusters"] == truth["markers"]["clusters"]
    assert doc["markers"]["landmarks"] == truth["markers"]["landmarks"]  # markers named so
    # L from the data: up from the head's markers, forward where the head faces.
    rotation = np.array(doc["transmitter"]["rotation"])
    true_rotation = np.array(truth["transmitter"]["rotation"])
    angle = np.degrees(np.arccos(np.clip((np.trace(rotation @ true_rotation.T) - 1) / 2, -1, 1)))
    assert angle < 3.0, angle
    trials = pd.read_csv(tmp_path / "ds" / "trials.csv", keep_default_na=False)
    statics = trials[trials["kind"] == "static"]
    assert sorted(statics["subject_id"]) == ["S01", "S02"]
    assert all(Path(f).stem == "static" for f in statics["file"])
    listed = pd.read_csv(optical / "synth" / "trials.csv")
    assert len(trials) == len(listed)
    reaches = trials[trials["kind"] == "reach"].set_index(["subject_id", "trial_id"])
    expected = listed[listed["kind"] == "reach"].set_index(["subject_id", "trial_id"])
    assert np.allclose(reaches.loc[expected.index, "target_x"].astype(float),
                       expected["target_x"] * 0.0254)  # from targets.csv  # fmt: skip
    text = (tmp_path / "ds" / "dataset.toml").read_text()
    assert not any("[transmitter]" in e for e in survey.edits)  # the head shows forward
    assert "rate from POINT:RATE) in all 58 files" in text  # the evidence, as a comment
    assert "EDIT" in text and any("hip point" in e or "stature" in e for e in survey.edits)
    notes = (tmp_path / "ds" / "init_notes.md").read_text()
    assert "## To edit" in notes and notes.count(".c3d |") == 58  # a row per file


def test_clusters_labelled_the_labs_own_way_are_found_and_named_from_the_motion(
        optical: Path, tmp_path: Path) -> None:  # fmt: skip
    """Cluster labels that name no segment (``CL3_1``, numbered in no body order) and no pelvis
    or head markers to show the vertical: the groups are still exactly the clusters (the
    rigidly joined forearm and hand apart by their numbers), up comes from the trunk's motion
    (the hip it turns about lies below its cluster), and each group's segment from the motion."""
    import ezc3d

    truth = tomllib.loads((optical / "synth" / "dataset.toml").read_text())
    clusters = truth["markers"]["clusters"]
    order = ["torso", "upper_arm", "forearm", "hand", "head"]  # CL1 ... CL5
    rename = {m: f"CL{k + 1}_{i + 1}" for k, seg in enumerate(order)
              for i, m in enumerate(clusters[seg])}  # fmt: skip
    raw = tmp_path / "raw"
    shutil.copytree(optical / "raw", raw)
    for path in raw.rglob("*.c3d"):
        c3d = ezc3d.c3d(str(path))
        labels = c3d["parameters"]["POINT"]["LABELS"]["value"]
        c3d["parameters"]["POINT"]["LABELS"]["value"] = [rename.get(m, m) for m in labels]
        c3d.write(str(path))
    init_dataset(raw, tmp_path / "ds")
    doc = tomllib.loads((tmp_path / "ds" / "dataset.toml").read_text())
    found = doc["markers"]["clusters"]
    assert found == {seg: [rename[m] for m in clusters[seg]] for seg in clusters}, found
    rotation = np.array(doc["transmitter"]["rotation"])
    true_rotation = np.array(truth["transmitter"]["rotation"])
    angle = np.degrees(np.arccos(np.clip((np.trace(rotation @ true_rotation.T) - 1) / 2, -1, 1)))
    assert angle < 3.0, angle
    text = (tmp_path / "ds" / "dataset.toml").read_text()
    assert "the point the torso cluster turns about (the hip) to the cluster" in text


def test_c3d_files_with_empty_point_units_get_the_unit_their_markers_show(
        optical: Path, tmp_path: Path) -> None:  # fmt: skip
    """Files written by a script with POINT:UNITS left empty over metres were read as mm (C3D's
    default): a body 1 mm across, so init found no rigid group at all and wrote a dataset that
    check refused ("T1 belongs to the torso, which has no cluster"). init now reads their unit
    from their markers' span, writes it as [markers].point_units with the evidence, and the
    groups are the clusters again. A declared unit that gives no body's size is an edit."""
    import ezc3d

    raw = tmp_path / "raw"
    shutil.copytree(optical / "raw", raw)
    files = sorted(raw.rglob("*.c3d"))
    for path in files:
        c3d = ezc3d.c3d(str(path))
        c3d["parameters"]["POINT"]["UNITS"]["value"] = [""]
        del c3d["data"]["meta_points"]
        c3d.write(str(path))
    survey = init_dataset(raw, tmp_path / "ds")
    doc = tomllib.loads((tmp_path / "ds" / "dataset.toml").read_text())
    truth = tomllib.loads((optical / "synth" / "dataset.toml").read_text())
    assert doc["markers"]["point_units"] == "m"
    assert doc["markers"]["clusters"] == truth["markers"]["clusters"]
    text = (tmp_path / "ds" / "dataset.toml").read_text()
    assert f"POINT:UNITS empty in {len(files)} file(s): their markers span" in text
    assert ("each file scales its markers by its own POINT:UNITS, or [markers].point_units "
            "where that is empty") in text
    assert not any("POINT:UNITS" in e for e in survey.edits)
    # One file declared mm over metres: no table can say otherwise, so it is an edit.
    c3d = ezc3d.c3d(str(files[0]))
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    del c3d["data"]["meta_points"]
    c3d.write(str(files[0]))
    survey = init_dataset(raw, tmp_path / "ds2")
    odd = [e for e in survey.edits if "export them again with the right one" in e]
    assert len(odd) == 1 and "1 file(s) hold markers spanning 0.000" in odd[0], survey.edits


def test_landmarks_seen_only_in_the_static_trial_leave_the_heading_to_the_reaches_start(
        optical: Path, tmp_path: Path) -> None:  # fmt: skip
    """Anatomical markers placed for the static trial alone (NaN in every reach) under the lab's
    own names, and clusters labelled TH, RUA, RFA, RHND, HD: the clusters are found exactly,
    the static-only markers are the landmark candidates, and forward comes from the hand where
    the reaches start (on the thigh, ahead of the trunk), not from the static trial, whose arm
    hangs at the side (52 degrees off here); the heading is marked CHECK."""
    import ezc3d

    truth = tomllib.loads((optical / "synth" / "dataset.toml").read_text())
    clusters = truth["markers"]["clusters"]
    prefix = {"torso": "TH", "head": "HD", "upper_arm": "RUA", "forearm": "RFA", "hand": "RHND"}
    rename = {m: f"{prefix[seg]}{i + 1}" for seg, ms in clusters.items()
              for i, m in enumerate(ms)}  # fmt: skip
    anatomical = {"T1": "C7", "SC": "RSC", "HNJ": "NECK", "EYE": "NOSE", "TRL": "LEAR",
                  "TRR": "REAR", "GH": "RSHO", "EJC": "RELB", "WJC": "RWRI", "FT": "RFIN"}
    raw = tmp_path / "raw"
    shutil.copytree(optical / "raw", raw)
    for path in raw.rglob("*.c3d"):
        c3d = ezc3d.c3d(str(path))
        labels = c3d["parameters"]["POINT"]["LABELS"]["value"]
        if path.stem != "static":
            points = c3d["data"]["points"]
            points[:3, [i for i, m in enumerate(labels) if m in anatomical], :] = np.nan
            c3d["data"]["points"] = points
        c3d["parameters"]["POINT"]["LABELS"]["value"] = [rename.get(m, anatomical.get(m, m))
                                                         for m in labels]  # fmt: skip
        c3d.write(str(path))
    survey = init_dataset(raw, tmp_path / "ds")
    assert any(e.startswith("dataset.toml [transmitter].rotation: forward guessed")
               for e in survey.edits), survey.edits  # fmt: skip
    doc = tomllib.loads((tmp_path / "ds" / "dataset.toml").read_text())
    assert doc["markers"]["clusters"] == {seg: [rename[m] for m in ms]
                                          for seg, ms in clusters.items()}  # fmt: skip
    text = (tmp_path / "ds" / "dataset.toml").read_text()
    candidates = text.split("landmark candidates): ")[1].splitlines()[0]
    assert sorted(candidates.split(", ")) == sorted(anatomical.values())
    forward = np.array(doc["transmitter"]["rotation"])[0]
    true_forward = np.array(truth["transmitter"]["rotation"])[0]
    off = np.degrees(np.arccos(np.clip(forward @ true_forward, -1, 1)))
    assert off < 20.0, off
    assert "at the reaches' starts" in text and "CHECK" in text.split("# forward:")[1][:300]


@pytest.mark.parametrize("clusters_too", [False, True])
def test_landmark_markers_under_numbers_are_all_candidates(optical: Path, tmp_path: Path,
                                                           clusters_too: bool) -> None:  # fmt: skip
    """Landmark markers labelled LM01 ... LM10 (and, ``clusters_too``, the clusters CL1_1 ...
    in no body order): the head's four (ears, eye, neck) ride it as a rigid group cut from its
    cluster by their labels, which takes no segment (it made the head's family look level with
    the head, so no head was found and every arm segment shifted); they are landmark candidates
    with the other six, and the clusters are exactly the clusters, each named right."""
    import ezc3d

    truth = tomllib.loads((optical / "synth" / "dataset.toml").read_text())
    clusters = truth["markers"]["clusters"]
    landmarks = {m: f"LM{i + 1:02d}" for i, m in enumerate(truth["markers"]["landmarks"])}
    order = ["torso", "upper_arm", "forearm", "hand", "head"]  # CL1 ... CL5
    rename = ({m: f"CL{k + 1}_{i + 1}" for k, seg in enumerate(order)
               for i, m in enumerate(clusters[seg])} if clusters_too else {})  # fmt: skip
    raw = tmp_path / "raw"
    shutil.copytree(optical / "raw", raw)
    for path in raw.rglob("*.c3d"):
        c3d = ezc3d.c3d(str(path))
        labels = c3d["parameters"]["POINT"]["LABELS"]["value"]
        c3d["parameters"]["POINT"]["LABELS"]["value"] = [rename.get(m, landmarks.get(m, m))
                                                         for m in labels]  # fmt: skip
        c3d.write(str(path))
    survey = init_dataset(raw, tmp_path / "ds")
    doc = tomllib.loads((tmp_path / "ds" / "dataset.toml").read_text())
    assert doc["markers"]["clusters"] == {seg: [rename.get(m, m) for m in ms]
                                          for seg, ms in clusters.items()}  # fmt: skip
    edit = next(e for e in survey.edits if "[markers.landmarks]" in e)
    assert sorted(edit.split("candidates: ")[1].split(", ")) == sorted(landmarks.values()), edit


def test_init_never_replaces_a_dataset_nor_writes_into_the_raw_folder(optical: Path,
                                                                      tmp_path: Path) -> None:
    out = tmp_path / "ds"
    init_dataset(optical / "raw", out)
    stamp = (out / "dataset.toml").stat().st_mtime_ns
    with pytest.raises(InitError, match="--force"):
        init_dataset(optical / "raw", out)
    assert (out / "dataset.toml").stat().st_mtime_ns == stamp
    with pytest.raises(InitError, match="inside RAW_DIR"):
        init_dataset(optical / "raw", optical / "raw" / "ds")
    init_dataset(optical / "raw", out, force=True)
    assert (out / "dataset.toml").is_file()


def test_the_initialised_folder_passes_check_with_no_edit(optical: Path, tmp_path: Path) -> None:
    """L's origin, the hip point, is the point the torso cluster turns about in the reaches:
    found within 5 mm of the truth's, so the listed targets fit without an edit (on the main of
    2026-12-24, 080ce35, it was left to the user and check failed on every target)."""
    runner = CliRunner()
    made = runner.invoke(app, ["init", str(optical / "raw"), "--out", str(tmp_path / "ds")])
    assert made.exit_code == 0, made.output
    assert "58 files, 2 subjects, kind c3d-markers" in made.output
    doc = tomllib.loads((tmp_path / "ds" / "dataset.toml").read_text())
    truth = tomllib.loads((optical / "synth" / "dataset.toml").read_text())
    rot = np.array(doc["transmitter"]["rotation"])
    shift = np.array(doc["transmitter"]["translation"])
    true_rot = np.array(truth["transmitter"]["rotation"])
    true_shift = 0.0254 * np.array(truth["transmitter"]["translation"])  # inches
    hip_lab, true_hip_lab = -rot.T @ shift, -true_rot.T @ true_shift  # L's origin in the lab
    assert np.linalg.norm(hip_lab - true_hip_lab) < 0.005, (hip_lab, true_hip_lab)
    assert doc["seat"]["hip_point"] == [0.0, 0.0, 0.0]
    text = (tmp_path / "ds" / "dataset.toml").read_text()
    assert "the point the torso cluster turns about in the reaches" in text
    checked = runner.invoke(app, ["check", str(tmp_path / "ds")])
    assert checked.exit_code == 0, checked.output
    assert "2 static" in checked.output


def _static_rewritten(raw: Path, keep_s: float, move_from_s: float | None = None) -> None:
    """Each subject's static.c3d cut to its first ``keep_s`` [s]; from ``move_from_s`` on,
    every marker carried 10 cm forward over 0.3 s (the subject shifts in the chair)."""
    import ezc3d

    for path in sorted(raw.rglob("static.c3d")):
        c3d = ezc3d.c3d(str(path))
        rate = float(c3d["parameters"]["POINT"]["RATE"]["value"][0])
        points = c3d["data"]["points"][:, :, : round(keep_s * rate)]
        if move_from_s is not None:
            t = np.arange(points.shape[2]) / rate
            points[0] += 0.1 * np.clip((t - move_from_s) / 0.3, 0.0, 1.0)
        new = ezc3d.c3d()
        new["parameters"]["POINT"]["RATE"]["value"] = [rate]
        new["parameters"]["POINT"]["LABELS"]["value"] = c3d["parameters"]["POINT"]["LABELS"][
            "value"]
        new.add_parameter("POINT", "UNITS", c3d["parameters"]["POINT"]["UNITS"]["value"])
        new["data"]["points"] = points
        new.write(str(path))


def test_a_static_file_of_any_length_is_a_static_trial_with_an_id_of_its_own(
        optical: Path, tmp_path: Path) -> None:  # fmt: skip
    """Stillness was judged in whole 0.5 s blocks and a file's last part-block left out: a
    1.3 s static file (or 2 s at 250 Hz) was 77 % still, short of the 80 % a static file is,
    so init listed it as a reach and added its still stretch as a static trial under the same
    id, ``static``, which check refused (twice, on the main of 2026-12-25, 6ab0967). A file
    the subject shifts in is still listed both ways, under two ids."""
    runner = CliRunner()
    for keep_s, move_from_s, ids in ((1.3, None, ["static"]),
                                     (2.0, 1.2, ["static", "static_2"])):  # fmt: skip
        raw = tmp_path / f"raw_{keep_s}"
        shutil.copytree(optical / "raw", raw)
        _static_rewritten(raw, keep_s, move_from_s)
        out = tmp_path / f"ds_{keep_s}"
        assert runner.invoke(app, ["init", str(raw), "--out", str(out)]).exit_code == 0
        trials = pd.read_csv(out / "trials.csv", keep_default_na=False)
        mine = trials[(trials.subject_id == "S01") & trials.file.str.endswith("static.c3d")]
        assert sorted(mine.trial_id) == ids, mine
        statics = mine[mine.kind == "static"]
        assert len(statics) == 1
        if move_from_s is None:  # the whole file
            assert float(statics.offset_s.iloc[0]) == pytest.approx(keep_s, abs=0.011)
        else:
            assert float(statics.offset_s.iloc[0]) <= move_from_s + 1e-9
        assert not trials.duplicated(["subject_id", "trial_id"]).any(), trials  # check's refusal
        assert (trials.kind == "static").sum() == 2, trials  # one per subject


def test_targets_that_do_not_fit_the_reaches_leave_the_heading_to_the_head(
        optical: Path, tmp_path: Path) -> None:  # fmt: skip
    """targets.csv in inches, not the metres init reads: turned onto them, the fingertip's
    reach ends miss them by metres, so the heading comes from the head's markers, as without
    targets.csv, and the comment asks about the unit; in metres, from the reaches (within
    0.2 degrees of the truth: measured 0.0, where the first subject's head gave 2.5)."""
    raw = tmp_path / "raw"
    shutil.copytree(optical / "raw", raw)
    targets = pd.read_csv(raw / "targets.csv")
    for axis in "xyz":
        targets[f"target_{axis}"] = targets[f"target_{axis}"] / 0.0254
    targets.to_csv(raw / "targets.csv", index=False)
    truth = np.array(tomllib.loads((optical / "synth" / "dataset.toml").read_text())
                     ["transmitter"]["rotation"])  # fmt: skip
    for folder, said, within in ((raw, "are targets.csv's coordinates in metres, in L?", 3.0),
                                 (optical / "raw", "# forward: from the reaches", 0.2)):
        out = tmp_path / f"ds_{len(str(folder))}"
        init_dataset(folder, out)
        text = (out / "dataset.toml").read_text()
        assert said in text, text
        rotation = np.array(tomllib.loads(text)["transmitter"]["rotation"])
        angle = np.degrees(np.arccos(np.clip((np.trace(rotation @ truth.T) - 1) / 2, -1, 1)))
        assert angle < within, angle


def test_init_then_run_with_no_edit_reconstructs_every_trial(optical: Path,
                                                              tmp_path: Path) -> None:
    """A folder without targets: init, then run with no edit, gives every trial's angles
    (on 080ce35 the hip point was left at the lab's origin: 27 of the 56 trials failed the
    fit)."""
    raw = tmp_path / "raw"
    shutil.copytree(optical / "raw", raw, ignore=shutil.ignore_patterns("targets.csv"))
    runner = CliRunner()
    assert runner.invoke(app, ["init", str(raw), "--out", str(tmp_path / "ds")]).exit_code == 0
    done = runner.invoke(app, ["run", str(tmp_path / "ds"), "--out", str(tmp_path / "out")])
    assert done.exit_code == 0, done.output
    angles = pd.read_parquet(tmp_path / "out" / "data" / "joint_angles.parquet")
    assert angles.groupby(["subject_id", "trial_id"]).ngroups == 56
    quarantine = pd.read_csv(tmp_path / "out" / "tables" / "quarantine.csv")
    assert not len(quarantine), quarantine.reason.tolist()


def test_a_plug_in_gait_file_is_recognised_with_its_heading(tmp_path: Path) -> None:
    (tmp_path / "raw" / "S1").mkdir(parents=True)
    shutil.copy(SERVE, tmp_path / "raw" / "S1" / "serve.c3d")
    init_dataset(tmp_path / "raw", tmp_path / "ds")
    doc = tomllib.loads((tmp_path / "ds" / "dataset.toml").read_text())
    assert doc["markers"]["preset"] == "plug-in-gait"
    assert doc["markers"]["follow_pelvis"] == "heading"  # a standing serve turns
    assert doc["tracker"]["sampling_hz"] == 50.0
    rotation = np.array(doc["transmitter"]["rotation"])
    assert np.allclose(rotation[2], [0.0, 0.0, 1.0])
    # The pelvis's heading in its first second, against the first frame's (-97.8 degrees).
    heading = np.degrees(np.arctan2(rotation[0, 1], rotation[0, 0]))
    assert abs(heading - -97.8) < 2.0, heading
    stature = pd.read_csv(tmp_path / "ds" / "subjects.csv")["stature_cm"].iloc[0]
    assert 140.0 < stature < 200.0  # from the head's height while standing


@pytest.mark.parametrize("kind", ["flock-of-birds", "polhemus-liberty", "trakstar", "ndi"])
def test_tracker_logs_give_their_kind_rate_and_static(kind: str, tmp_path: Path) -> None:
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=2, format=kind,
                                        static=True)), tmp_path / "synth")  # fmt: skip
    init_dataset(tmp_path / "synth" / "raw", tmp_path / "ds")
    doc = tomllib.loads((tmp_path / "ds" / "dataset.toml").read_text())
    assert doc["tracker"] == {"kind": kind, "sampling_hz": 100.0}
    assert sorted(doc["birds"]) == ["1", "2", "3", "4", "5"]
    trials = pd.read_csv(tmp_path / "ds" / "trials.csv", keep_default_na=False)
    assert list(trials.loc[trials["kind"] == "static", "trial_id"]) == ["static"]
    landmarks = pd.read_csv(tmp_path / "ds" / "landmarks.csv")
    assert set(landmarks["landmark"]) == {"T1", "SC", "GH", "EJC", "WJC", "FT", "HNJ", "EYE",
                                          "TRL", "TRR"}  # to fill in  # fmt: skip


def test_a_segment_pose_folder_finds_its_static_trial(tmp_path: Path) -> None:
    """C3D files of segment poses (a ROTATION group, no markers): each segment's origin and
    axis points judge the stillness, so the static file is a static trial. On 9426508 no
    stretch of such a file was ever still: the static file was listed as a reach."""
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=3,
                                        format="c3d-segments", static=True)),
                  tmp_path / "synth")  # fmt: skip
    init_dataset(tmp_path / "synth" / "raw", tmp_path / "ds")
    doc = tomllib.loads((tmp_path / "ds" / "dataset.toml").read_text())
    assert doc["tracker"]["kind"] == "c3d-segments"
    trials = pd.read_csv(tmp_path / "ds" / "trials.csv", keep_default_na=False)
    statics = trials[trials["kind"] == "static"]
    assert list(statics["file"]) == ["raw/S01/static.c3d"], trials
    assert (trials["kind"] == "reach").sum() == 28
    assert float(statics["offset_s"].iloc[0]) == pytest.approx(2.0, abs=0.011)
    # Its [segments] from the labels (on 9426508 none was written: the Theia3D preset's
    # labels, r_clavicle first, were looked for and every trial set aside); with the lab's
    # [transmitter] (what init marks EDIT) copied in, check passes.
    truth = tomllib.loads((tmp_path / "synth" / "dataset.toml").read_text())
    assert doc["segments"]["segments"] == truth["segments"]["segments"]
    assert doc["segments"]["landmarks"] == truth["segments"]["landmarks"]
    inch = 0.0254
    lab = truth["transmitter"]
    text = (tmp_path / "ds" / "dataset.toml").read_text().replace(
        "rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]  # EDIT: the "
        "transmitter's", f"rotation = {lab['rotation']}  # the transmitter's").replace(
        "translation = [0.0, 0.0, 0.0]  # EDIT", f"translation = "
        f"{[v * inch for v in lab['translation']]}  #")  # fmt: skip
    (tmp_path / "ds" / "dataset.toml").write_text(text)
    checked = CliRunner().invoke(app, ["check", str(tmp_path / "ds")])
    assert checked.exit_code == 0, checked.output
    assert "calibrated from its static trial (zero)" in checked.output


def test_a_tracker_table_gets_the_table_its_column_names_say(tmp_path: Path) -> None:
    """`synth --format tracker-table` (a wide, tab-separated table of microseconds and rotation
    matrices, named s1_x ... s5_r33): init writes the [table] the synth wrote, from the names
    (it had stopped: `no file is a recording mocapik reads`). With what only the lab knows
    copied in ([transmitter], [birds], [seat], the unit, landmarks.csv), check reads every
    file with it and finds no problem."""
    synth, ds = tmp_path / "synth", tmp_path / "ds"
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=2, format="tracker-table",
                                        static=True)), synth)  # fmt: skip
    init_dataset(synth / "raw", ds)
    doc = tomllib.loads((ds / "dataset.toml").read_text())
    truth = tomllib.loads((synth / "dataset.toml").read_text())
    assert doc["tracker"] == {"kind": "tracker-table", "sampling_hz": 100.0}
    for key in ("layout", "delimiter", "time", "time_unit", "position", "orientation",
                "orientation_columns"):  # fmt: skip
        assert doc["table"][key] == truth["table"][key], key
    assert doc["table"].get("matrix_order", "row") == truth["table"].get("matrix_order", "row")
    assert sorted(doc["birds"]) == ["1", "2", "3", "4", "5"]
    text = (ds / "dataset.toml").read_text()
    assert 'angle = "deg"                # unused: the orientations are rotation matrices' in text
    for name in ("transmitter", "birds", "seat"):
        doc[name] = truth[name]
    doc["units"]["length"] = truth["units"]["length"]
    lines = []
    for name, table in doc.items():
        if not isinstance(table, dict):
            lines.append(f"{name} = {json.dumps(table)}")
    for name, table in doc.items():
        if isinstance(table, dict):
            lines.append(f"[{name}]")
            lines += [f"{json.dumps(str(k))} = {json.dumps(v)}" for k, v in table.items()]
    (ds / "dataset.toml").write_text("\n".join(lines) + "\n")
    shutil.copy(synth / "landmarks.csv", ds / "landmarks.csv")
    checked = CliRunner().invoke(app, ["check", str(ds), "--workers", "1"])
    assert checked.exit_code == 0, checked.output
    assert "no problem found (the raw files read and cleaned as a run would" in checked.output


def test_a_position_only_sensor_is_said_so(tmp_path: Path) -> None:
    raw = tmp_path / "raw" / "S1"
    raw.mkdir(parents=True)
    t = np.arange(300) / 100.0
    frame = pd.DataFrame({"Time": t, "w1": 1.0, "x1": 0.0, "y1": 0.0, "z1": 0.0,
                          "loc1_x": 30 + 10 * np.sin(t), "loc1_y": 5.0, "loc1_z": 2.0,
                          "loc2_x": 40 + 20 * np.sin(t), "loc2_y": 8.0, "loc2_z": 3.0})
    frame.to_csv(raw / "T1.csv", index=False)
    survey = init_dataset(tmp_path / "raw", tmp_path / "ds")
    text = (tmp_path / "ds" / "dataset.toml").read_text()
    assert 'kind = "polhemus-liberty"' in text
    assert "sensor(s) 2 record positions only" in text
    assert any("position-only" in e for e in survey.edits)


def test_subjects_come_from_folders_or_names() -> None:
    assert subject_ids([Path("P1/a.c3d"), Path("P2/b.c3d")]) == ["P1", "P2"]
    assert subject_ids([Path("S01_T1.c3d"), Path("S02_T1.c3d")]) == ["S01", "S02"]
    assert subject_ids([Path("reach.c3d"), Path("static.c3d")]) == ["S1", "S1"]


def test_an_unreadable_folder_is_refused_with_its_reason(tmp_path: Path) -> None:
    (tmp_path / "raw").mkdir()
    (tmp_path / "raw" / "notes.txt").write_text("hello\n")
    with pytest.raises(InitError, match="no file is a recording mocapik reads"):
        init_dataset(tmp_path / "raw", tmp_path / "ds")
    with pytest.raises(InitError, match="is not a folder"):
        init_dataset(tmp_path / "ds_missing_raw", tmp_path / "ds")


def test_table_layouts_are_read_from_the_column_names_only_where_they_say() -> None:
    from mocapik.survey.files import table_layout

    ndi = table_layout(("Time (ms)", "Tool1 Tx", "Tool1 Ty", "Tool1 Tz", "Tool1 Q0", "Tool1 Qx",
                        "Tool1 Qy", "Tool1 Qz"), ",")  # fmt: skip
    assert ndi is not None and ndi["time_unit"] == "ms" and ndi["sensors"] == [1]
    assert ndi["position"] == ["Tool{n} Tx", "Tool{n} Ty", "Tool{n} Tz"]  # as written
    assert ndi["orientation"] == "quaternion" and ndi["quaternion_order"] == "wxyz"
    fob = table_layout(("time", *(f"b{n}.{q}" for n in (1, 2) for q in (
        "x", "y", "z", "azimuth", "elevation", "roll"))), ";")  # fmt: skip
    assert fob is not None and fob["orientation"] == "euler" and fob["euler_order"] == "ZYX"
    assert fob["time_unit"] == "s" and fob["sensors"] == [1, 2] and fob["delimiter"] == ";"
    xyzw = table_layout(("t_us", "s3_x", "s3_y", "s3_z", "s3_qx", "s3_qy", "s3_qz", "s3_qw"),
                        ",")  # fmt: skip
    assert xyzw is None  # no column says "time": not guessed
    assert table_layout(("timestamp", "s1_x", "s1_y", "s1_z"), ",") is None  # no orientation
    assert table_layout(("time", "a", "b", "c"), ",") is None
