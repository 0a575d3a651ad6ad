"""Static trials and gaps as labs record them (issue 31, items 1-3 and 8).

Each test here failed on the main of 2026-12-23 (8a3d6c1).
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from mocapik.ingest.load import ingest
from mocapik.ingest.problems import quarantine_frame
from mocapik.joints import LANDMARKS
from mocapik.synth import SynthOptions, generate, write_dataset
from tests.conftest import quarantine_checked, truth_errors


@pytest.fixture(scope="module")
def with_static(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """2 departing subjects with a static trial each, tracker noise, Flock-of-Birds files."""
    out = tmp_path_factory.mktemp("static") / "fob"
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, geometry="departing",
                                        static=True, seed=6)), out)  # fmt: skip
    return out


@pytest.fixture(scope="module")
def occluded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Optical clusters of 4 markers with 5 % of the marker samples missing at random."""
    out = tmp_path_factory.mktemp("occluded") / "c3d"
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, geometry="departing",
                                        static=True, format="c3d-markers", occlusion=0.05,
                                        length_unit="m", seed=3)), out)  # fmt: skip
    return out


def _copy(root: Path, tmp_path: Path) -> Path:
    out = tmp_path / root.name
    shutil.copytree(root, out)
    return out


def _c3d_and_labels(path: Path) -> tuple[Any, list[str]]:
    """A C3D file read for editing (ezc3d), and its POINT labels."""
    import ezc3d

    c3d = ezc3d.c3d(str(path))
    return c3d, list(c3d["parameters"]["POINT"]["LABELS"]["value"])


def test_random_occlusions_lose_no_trial(occluded: Path) -> None:
    import ezc3d

    first = sorted((occluded / "raw" / "S01").glob("T*.c3d"))[0]
    points = ezc3d.c3d(str(first))["data"]["points"]
    assert 0.03 < np.isnan(points[0]).mean() < 0.07  # the option does what it says
    res = ingest(occluded)
    q = quarantine_frame(res.problems)
    assert not q.reason.str.contains("unexpected problem").any(), q.reason.tolist()
    assert len(res.trials) == 56, q.reason.tolist()


def test_a_gap_no_filling_can_bridge_names_its_cluster_and_times(
    occluded: Path, tmp_path: Path
) -> None:

    root = _copy(occluded, tmp_path)
    path = root / "raw" / "S01" / "T003.c3d"
    c3d, labels = _c3d_and_labels(path)
    hand = [labels.index(f"HAND{k}") for k in (1, 2, 3, 4)]  # none left: no pose
    points = c3d["data"]["points"]
    points[:3, hand, 40:60] = np.nan  # 0.2 s at 100 Hz, from 0.4 s
    c3d["data"]["points"] = points
    c3d.write(str(path))
    q = quarantine_checked(root)
    said = " | ".join(q[(q.subject_id == "S01") & (q.trial_id == "T003")].reason)
    assert "bird 5 (hand) has no records for 0.2" in said, said
    assert "(the hand cluster: none of its markers seen, or fewer than 3 for over 0.5 s)" in said
    assert "from t = 0.3" in said


@pytest.mark.parametrize("kind", ["flock-of-birds", "ndi", "trakstar"])
def test_a_static_trial_with_its_sensors_square_is_used(tmp_path: Path, kind: str) -> None:
    """Written and read in each tracker's own log: the writer had refused to write the
    static of ndi and trakstar logs (its angles read back as radians)."""
    root = tmp_path / "square"
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, geometry="departing",
                                        static=True, square_sensors=True, seed=6,
                                        format=kind)), root)  # fmt: skip
    if kind == "flock-of-birds":
        raw = pd.read_csv(root / "raw" / "S01" / "static.csv")
        assert raw[["azimuth", "elevation", "roll"]].abs().to_numpy().max() < 3.0  # like rad
    res = ingest(root)
    q = quarantine_frame(res.problems)
    assert not q.reason.tolist()
    assert set(res.calibration.source) == {"static"}


