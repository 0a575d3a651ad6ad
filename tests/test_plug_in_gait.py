"""A Plug-in Gait folder as a lab records it: ``mocapik init`` then ``mocapik run``, no edit.

The folders come from ``mocapik synth --marker-set plug-in-gait``: Plug-in Gait's upper-body
labels placed on departing subjects, 2 mm of skin motion per radian, 5 % of marker samples
missing at random, a static trial per subject, and the files re-expressed in a lab frame of
their own (z up, the subject facing 35 degrees off the lab's x, the origin a metre away), so
that nothing of the synthetic transmitter's frame is left for init to lean on.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from mocapik.cli.main import app
from mocapik.ingest.metadata import read_spec
from mocapik.synth import SynthOptions, generate, write_dataset

HEADING_DEG = 35.0
LAB_ORIGIN_M = np.array([1.2, -0.4, 0.0])  # L's origin (HPT) in the lab, before the floor
DETERMINED = ["torso_extension", "torso_lateral_bend", "torso_axial_rotation",
              "clavicle_horizontal", "clavicle_vertical", "shoulder_flexion",
              "shoulder_abduction", "upperarm_axial_rotation", "elbow_flexion"]  # fmt: skip


def _lab_rotation() -> np.ndarray:
    """p_lab = R_lab p_L + o: the lab's z up, its x 35 degrees off the subject's forward."""
    a = np.radians(HEADING_DEG)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


def _in_lab_frame(synth: Path, raw: Path, seat_height: float = 0.45) -> None:
    """The synthetic files (transmitter frame) re-expressed in the lab frame, into ``raw``.

    ``seat_height`` [m]: HPT above the floor (the lab's z = 0).
    """
    import ezc3d

    spec = read_spec(synth)
    for path in sorted((synth / "raw").rglob("*.c3d")):
        c3d = ezc3d.c3d(str(path))
        points = c3d["data"]["points"]
        xyz_tx = np.transpose(points[:3], (2, 1, 0))  # (T, M, 3)
        xyz_l = xyz_tx @ spec.rot_tx_to_L.T + spec.pos_tx_in_L_m
        xyz_lab = xyz_l @ _lab_rotation().T + LAB_ORIGIN_M + [0.0, 0.0, seat_height]
        points[:3] = np.transpose(xyz_lab, (2, 1, 0))
        c3d["data"]["points"] = points
        out = raw / path.relative_to(synth / "raw")
        out.parent.mkdir(parents=True, exist_ok=True)
        c3d.write(str(out))


def _runs_every_trial(runner: CliRunner, dataset: Path, out: Path, command: str = "run") -> None:
    """``mocapik run`` (or ``simulate``, the run up to the models' errors) with no edit: exit 0,
    no trial set aside, all 56 reaches modelled."""
    done = runner.invoke(app, [command, str(dataset), "--out", str(out)])
    assert done.exit_code == 0, done.output
    quarantine = pd.read_csv(out / "tables" / "quarantine.csv")
    assert not len(quarantine), quarantine.reason.tolist()
    errors = pd.read_csv(out / "tables" / "trial_errors.csv")
    assert errors.groupby(["subject_id", "trial_id"]).ngroups == 56


@pytest.fixture(scope="module", params=["plug-in-gait", "plug-in-gait-no-pelvis"])
def folder(request: pytest.FixtureRequest,
           tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, bool]:  # fmt: skip
    """A Plug-in Gait folder and its targets.csv, and whether it has the pelvis's markers."""
    root = tmp_path_factory.mktemp("pig")
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, seed=5, format="c3d-markers",
                                        marker_set=request.param, skin_motion_m_per_rad=0.002,
                                        occlusion=0.05, geometry="departing", static=True)),
                  root / "synth")  # fmt: skip
    _in_lab_frame(root / "synth", root / "raw")
    trials = pd.read_csv(root / "synth" / "trials.csv")
    reaches = trials[trials["kind"] == "reach"].copy()
    reaches["file"] = reaches["file"].str.removeprefix("raw/")
    for axis in "xyz":  # the synthetic targets are in inches, in L; the folder's in metres
        reaches[f"target_{axis}"] = reaches[f"target_{axis}"] * 0.0254
    reaches[["file", "target_azimuth_deg", "target_height", "target_distance_cm", "target_x",
             "target_y", "target_z", "repetition"]].to_csv(root / "raw" / "targets.csv",
                                                            index=False)  # fmt: skip
    return root, request.param == "plug-in-gait"