def test_a_static_trial_is_judged_on_its_held_stretch_only(with_static: Path,
                                                           tmp_path: Path) -> None:  # fmt: skip
    root = _copy(with_static, tmp_path)
    path = root / "raw" / "S01" / "static.csv"
    raw = pd.read_csv(path)
    end = float(raw.time_s.max())
    # Bird 5 lost for its last 0.3 s: far past the stretch trials.csv says is held.
    raw[~((raw.bird == 5) & (raw.time_s > end - 0.3))].to_csv(path, index=False)
    trials = pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)
    static = (trials.subject_id == "S01") & (trials.kind == "static")
    trials["onset_s"], trials["offset_s"] = "", ""
    trials.loc[static, ["onset_s", "offset_s"]] = ["0.2", f"{end - 0.8:.2f}"]
    trials.to_csv(root / "trials.csv", index=False)
    res = ingest(root)
    q = quarantine_frame(res.problems)
    assert not q[q.file == "raw/S01/static.csv"].reason.tolist()
    cal = res.calibration
    assert set(cal[cal.subject_id == "S01"].source) == {"static"}


def test_an_arm_only_optical_recording_runs_the_manual_model_alone(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from mocapik.cli.main import app
    from mocapik.ingest.markers import PLUG_IN_GAIT, marker_spec

    # The Plug-in Gait preset without its head markers.
    spec = marker_spec({"clusters": {"head": []}})
    assert "head" not in spec.clusters and not {"HNJ", "EYE", "TRL", "TRR"} & set(spec.landmarks)
    assert set(spec.clusters) == set(PLUG_IN_GAIT.clusters) - {"head"}
    # A [markers] table of torso, upper_arm, forearm and hand clusters, no head marker at all.
    root = tmp_path / "arm"
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, geometry="departing",
                                        static=True, format="c3d-markers", length_unit="m",
                                        seed=5)), root)  # fmt: skip
    toml = (root / "dataset.toml").read_text()
    for line in ('head = ["HEAD1", "HEAD2", "HEAD3", "HEAD4"]\n', 'EYE = "EYE"\n',
                 'HNJ = "HNJ"\n', 'TRL = "TRL"\n', 'TRR = "TRR"\n'):  # fmt: skip
        assert line in toml
        toml = toml.replace(line, "")
    (root / "dataset.toml").write_text(toml)
    res = ingest(root)
    assert len(res.trials) == 56, quarantine_frame(res.problems).reason.tolist()
    assert not res.dataset.spec.head_observed
    head = [LANDMARKS.index(n) for n in ("HNJ", "EYE", "TRL", "TRR")]
    assert np.isnan(res.trials[0].landmarks_m[:, head]).all()
    out = tmp_path / "out"
    done = CliRunner().invoke(app, ["run", str(root), "--out", str(out), "--quiet"])
    assert done.exit_code == 0, done.output
    table2 = pd.read_csv(out / "tables" / "table2_rms.csv")
    assert table2.note.str.contains("no head sensor: the manual model alone").all()
    manual = table2.joint.str.match(r"q\d$|qm")  # the trunk and the arm: the manual model's
    assert table2[manual].noncoordinated_mean_deg.notna().all() and manual.sum() == 9
    assert table2[~manual].noncoordinated_mean_deg.isna().all()  # the head is not tracked


def test_a_cluster_marker_the_static_trial_never_sees_is_left_out_not_the_subject(
    occluded: Path, tmp_path: Path
) -> None:
    """A marker fallen off (or hidden) for the whole static trial, on two clusters that keep 3
    seen: each cluster is placed and fitted with the other 3, every trial kept and noted, as
    accurate as with all 4. On old main the subject was set aside ("seen in fewer than 10
    frames of the static trial")."""

    root = _copy(occluded, tmp_path)
    path = root / "raw" / "S01" / "static.c3d"
    c3d, labels = _c3d_and_labels(path)
    points = c3d["data"]["points"]
    for marker in ("HEAD1", "UPPER_ARM2"):
        points[:3, labels.index(marker)] = np.nan
    c3d["data"]["points"] = points
    del c3d["data"]["meta_points"]
    c3d.write(str(path))
    assert quarantine_checked(root).empty
    rms, head, ing, _ = truth_errors(root)
    assert [t.subject_id for t in ing.trials].count("S01") == 28
    notes = [n for t in ing.trials if t.subject_id == "S01" for n in map(str, t.poses.notes)]
    assert sum("head cluster: fitted without HEAD1, which the static trial does not see" in n
               for n in notes) == 28  # fmt: skip
    assert sum("upper_arm cluster: fitted without UPPER_ARM2" in n for n in notes) == 28
    # Measured: every joint within 0.07 degree of the dataset with all 4 seen; head 0.42 both.
    rms_all, head_all, _, _ = truth_errors(occluded)
    assert all(rms[j] <= rms_all[j] + 0.2 for j in rms), (rms, rms_all)
    assert head <= head_all + 0.1


@pytest.mark.parametrize("slip", ["swap", "loose"])
def test_a_cluster_that_loses_its_shape_in_a_trial_is_named(occluded: Path, tmp_path: Path,
                                                            slip: str) -> None:  # fmt: skip
    """Two of a cluster's labels swapped in one file (or a marker moved 10 cm off its plate): old
    main fitted the cluster anyway, and the trial was set aside as "the fingertip ends 0.25 m
    from the listed target ...: its coordinates in trials.csv are wrong"."""

    root = _copy(occluded, tmp_path)
    path = root / "raw" / "S01" / "T005.c3d"
    c3d, labels = _c3d_and_labels(path)
    one, three = labels.index("HAND1"), labels.index("HAND3")
    if slip == "swap":
        labels[one], labels[three] = labels[three], labels[one]
        c3d["parameters"]["POINT"]["LABELS"]["value"] = labels
    else:
        points = c3d["data"]["points"]
        points[:3, one] += np.array([[0.10], [-0.08], [0.06]])  # m: hanging off the plate
        c3d["data"]["points"] = points
    del c3d["data"]["meta_points"]
    c3d.write(str(path))
    q = quarantine_checked(root)
    said = " | ".join(q[(q.subject_id == "S01") & (q.trial_id == "T005")].reason)
    assert "the hand cluster does not keep the shape of the reference posture: its rigid fit " \
           "leaves" in said, said
    if slip == "swap":
        assert re.search(r"HAND1 and HAND3 look swapped in this file \(with their labels "
                         r"exchanged it leaves [01]\.\d mm\)", said), said
    else:
        assert said.endswith("a marker mislabelled in this file, or come loose?"), said
    assert len(q[q.subject_id == "S01"]) == 1  # the other trials and the static are kept


def test_a_c3d_whose_unit_is_wrong_is_named_not_taken_for_a_still_hand(
    occluded: Path, tmp_path: Path
) -> None:
    import ezc3d

    root = _copy(occluded, tmp_path)
    path = root / "raw" / "S01" / "T003.c3d"
    c3d = ezc3d.c3d(str(path))
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]  # over positions in metres
    del c3d["data"]["meta_points"]
    c3d.write(str(path))
    q = quarantine_checked(root)
    said = " | ".join(q[(q.subject_id == "S01") & (q.trial_id == "T003")].reason)
    assert re.search(r"the torso cluster does not keep the shape of the reference posture: its "
                     r"rigid fit leaves [\d.]+ mm \(median over the trial; more than 20 mm\): it "
                     r"is 0.001 times its size there, as if this file's lengths were in another "
                     r"unit than the reference posture's file", said), said
    assert "never moves" not in said
    # The whole subject's files so (its static too): the scale itself is named.
    for file in sorted((root / "raw" / "S01").glob("*.c3d")):
        c3d = ezc3d.c3d(str(file))
        c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
        del c3d["data"]["meta_points"]
        c3d.write(str(file))
    q = quarantine_checked(root)
    said = " | ".join(q[(q.subject_id == "S01") & (q.trial_id == "T003")].reason)
    assert "mm from T1 (median over the trial; a seated arm puts it 300-1000 mm away): check " \
           "the file's own length unit (a C3D's POINT:UNITS, a TRC's Units)" in said, said


def _set_point_units(files: list[Path], unit: str) -> None:
    """Each C3D's POINT:UNITS set to ``unit`` ("" for empty), its numbers (metres) unchanged."""
    import ezc3d

    for file in files:
        c3d = ezc3d.c3d(str(file))
        c3d["parameters"]["POINT"]["UNITS"]["value"] = [unit]
        del c3d["data"]["meta_points"]
        c3d.write(str(file))