def test_the_synthetic_dataset_loses_no_trial_to_occlusions(folder: tuple[Path, bool],
                                                            tmp_path: Path) -> None:  # fmt: skip
    """Its own dataset.toml: every trial reconstructed. With the pelvis's markers, each frame
    missing one of the four was a gap of every cluster (HPT placed by all four): on the main
    of 2026-12-24 (5fc840a), 14 of these 56 trials were set aside at ingest, each blamed on a
    cluster."""
    root, _ = folder
    done = CliRunner().invoke(app, ["reconstruct", str(root / "synth"), "--out",
                                    str(tmp_path / "out")])  # fmt: skip
    assert done.exit_code == 0, done.output
    quarantine = pd.read_csv(tmp_path / "out" / "tables" / "quarantine.csv")
    assert not len(quarantine), quarantine.reason.tolist()


def test_init_then_run_with_no_edit(folder: tuple[Path, bool], tmp_path: Path) -> None:
    """init recognises the preset, the pelvis (or its absence) and the lab's frame; run then
    needs no edit: every trial reconstructed and modelled, the arm's and torso's angles within
    2.5 degrees RMS of the truth (the issue's bound)."""
    root, pelvis = folder
    runner = CliRunner()
    made = runner.invoke(app, ["init", str(root / "raw"), "--out", str(tmp_path / "ds")])
    assert made.exit_code == 0, made.output
    doc = tomllib.loads((tmp_path / "ds" / "dataset.toml").read_text())
    text = (tmp_path / "ds" / "dataset.toml").read_text()
    assert doc["markers"]["preset"] == "plug-in-gait"
    if pelvis:
        assert "pelvis" not in doc["markers"]  # the preset's four
        assert "HPT from the pelvis markers (Harrington)" in text
    else:
        assert doc["markers"]["pelvis"] == []
        assert "the point the torso cluster turns about in the reaches" in text
    rotation = np.array(doc["transmitter"]["rotation"])  # p_L = R p_lab + t
    true = _lab_rotation().T
    angle = np.degrees(np.arccos(np.clip((np.trace(rotation @ true.T) - 1) / 2, -1, 1)))
    # From the reaches onto targets.csv's targets: measured 0.05 degrees. The heads' markers
    # gave 1.2 (the first subject's), 2.0 as the two subjects' mean; each degree turns the
    # shoulder's abduction by about one degree RMS (0.9 at the truth's heading, 2.6 at 2.0).
    assert angle < 0.5, angle
    assert "# forward: from the reaches: the turn about up that carries RFIN's" in text
    trials = pd.read_csv(tmp_path / "ds" / "trials.csv")
    assert "posture" not in trials  # the zero posture: the elbow straight in the static trial
    checked = runner.invoke(app, ["check", str(tmp_path / "ds")])
    assert checked.exit_code == 0, checked.output
    _runs_every_trial(runner, tmp_path / "ds", tmp_path / "out")
    angles = pd.read_parquet(tmp_path / "out" / "data" / "joint_angles.parquet")
    truth = pd.read_parquet(root / "synth" / "truth" / "joint_angles.parquet")
    both = angles.merge(truth, on=["subject_id", "trial_id", "time_s"], suffixes=("", "_true"))
    assert both.groupby(["subject_id", "trial_id"]).ngroups == 56
    for joint in DETERMINED:
        rms = np.degrees(np.sqrt(np.mean((both[joint] - both[f"{joint}_true"]) ** 2)))
        assert rms < 2.5, (joint, rms)