def test_a_c3d_whose_point_units_are_empty_is_read_in_the_unit_dataset_toml_gives(
    occluded: Path, tmp_path: Path
) -> None:
    """Scripts that write C3D (ezc3d, btk) often leave POINT:UNITS empty over metres; C3D's
    default is mm, so every trial was set aside for its scale, and there was no way to say
    otherwise short of exporting the files again. ``[markers].point_units`` gives the unit of
    such files, and only of them: a declared POINT:UNITS is always the file's."""
    root = _copy(occluded, tmp_path)
    files = sorted((root / "raw").rglob("*.c3d"))
    _set_point_units(files, "")
    q = quarantine_checked(root)
    assert len(q) == len(files) - 2  # every reach (the statics are no trials of their own)
    assert q.reason.str.contains("a C3D whose POINT:UNITS is empty is read in dataset.toml's "
                                 r"\[markers\].point_units, mm unless it says otherwise").all()
    toml = root / "dataset.toml"
    toml.write_text(toml.read_text().replace("[markers]\n", '[markers]\npoint_units = "m"\n', 1))
    before, after = ingest(occluded), ingest(root)
    assert not after.problems
    for a, b in zip(before.trials, after.trials, strict=True):
        np.testing.assert_array_equal(a.landmarks_m, b.landmarks_m)
    _set_point_units([root / "raw" / "S01" / "T003.c3d"], "mm")  # declared: never overridden
    said = " | ".join(str(p) for p in ingest(root).problems)
    assert "T003.c3d" in said and "0.001 times its size there" in said, said
    toml.write_text(toml.read_text().replace('point_units = "m"', 'point_units = "metres"'))
    with pytest.raises(Exception, match=r"\[markers\].point_units 'metres': expected one of"):
        ingest(root)


def test_two_labels_swapped_in_the_static_trial_are_blamed_on_it(
    occluded: Path, tmp_path: Path
) -> None:

    root = _copy(occluded, tmp_path)
    path = root / "raw" / "S01" / "static.c3d"
    c3d, labels = _c3d_and_labels(path)
    one, three = labels.index("HAND1"), labels.index("HAND3")
    labels[one], labels[three] = labels[three], labels[one]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = labels
    del c3d["data"]["meta_points"]
    c3d.write(str(path))
    q = quarantine_checked(root)
    mine = q[q.subject_id == "S01"].reason
    blamed = mine.str.contains("HAND1 and HAND3 look swapped in this file", regex=False) & \
        mine.str.contains("of the subject's 28 reaches exchange them alike: the reference "
                          "posture's file more likely has them swapped", regex=False)  # fmt: skip
    assert blamed.sum() >= 25, mine.tolist()[:2]  # a few may be set aside for a gap first


def _hide_hand(root: Path, trial: str, first_frame: int) -> int:
    """Hide the hand cluster of S01's ``trial`` from ``first_frame`` to the file's end."""
    path = root / "raw" / "S01" / f"{trial}.c3d"
    c3d, labels = _c3d_and_labels(path)
    points = c3d["data"]["points"]
    points[:3, [labels.index(f"HAND{k}") for k in (1, 2, 3, 4)], first_frame:] = np.nan
    c3d["data"]["points"] = points
    c3d.write(str(path))
    return int(points.shape[2])


def test_a_cluster_lost_to_the_files_end_ends_the_trial_and_is_named(occluded: Path,
                                                                     tmp_path: Path) -> None:
    """The hand hidden from mid-reach to the file's end: the trial ends there, and is set
    aside as a reach not seen to its end, naming the hand's loss (the common time base had cut
    it there without a word, and the reach read as a recording stopped early); hidden only
    after the reach ended: the trial kept, ending where the hand's records do, the cut noted
    in repairs.csv (lost_sensor_cut)."""
    root = _copy(occluded, tmp_path)
    whole = ingest(root)
    t003 = next(t for t in whole.trials if (t.subject_id, t.trial_id) == ("S01", "T003"))
    t005 = next(t for t in whole.trials if (t.subject_id, t.trial_id) == ("S01", "T005"))
    mid = round(0.5 * (t003.onset_s + t003.offset_s) * 100)  # 100 Hz, from t = 0
    n_frames = _hide_hand(root, "T003", mid)
    after = round((t005.offset_s + 0.1) * 100)
    assert after + 20 < _hide_hand(root, "T005", after)
    res = ingest(root)
    q = quarantine_frame(res.problems)
    said = " | ".join(q[(q.subject_id == "S01") & (q.trial_id == "T003")].reason)
    gap_s = (n_frames - mid) / 100.0
    assert re.search(rf"bird 5 \(hand\) has no records for {gap_s:.2f}\d s from t = "
                     rf"{(mid - 1) / 100.0:.2f}\d s to the end of the file \(the hand cluster",
                     said), said  # fmt: skip
    assert "the fingertip still moves" in said and "the reach was not seen to its end" in said
    kept = next(t for t in res.trials if (t.subject_id, t.trial_id) == ("S01", "T005"))
    assert kept.poses.time_s[-1] == pytest.approx((after - 1) / 100.0, abs=1e-9)
    assert (kept.onset_s, kept.offset_s) == pytest.approx((t005.onset_s, t005.offset_s),
                                                          abs=0.011)  # fmt: skip
    cut = [n for n in kept.poses.notes if getattr(n, "kind", "") == "lost_sensor_cut"]
    assert len(cut) == 1, kept.poses.notes
    assert f"after t = {(after - 1) / 100.0:.3f} s dropped: bird 5 (hand) has no records" in cut[0]