def test_a_high_seat_is_not_taken_for_standing(folder: tuple[Path, bool], tmp_path: Path) -> None:
    """On a seat 62 cm high (or a tall subject on a chair) a seated head is as high as a short
    subject's standing (1.3-2.1 m above the floor); the pelvis markers, below 0.75 m, say
    seated: the stature is left to the user (on the main of 2026-12-24, 5fc840a, it was
    guessed from the head, standing: 130 and 132 cm). Without pelvis markers the head's height
    is all there is: the guess is made, and said to be one (docs/init.md)."""
    root, pelvis = folder
    _in_lab_frame(root / "synth", tmp_path / "raw", seat_height=0.62)
    made = CliRunner().invoke(app, ["init", str(tmp_path / "raw"), "--out", str(tmp_path / "ds")])
    assert made.exit_code == 0, made.output
    subjects = pd.read_csv(tmp_path / "ds" / "subjects.csv")
    said = " ".join(made.output.split())
    if pelvis:
        assert (subjects["stature_cm"] == 170.0).all(), subjects
        assert "stature_cm is a placeholder" in said
    else:
        assert subjects["stature_cm"].between(125.0, 140.0).all(), subjects
        assert "from the head markers' height while standing (a guess)" in said


def test_the_same_folder_as_opensim_trc_files_runs_with_no_edit(folder: tuple[Path, bool],
                                                                tmp_path: Path) -> None:
    """The same recordings as TRC files in OpenSim's convention (y up, millimetres): init
    finds the preset and the vertical, and no trial is set aside (up to the models' errors:
    the statistics and the report after them do not read the files)."""
    import ezc3d

    from mocapik.export import trc_text

    root, _ = folder
    for path in sorted((root / "raw").rglob("*.c3d")):
        c3d = ezc3d.c3d(str(path))
        labels = tuple(c3d["parameters"]["POINT"]["LABELS"]["value"])
        rate = float(c3d["parameters"]["POINT"]["RATE"]["value"][0])
        xyz = np.transpose(c3d["data"]["points"][:3], (2, 1, 0))
        y_up_mm = 1000.0 * np.stack([xyz[..., 0], xyz[..., 2], -xyz[..., 1]], axis=-1)
        text = trc_text(path.stem, np.arange(len(xyz)) / rate, y_up_mm, rate, labels=labels)
        out = tmp_path / "raw" / path.relative_to(root / "raw").with_suffix(".trc")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text.replace("\tm\t", "\tmm\t", 1))
    targets = pd.read_csv(root / "raw" / "targets.csv")
    targets["file"] = targets["file"].str.replace(".c3d", ".trc", regex=False)
    targets.to_csv(tmp_path / "raw" / "targets.csv", index=False)
    runner = CliRunner()
    made = runner.invoke(app, ["init", str(tmp_path / "raw"), "--out", str(tmp_path / "ds")])
    assert made.exit_code == 0, made.output
    doc = tomllib.loads((tmp_path / "ds" / "dataset.toml").read_text())
    assert doc["markers"]["preset"] == "plug-in-gait"
    assert np.allclose(np.array(doc["transmitter"]["rotation"])[2], [0.0, 1.0, 0.0], atol=0.02)
    _runs_every_trial(runner, tmp_path / "ds", tmp_path / "out", command="simulate")


def test_a_t_pose_static_is_said_to_be_held(tmp_path: Path) -> None:
    """A T-pose static (the straight arm abducted 90 degrees): the elbow's bend does not show
    it, the upper arm's angle from hanging does. init had left its posture empty, and the run
    took it for the zero posture."""
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=5, format="c3d-markers",
                                        marker_set="plug-in-gait", geometry="departing",
                                        static=True, static_posture="t-pose")),
                  tmp_path / "synth")  # fmt: skip
    _in_lab_frame(tmp_path / "synth", tmp_path / "raw")
    made = CliRunner().invoke(app, ["init", str(tmp_path / "raw"), "--out",
                                    str(tmp_path / "ds")])  # fmt: skip
    assert made.exit_code == 0, made.output
    said = " ".join(made.output.split())
    assert re.search(r"the static trial holds the upper arm (8\d|9\d) degrees from hanging: "
                     r"posture = held in trials.csv", said), said
    trials = pd.read_csv(tmp_path / "ds" / "trials.csv", dtype=str, keep_default_na=False)
    assert set(trials.loc[trials["kind"] == "static", "posture"]) == {"held"}