def test_a_static_trial_with_a_long_gap_calibrates_from_the_rest(occluded: Path,
                                                                tmp_path: Path) -> None:
    """The forearm cluster hidden for 0.6 s in the middle of S01's 2 s static trial: the
    subject is calibrated from the longer stretch without the gap, as from the whole static
    trial (the static trial had been set aside, and the subject given the stature template),
    and trial_notes.csv says which stretch."""
    from typer.testing import CliRunner

    from mocapik.cli.main import app

    root = _copy(occluded, tmp_path)
    before = ingest(root).anthropometry["S01"]
    path = root / "raw" / "S01" / "static.c3d"
    c3d, labels = _c3d_and_labels(path)
    points = c3d["data"]["points"]
    points[:3, [labels.index(f"FOREARM{k}") for k in (1, 2, 3, 4)], 50:110] = np.nan
    c3d["data"]["points"] = points
    c3d.write(str(path))
    out = tmp_path / "out"
    done = CliRunner().invoke(app, ["reconstruct", str(root), "--out", str(out), "--quiet"])
    assert done.exit_code == 0, done.output
    q = pd.read_csv(out / "tables" / "quarantine.csv")
    assert not (q.trial_id == "static").any(), q.reason.tolist()
    calibration = pd.read_csv(out / "tables" / "calibration.csv")
    assert set(calibration.loc[calibration.subject_id == "S01", "source"]) == {"static"}
    notes = pd.read_csv(out / "tables" / "trial_notes.csv")
    said = " ".join(notes.loc[(notes.subject_id == "S01") & (notes.trial_id == "static"), "note"])
    assert re.search(r"static trial: bird 4 \(forearm\) has no records for 0\.6\d0 s from "
                     r"t = 0\.49\d s .*: the 1\.1\d\d-[\d.]+ s without it calibrates the subject",
                     said), said  # fmt: skip
    after = ingest(root).anthropometry["S01"]
    for name in ("upper_arm_m", "forearm_m", "hand_m", "torso_m", "neck_m"):
        assert getattr(after, name) == pytest.approx(getattr(before, name), abs=0.002), name


def test_a_cluster_seen_in_one_frame_of_five_is_said_to_be_unseen_not_a_rate(
        occluded: Path, tmp_path: Path) -> None:  # fmt: skip
    """The hand cluster hidden in 4 of every 5 frames: its records are 5 frames apart on
    median, which in a tracker log would be a rate declared wrong; a marker file's rate is its
    own (checked on reading), so the reason says the cluster is unseen (it had said `check
    [tracker].sampling_hz`)."""
    root = _copy(occluded, tmp_path)
    path = root / "raw" / "S01" / "T003.c3d"
    c3d, labels = _c3d_and_labels(path)
    points = c3d["data"]["points"]
    hidden = np.ones(points.shape[2], dtype=bool)
    hidden[::5] = False
    points[np.ix_([0, 1, 2], [labels.index(f"HAND{k}") for k in (1, 2, 3, 4)],
                  np.flatnonzero(hidden))] = np.nan  # fmt: skip
    c3d["data"]["points"] = points
    c3d.write(str(path))
    q = quarantine_checked(root)
    said = " | ".join(q[(q.subject_id == "S01") & (q.trial_id == "T003")].reason)
    assert re.search(r"bird 5 \(hand\) is seen in only \d+ of the \d+ frames from t = [\d.]+ s "
                     r"to [\d.]+ s \(the hand cluster: none of its markers seen", said), said
    assert "sampling_hz" not in said