def test_a_static_held_seated_is_said_to_be_held(tmp_path: Path) -> None:
    """A static trial held seated (elbow at 75 degrees): init writes posture = held for it,
    with the elbow's bend measured in its note, and the run calibrates it as held. Measured on
    2 such subjects with skin motion and occlusions (seed 5): taken for the zero posture, as
    init left it on the main of 2026-12-24 (5fc840a), the upper arm came out 3.9, 4.2 and 7.6
    degrees RMS off the truth in flexion, abduction and axial rotation (each subject's offset
    removed); held, 1.0, 2.2 and 2.3."""
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=5, format="c3d-markers",
                                        marker_set="plug-in-gait", geometry="departing",
                                        static=True, static_posture="seated")),
                  tmp_path / "synth")  # fmt: skip
    _in_lab_frame(tmp_path / "synth", tmp_path / "raw")
    runner = CliRunner()
    made = runner.invoke(app, ["init", str(tmp_path / "raw"), "--out", str(tmp_path / "ds")])
    assert made.exit_code == 0, made.output
    said = " ".join(made.output.split())
    assert "the static trial holds the elbow bent" in said and "posture = held" in said
    trials = pd.read_csv(tmp_path / "ds" / "trials.csv", dtype=str, keep_default_na=False)
    assert set(trials.loc[trials["kind"] == "static", "posture"]) == {"held"}
    assert set(trials.loc[trials["kind"] == "reach", "posture"]) == {""}
    done = runner.invoke(app, ["reconstruct", str(tmp_path / "ds"), "--out", str(tmp_path / "o")])
    assert done.exit_code == 0, done.output
    calibration = pd.read_csv(tmp_path / "o" / "tables" / "calibration.csv")
    assert calibration["static_posture"].str.startswith("held").all()


def _hide(root: Path, trial: str, names: list[str], frames: list[int] | range) -> None:
    """Markers ``names`` of subject S01's ``trial`` made unseen (NaN) in ``frames``, in place."""
    import ezc3d

    path = root / "raw" / "S01" / f"{trial}.c3d"
    c3d = ezc3d.c3d(str(path))
    labels = list(c3d["parameters"]["POINT"]["LABELS"]["value"])
    points = c3d["data"]["points"]
    points[:3, [labels.index(n) for n in names], np.array(frames)[:, None]] = np.nan
    c3d["data"]["points"] = points
    c3d.write(str(path))


def test_frames_without_the_pelvis_are_bridged_not_a_gap_of_every_cluster(tmp_path: Path) -> None:
    """A frame seeing fewer than 3 of the pelvis's markers placed HPT nowhere: a gap in every
    cluster, which beside a cluster's own short gaps made one too long to fill (on the main of
    2026-12-25, 9db8dbf: this T004 set aside, "the hand cluster: fewer than 3 of its markers
    seen, or the pelvis"). Stretches up to 0.2 s are interpolated and noted, and the trial's
    angles stay with the truth; a longer stretch is still a gap, named."""

    from mocapik.ingest.load import ingest
    from mocapik.ingest.problems import quarantine_frame
    from mocapik.reconstruct.solve import joint_angle_frame, reconstruct

    root = tmp_path / "pig"
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=5, format="c3d-markers",
                                        marker_set="plug-in-gait", static=True)), root)  # fmt: skip

    _hide(root, "T004", ["LASI", "RASI"], list(range(60, 63)))  # 0.03 s without the pelvis
    hand = [*range(56, 60), *range(63, 67)]  # the hand's own gaps, beside the pelvis's
    _hide(root, "T004", ["RFIN", "RWRB", "RWRA"], hand)
    _hide(root, "T006", ["LASI", "RASI"], list(range(60, 90)))  # 0.3 s: longer than a bridge
    res = ingest(root)
    q = quarantine_frame(res.problems)
    assert "T004" not in set(q.trial_id), q.reason.tolist()
    said = " | ".join(q[q.trial_id == "T006"].reason)
    assert "has no records for 0.3" in said and "or the pelvis: fewer than 3 of LASI" in said
    kept = next(t for t in res.trials if t.trial_id == "T004")
    assert [n.number for n in kept.poses.notes if getattr(n, "kind", "") == "pelvis_bridged"] == [3]
    rec = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds)
    angles = joint_angle_frame(res.trials, rec)
    truth = pd.read_parquet(root / "truth" / "joint_angles.parquet")
    both = angles[angles.trial_id == "T004"].merge(truth, on=["subject_id", "trial_id", "time_s"],
                                                   suffixes=("", "_true"))  # fmt: skip
    assert len(both) > 100
    for joint in DETERMINED:
        rms = np.degrees(np.sqrt(np.mean((both[joint] - both[f"{joint}_true"]) ** 2)))
        assert rms < 2.5, (joint, rms)


def test_a_hand_seen_by_one_or_two_markers_is_placed_by_them_not_a_gap(tmp_path: Path) -> None:
    """RFIN hidden for 0.3 s (the hand's three markers down to two, as a grasp hides it), or
    RFIN and RWRB, was a gap of the hand, and the trial set aside (on the main of 2026-12-25,
    9db8dbf). Now those frames are placed by the markers seen, the rest of the pose
    interpolated: the trials are kept, noted, and their angles stay with the truth. With no
    marker of the hand seen it is still a gap, named."""

    from mocapik.ingest.load import ingest
    from mocapik.ingest.problems import quarantine_frame
    from mocapik.reconstruct.solve import joint_angle_frame, reconstruct

    root = tmp_path / "pig"
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=5, format="c3d-markers",
                                        marker_set="plug-in-gait", static=True)), root)  # fmt: skip

    _hide(root, "T004", ["RFIN"], range(50, 80))  # 0.3 s from 0.5 s, mid-reach
    _hide(root, "T005", ["RFIN", "RWRB"], range(50, 80))  # one marker left
    _hide(root, "T006", ["RFIN", "RWRB", "RWRA"], range(50, 80))  # none: no pose
    res = ingest(root)
    q = quarantine_frame(res.problems)
    assert not {"T004", "T005"} & set(q.trial_id), q.reason.tolist()
    said = " | ".join(q[q.trial_id == "T006"].reason)
    assert "bird 5 (hand) has no records for 0.3" in said, said
    for trial in ("T004", "T005"):
        kept = next(t for t in res.trials if t.trial_id == trial)
        assert [n.number for n in kept.poses.notes if getattr(n, "kind", "") == "partial_fits"
                and n.sensor == 5] == [30], trial  # the hand's  # fmt: skip
    rec = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds)
    angles = joint_angle_frame(res.trials, rec)
    truth = pd.read_parquet(root / "truth" / "joint_angles.parquet")
    both = angles[angles.trial_id.isin(["T004", "T005"])].merge(
        truth, on=["subject_id", "trial_id", "time_s"], suffixes=("", "_true"))  # fmt: skip
    hidden = both[(both.time_s >= 0.5) & (both.time_s < 0.8)]
    assert len(hidden) >= 50
    for joint in DETERMINED:
        rms = np.degrees(np.sqrt(np.mean((hidden[joint] - hidden[f"{joint}_true"]) ** 2)))
        assert rms < 2.5, (joint, rms)


def test_plug_in_gait_with_15_percent_of_marker_samples_hidden_loses_no_trial(
        tmp_path: Path) -> None:  # fmt: skip
    """Real files miss 20-40 % of their samples; at 15 % missing at random, a 3-marker cluster
    sees only 2 in 1 frame of 3 or so, and on the main of 2026-12-25 (9db8dbf) most trials of
    this folder were set aside for gaps of a cluster. The two-marker fits and the pelvis's
    bridges keep every trial, with the angles within the bound of 5 % occlusions."""
    from mocapik.ingest.load import ingest
    from mocapik.ingest.problems import quarantine_frame
    from mocapik.reconstruct.solve import joint_angle_frame, reconstruct

    root = tmp_path / "pig"
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=5, format="c3d-markers",
                                        marker_set="plug-in-gait", skin_motion_m_per_rad=0.002,
                                        occlusion=0.15, geometry="departing",
                                        static=True)), root)  # fmt: skip
    res = ingest(root)
    q = quarantine_frame(res.problems)
    assert not len(q), q.reason.tolist()
    rec = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds)
    both = joint_angle_frame(res.trials, rec).merge(
        pd.read_parquet(root / "truth" / "joint_angles.parquet"),
        on=["subject_id", "trial_id", "time_s"], suffixes=("", "_true"))  # fmt: skip
    for joint in DETERMINED:
        rms = np.degrees(np.sqrt(np.mean((both[joint] - both[f"{joint}_true"]) ** 2)))
        assert rms < 2.5, (joint, rms)


def test_occlusions_in_runs_are_named_gaps_and_statics_still_calibrate(tmp_path: Path) -> None:
    """`synth --occlusion 0.05 --occlusion-run 0.2`: each marker hidden in runs of 0.2 s on
    average, 5 % of its samples, static trials included (an arm crossing a camera's view). No
    trial is lost to an unexpected problem, and each set aside names its sensor and times;
    S01's static trial, whose upper arm is unseen for 0.69 s, still calibrates S01 from the
    rest of it (it had been set aside for the stature template), and the fit stays close.
    Measured: 15 of 56 trials set aside, median residual 0.83 mm."""
    import ezc3d

    root, out = tmp_path / "pig", tmp_path / "out"
    done = CliRunner().invoke(app, ["synth", str(root), "--subjects", "2", "--repetitions", "1",
                                    "--format", "c3d-markers", "--marker-set", "plug-in-gait",
                                    "--occlusion", "0.05", "--occlusion-run", "0.2", "--seed",
                                    "6", "--quiet"])  # fmt: skip
    assert done.exit_code == 0, done.output
    seen = np.concatenate([np.isfinite(ezc3d.c3d(str(f))["data"]["points"][0]).ravel()
                           for f in sorted((root / "raw" / "S01").glob("T00*.c3d"))])  # fmt: skip
    assert 0.03 < 1.0 - seen.mean() < 0.07  # the option does what it says
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[1], seen.astype(int), [1]]))))[::2]
    assert 10 <= np.mean(runs) <= 30  # frames at 100 Hz: runs, not single samples
    done = CliRunner().invoke(app, ["reconstruct", str(root), "--out", str(out), "--quiet"])
    assert done.exit_code == 0, done.output
    q = pd.read_csv(out / "tables" / "quarantine.csv")
    assert len(q) <= 20
    named = r"bird \d \(\w+\) has no records for [\d.]+ s from t = [\d.]+ s"
    for reason in q.reason:
        assert re.search(named, reason), reason
    calibration = pd.read_csv(out / "tables" / "calibration.csv")
    assert set(calibration.source) == {"static"} and set(calibration.subject_id) == {"S01", "S02"}
    notes = pd.read_csv(out / "tables" / "trial_notes.csv")
    said = " ".join(notes.loc[notes.trial_id == "static", "note"])
    assert re.search(r"static trial: bird 3 \(upper_arm\) has no records for 0\.69\d s .*"
                     r"without it calibrates the subject", said), said  # fmt: skip
    angles = pd.read_parquet(out / "data" / "joint_angles.parquet")
    assert angles.residual_rms_mm.median() < 1.5
