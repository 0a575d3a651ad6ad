"""Ingest: validation, record repair, landmark paths, and every class of bad input (issue 4)."""

from __future__ import annotations

import hashlib
import re
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mocapik.ingest.landmarks import FT
from mocapik.ingest.load import ingest
from mocapik.ingest.problems import IngestError, quarantine_frame
from mocapik.joints import LANDMARKS
from mocapik.linkage import forward_kinematics
from tests.conftest import stop_checked


def _hashes(root: Path) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}  # fmt: skip


def _reasons(result: object) -> pd.DataFrame:
    return quarantine_frame(result.problems)  # type: ignore[attr-defined]


def test_clean_landmark_paths_match_the_truth(tiny_clean: Path) -> None:
    res = ingest(tiny_clean)
    assert len(res.trials) == 56 and not res.problems
    truth = pd.read_parquet(tiny_clean / "truth" / "joint_angles.parquet")
    from mocapik.synth import SynthOptions, generate

    subjects = {
        s.subject_id: s
        for s in generate(SynthOptions(subjects=2, repetitions=1, noise=False, seed=11)).subjects
    }
    worst = 0.0
    for t in res.trials[:6]:
        mine = truth[(truth.subject_id == t.subject_id) & (truth.trial_id == t.trial_id)]
        q = np.stack([np.interp(t.poses.time_s, mine.time_s, mine[c]) for c in mine.columns[3:]], 1)
        pos, _ = forward_kinematics(subjects[t.subject_id].linkage, q)
        inner = slice(5, -5)  # the filter's edges
        worst = max(worst, float(np.abs(pos[inner, 1:] - t.landmarks_m[inner, 1:]).max()))
    # Noise-free records, 6 Hz zero-lag filter and linear resampling of the bird delays.
    assert worst < 1.5e-3


def test_detected_movement_window_brackets_the_truth(tiny_clean: Path) -> None:
    res = ingest(tiny_clean)
    truth = pd.read_csv(tiny_clean / "truth" / "trials.csv").set_index(["subject_id", "trial_id"])
    on = np.array(
        [t.onset_s - truth.loc[(t.subject_id, t.trial_id), "onset_s"] for t in res.trials]
    )
    off = np.array([t.offset_s - truth.loc[(t.subject_id, t.trial_id), "offset_s"]
                    for t in res.trials])  # fmt: skip
    assert np.abs(on).max() < 0.06 and np.abs(off).max() < 0.15
    for t in res.trials:
        speed = np.linalg.norm(np.gradient(t.landmarks_m[:, FT], t.poses.time_s, axis=0), axis=1)
        i = int(np.searchsorted(t.poses.time_s, t.onset_s))
        assert speed[i] <= 0.06 * speed.max()


def test_a_short_reach_is_found_past_the_filters_noisy_ends() -> None:
    """A 3.5 cm reach (peak 0.13 m/s, from 0.4 to 1.0 s) between rests, 1 mm of noise and a
    4 mm jolt in each end sample, through the ingest's low-pass: its ends follow their own
    samples, and moved faster than the reach. Old main took a 0.1 s jolt at an end for the
    movement on 3 of these 8 noise draws (and set such a trial aside as shorter than 10
    samples, on a synthetic clusters dataset, seed 7); measured now: onsets 0.29-0.44 s,
    offsets 0.94-1.05 s."""
    from mocapik.ingest.cleaning import CleaningParams, _low_pass
    from mocapik.ingest.landmarks import movement_window
    from mocapik.ingest.lowpass import filtfilt
    from mocapik.trajectories import minimum_jerk

    p, hz = CleaningParams(), 100.0
    reach = minimum_jerk(np.zeros(3), np.array([0.03, -0.02, -0.02]), 61)
    path = np.concatenate([np.repeat(reach[:1], 40, 0), reach, np.repeat(reach[-1:], 40, 0)])
    time_s = np.arange(len(path)) / hz
    for seed in range(8):
        noisy = path + np.random.default_rng(seed).normal(0, 0.001, path.shape)
        noisy[0, 2] += 0.004
        noisy[-1, 0] -= 0.004
        smooth = filtfilt(_low_pass(p.filter_order, p.cutoff_hz / (hz / 2)), noisy)
        onset, offset = movement_window(time_s, smooth, p.onset_fraction, p.filter_edge_s)
        assert abs(onset - 0.4) < 0.12 and abs(offset - 1.0) < 0.1, (seed, onset, offset)


@pytest.mark.parametrize("pause_s", [0.0, 0.2])
def test_a_reach_and_the_return_home_give_the_reach(pause_s: float) -> None:
    """A 40 cm reach (0.8 s, from 0.3 s), a pause at the target, and the return home in 0.6 s
    (the faster movement), 1 mm of noise, through the ingest's low-pass: the window is the
    reach's, ending at the target. Old main (4afff5c) took the return for the movement (the
    fingertip then 'ended' at home: on synthetic Plug-in Gait files made reach-and-return,
    25-31 of 56 trials set aside as targets missed or out of reach, now none, their models'
    errors as the reach-and-hold files' to 0.01 degree)."""
    from mocapik.ingest.cleaning import CleaningParams, _low_pass
    from mocapik.ingest.landmarks import movement_window
    from mocapik.ingest.lowpass import filtfilt
    from mocapik.trajectories import minimum_jerk

    p, hz = CleaningParams(), 100.0
    target = np.array([0.3, -0.25, 0.08])
    out, back = minimum_jerk(np.zeros(3), target, 81), minimum_jerk(target, np.zeros(3), 61)
    path = np.concatenate([np.zeros((30, 3)), out, np.repeat(out[-1:], round(pause_s * hz), 0),
                           back, np.zeros((40, 3))])  # fmt: skip
    time_s = np.arange(len(path)) / hz
    noisy = path + np.random.default_rng(2).normal(0, 0.001, path.shape)
    smooth = filtfilt(_low_pass(p.filter_order, p.cutoff_hz / (hz / 2)), noisy)
    onset, offset = movement_window(time_s, smooth, p.onset_fraction, p.filter_edge_s)
    assert abs(onset - 0.3) < 0.1, onset
    assert 1.0 <= offset <= 1.1 + pause_s, offset  # the reach ends at 1.1 s
    end = smooth[round(offset * hz)]
    assert np.linalg.norm(end - target) < 0.02, end


def test_a_second_reach_in_the_file_is_noted() -> None:
    """Two reaches in one file (out, home, out again more slowly), no window in trials.csv:
    the faster is used and the other named with its time (it went unsaid before); a reach and
    its return home, or a reach alone, name none."""
    from mocapik.ingest.cleaning import CleaningParams, _low_pass
    from mocapik.ingest.landmarks import movement_window, other_reaches
    from mocapik.ingest.lowpass import filtfilt
    from mocapik.trajectories import minimum_jerk

    p, hz = CleaningParams(), 100.0
    target = np.array([0.3, -0.25, 0.08])
    out, back = minimum_jerk(np.zeros(3), target, 81), minimum_jerk(target, np.zeros(3), 81)
    rest, hold = np.zeros((30, 3)), np.repeat(target[None], 30, 0)
    slower = minimum_jerk(np.zeros(3), target, 111)
    for parts, expect in (((rest, out, hold, back, rest, slower, hold), [3.07]),
                          ((rest, out, hold, back, rest), []), ((rest, out, hold), [])):
        path = np.concatenate(parts)
        time_s = np.arange(len(path)) / hz
        noisy = path + np.random.default_rng(5).normal(0, 0.001, path.shape)
        smooth = filtfilt(_low_pass(p.filter_order, p.cutoff_hz / (hz / 2)), noisy)
        onset, offset = movement_window(time_s, smooth, p.onset_fraction, p.filter_edge_s)
        assert onset < 0.5 and offset < 1.25, (onset, offset)  # the first reach
        found = other_reaches(time_s, smooth, onset, offset)
        assert np.allclose(found, expect, atol=0.05), (found, expect)


def test_a_file_of_two_reaches_says_so_in_trial_notes(tiny_clean: Path, tmp_path: Path) -> None:
    """A Flock-of-Birds file holding its reach, the way home and the reach again: the trial is
    kept, and tables/trial_notes.csv's row names the other reach (it went unsaid before)."""
    root = tmp_path / "ds"
    shutil.copytree(tiny_clean, root)
    reach = pd.read_csv(root / "trials.csv").iloc[0]  # every row of tiny_clean a reach
    raw = pd.read_csv(root / reach["file"])
    end = raw["time_s"].max() + 0.01
    home = raw.iloc[::-1].assign(time_s=lambda f: 2 * end - f["time_s"])
    again = raw.assign(time_s=raw["time_s"] + 2 * end + 0.01)
    pd.concat([raw, home, again]).to_csv(root / reach["file"], index=False, float_format="%.5f")
    res = ingest(root)
    mine = next(t for t in res.trials if (t.subject_id, t.trial_id)
                == (reach["subject_id"], reach["trial_id"]))  # fmt: skip
    said = [n for n in mine.poses.notes if "more reach(es) in the file" in n]
    assert len(said) == 1 and said[0].startswith("1 more reach(es) in the file (peaking at"), said
    assert "give onset_s, offset_s in trials.csv to choose another" in said[0]
    assert sum("more reach(es)" in n for t in res.trials for n in t.poses.notes) == 1


def test_realistic_artifacts_are_repaired_or_set_aside(tiny_realistic: Path) -> None:
    before = _hashes(tiny_realistic)
    res = ingest(tiny_realistic)
    assert _hashes(tiny_realistic) == before  # raw input is never modified
    gen = tomllib.loads((tiny_realistic / "truth" / "generator.toml").read_text())
    arts = [a for a in gen["artifact"] if a["trial_id"] != "*"]
    lost = {(a["subject_id"], a["trial_id"]) for a in arts if a["kind"] == "long_sensor_loss"}
    q = _reasons(res)
    assert set(zip(q.subject_id, q.trial_id, strict=True)) == lost
    assert q["reason"].str.contains("bird 5 .hand. has no records for 0.4").all()
    notes = {(t.subject_id, t.trial_id): " ".join(t.poses.notes) for t in res.trials}
    for a in arts:
        key = (a["subject_id"], a["trial_id"])
        if key in lost:
            continue
        expect = {"hemisphere_flip": "hemisphere flip", "duplicated_row": "duplicated",
                  "out_of_order_row": "earlier in time", "blank_field": "blank",
                  "dropout": "gap(s) filled"}[a["kind"]]  # fmt: skip
        assert expect in notes[key], (a, notes[key])
    # Flipped positions, wrapped azimuths and dropouts leave no jump in any landmark path.
    for t in res.trials:
        step = np.linalg.norm(np.diff(t.landmarks_m, axis=0), axis=-1).max()
        assert step < 0.05, (t.trial_id, step)


def _first_raw(ds: Path) -> tuple[Path, str, str]:
    """The first trial whose raw file has no planned artifact that sets it aside."""
    gen = tomllib.loads((ds / "truth" / "generator.toml").read_text())
    lost = {a["trial_id"] for a in gen["artifact"] if a["kind"] == "long_sensor_loss"}
    trials = pd.read_csv(ds / "trials.csv", dtype=str)
    row = trials[~trials.trial_id.isin(lost)].iloc[0]
    return ds / row.file, row.subject_id, row.trial_id


def _set_aside(ds: Path, trial_id: str) -> str:
    res = ingest(ds)
    q = _reasons(res)
    hit = q[q.trial_id == trial_id]
    assert len(hit) >= 1, q
    assert trial_id not in {
        t.trial_id for t in res.trials if t.subject_id == hit.subject_id.iloc[0]
    }
    assert len(res.trials) >= 40  # the others go on
    return str(hit.reason.iloc[0])


@pytest.mark.parametrize(
    ("mutate", "expect"),
    [
        (lambda text: text.replace("time_s,bird,", "time_s,bird,extra,", 1), "header must be"),
        (lambda text: text.replace(",roll", "", 1), "missing roll"),
        (lambda text: "", "empty"),
        (lambda text: text.split("\n")[0] + "\n", "samples common to all birds|no records"),
        (lambda text: "\n".join(ln for ln in text.split("\n") if ",3," not in ln[:12]) + "\n",
         "bird 3 .upper_arm. has no records"),
        (lambda text: text.replace(",2,", ",7,", 1), "bird number.s. 7"),
    ],
    ids=["extra-column", "missing-column", "empty-file", "header-only", "bird-missing",
         "unknown-bird"],
)  # fmt: skip
def test_bad_raw_file_sets_only_that_trial_aside(copy_of: Path, mutate, expect: str) -> None:  # type: ignore[no-untyped-def]
    path, _, tid = _first_raw(copy_of)
    path.write_text(mutate(path.read_text()))
    reason = _set_aside(copy_of, tid)
    assert path.relative_to(copy_of).as_posix() in reason
    import re

    assert re.search(expect, reason), reason


def test_text_nan_inf_truncation_and_disorder_are_repaired(copy_of: Path) -> None:
    path, sid, tid = _first_raw(copy_of)
    lines = path.read_text().split("\n")
    fields = lines[10].split(",")
    fields[2] = "oops"
    lines[10] = ",".join(fields)
    fields = lines[20].split(",")
    fields[3], fields[4] = "nan", "inf"
    lines[20] = ",".join(fields)
    lines[30], lines[31] = lines[31], lines[30]  # out of order
    text = "\n".join(lines).rstrip("\n")
    text = text[: len(text) - 7]  # a truncated last line, no newline
    path.write_text(text)
    res = ingest(copy_of)
    trial = next(t for t in res.trials if (t.subject_id, t.trial_id) == (sid, tid))
    notes = " ".join(trial.poses.notes)
    assert "text in x (first: line 11, 'oops')" in notes
    assert "blank or non-finite" in notes
    assert np.all(np.isfinite(trial.landmarks_m))


def test_listed_but_absent_and_unlisted_files(copy_of: Path) -> None:
    path, _, tid = _first_raw(copy_of)
    extra = path.parent / "T999.csv"
    shutil.copy(path, extra)
    path.unlink()
    q = _reasons(ingest(copy_of))
    assert q[q.trial_id == tid].reason.str.contains("listed but does not exist").any()
    assert q[q.trial_id == "T999"].reason.str.contains("not listed in trials.csv").any()


def test_a_raw_file_is_listed_by_its_path_or_through_a_link(tmp_path: Path) -> None:
    """A raw file a row names by its own path, through a linked folder or with ``..`` is
    listed, and so is a link no row names that leads to a listed file; any other is noted."""
    from mocapik.ingest.problems import Problem
    from mocapik.ingest.trials_table import unlisted_raw_files

    raw = tmp_path / "raw" / "S01"
    raw.mkdir(parents=True)
    for name in ("T001.csv", "T002.csv", "T003.csv", "T004.c3d"):
        (raw / name).write_text("x")
    (tmp_path / "raw" / "alias").symlink_to("S01")
    (raw / "link.csv").symlink_to("T003.csv")  # no row names it, but it leads to a listed file
    (raw / "T005.trc").write_text("x")  # unlisted
    problems: list[Problem] = []
    unlisted_raw_files(tmp_path, ["raw/S01/T001.csv", "raw/alias/T002.csv",
                                  "raw/S01/../S01/T003.csv", "raw/S01/T004.c3d"], problems)
    noted = sorted(p.file for p in problems)
    assert noted == ["raw/S01/T005.trc"], noted


def test_landmark_missing_for_a_subject_sets_its_trials_aside(copy_of: Path) -> None:
    lm = pd.read_csv(copy_of / "landmarks.csv", dtype=str, keep_default_na=False)
    lm = lm[~((lm.subject_id == "S02") & (lm.landmark == "EJC"))]
    lm.to_csv(copy_of / "landmarks.csv", index=False)
    res = ingest(copy_of)
    assert {t.subject_id for t in res.trials} == {"S01"}
    q = _reasons(res)
    assert q.reason.str.contains("subject S02 has no EJC").any()


def test_landmark_on_the_wrong_bird(copy_of: Path) -> None:
    lm = pd.read_csv(copy_of / "landmarks.csv", dtype=str, keep_default_na=False)
    lm.loc[(lm.subject_id == "S01") & (lm.landmark == "EYE"), "bird"] = "5"
    lm.to_csv(copy_of / "landmarks.csv", index=False)
    q = _reasons(ingest(copy_of))
    assert q.reason.str.contains("EYE is digitised on bird 5 .hand.; expected a bird on head").any()


def test_wrong_length_unit_is_detected(copy_of: Path) -> None:
    toml = (copy_of / "dataset.toml").read_text().replace('length = "in"', 'length = "cm"')
    (copy_of / "dataset.toml").write_text(toml)
    q = _reasons(ingest(copy_of))
    unit = q[~q.reason.str.contains("has no records for 0.4")]
    assert len(unit) == 55  # every trial of both subjects, except the one already lost
    assert unit.reason.str.contains("the positions look like in, not 'cm'").all()


@pytest.mark.parametrize(
    ("edit", "expect"),
    [
        (lambda t: None, "dataset.toml: missing"),
        (lambda t: t.replace('length = "in"', 'length = "furlong"'), "unknown length unit"),
        (lambda t: t.replace("[units]", "[units"), "not valid TOML"),
        (lambda t: t.replace('1 = "torso"', '1 = "pelvis"'), "is not a segment"),
        (lambda t: t.replace("sampling_hz = 100.0", 'sampling_hz = "fast"'), "wrong type"),
    ],
    ids=["no-toml", "unknown-unit", "broken-toml", "unknown-segment", "bad-rate"],
)  # fmt: skip
def test_fatal_dataset_problems_stop_with_the_reason(copy_of: Path, edit, expect: str) -> None:  # type: ignore[no-untyped-def]
    path = copy_of / "dataset.toml"
    new = edit(path.read_text())
    if new is None:
        path.unlink()
    else:
        path.write_text(new)
    assert re.search(expect, stop_checked(copy_of))


def test_duplicate_trial_and_escaping_path(copy_of: Path) -> None:
    trials = pd.read_csv(copy_of / "trials.csv", dtype=str)
    trials.loc[1, "file"] = "../../etc/passwd"
    trials.to_csv(copy_of / "trials.csv", index=False)
    q = _reasons(ingest(copy_of))
    assert q.reason.str.contains("points outside the dataset directory").any()
    dup = pd.concat([trials, trials.iloc[[0]]])
    dup.to_csv(copy_of / "trials.csv", index=False)
    assert re.search("appears more than once", stop_checked(copy_of))


def test_non_utf8_and_text_in_tables(copy_of: Path) -> None:
    path, _, tid = _first_raw(copy_of)
    path.write_bytes(b"\xff\xfe" + path.read_bytes())
    assert "not UTF-8" in _set_aside(copy_of, tid)
    subjects = pd.read_csv(copy_of / "subjects.csv", dtype=str)
    subjects.loc[0, "stature_cm"] = "tall"
    subjects.to_csv(copy_of / "subjects.csv", index=False)
    q = _reasons(ingest(copy_of))
    hit = q[q.file == "subjects.csv"]
    assert hit.reason.str.contains("line 2, column 'stature_cm': expected a finite number, got "
                                   "'tall'").any()  # fmt: skip


def test_landmark_names_are_the_contracts() -> None:
    assert LANDMARKS[0] == "HPT" and len(LANDMARKS) == 11


def test_duplicate_subject_is_fatal(copy_of: Path) -> None:
    subjects = pd.read_csv(copy_of / "subjects.csv", dtype=str)
    pd.concat([subjects, subjects.iloc[[0]]]).to_csv(copy_of / "subjects.csv", index=False)
    assert re.search("subject_id 'S01' appears more than once", stop_checked(copy_of))


def _edit_bird(path: Path, bird: int, column: int, value: str) -> None:
    lines = path.read_text().split("\n")
    for k in range(1, len(lines)):
        f = lines[k].split(",")
        if len(f) == 8 and f[1] == str(bird):
            f[column] = value
            lines[k] = ",".join(f)
    path.write_text("\n".join(lines))


def test_all_nan_channel(copy_of: Path) -> None:
    path, _, tid = _first_raw(copy_of)
    _edit_bird(path, 4, 2, "nan")
    assert "bird 4 (forearm) has no records" in _set_aside(copy_of, tid)


def test_constant_channel_is_a_dead_sensor(copy_of: Path) -> None:
    path, _, tid = _first_raw(copy_of)
    lines = path.read_text().split("\n")
    first = {}
    for k in range(1, len(lines)):
        f = lines[k].split(",")
        if len(f) == 8 and f[1] == "2":
            first.setdefault("v", f[2:5])
            f[2:5] = first["v"]
            lines[k] = ",".join(f)
    path.write_text("\n".join(lines))
    assert "position is constant over the trial (a dead sensor)" in _set_aside(copy_of, tid)


def test_trial_shorter_than_the_filter_needs(copy_of: Path) -> None:
    path, _, tid = _first_raw(copy_of)
    lines = path.read_text().split("\n")
    path.write_text("\n".join(lines[:1 + 5 * 12]) + "\n")
    assert "the filter needs at least 30" in _set_aside(copy_of, tid)


def test_huge_raw_file_is_refused_without_reading_it(copy_of: Path) -> None:
    path, _, tid = _first_raw(copy_of)
    with path.open("r+b") as fh:
        fh.truncate(200 * 2**20)  # sparse: 200 MiB on paper, nothing on disk
    assert "200 MiB is larger than the 64 MiB a trial file may have" in _set_aside(copy_of, tid)


def test_target_out_of_reach_or_wrong_is_set_aside(copy_of: Path) -> None:
    trials = pd.read_csv(copy_of / "trials.csv", dtype=str)
    _, _, tid = _first_raw(copy_of)
    row = trials.index[trials.trial_id == tid][0]
    # Nearer along its own azimuth (that label check is in test_bad_input), where the arm can
    # get: the message says what was measured, and does not blame the reach.
    z = float(trials.loc[row, "target_z"])
    for axis in ("target_x", "target_y"):
        trials.loc[row, axis] = str(0.6 * float(trials.loc[row, axis]))
    trials.to_csv(copy_of / "trials.csv", index=False)
    said = _set_aside(copy_of, tid)
    assert "the fingertip ends at (" in said and "from the listed target at (" in said, said
    assert "the target is within reach (" in said and "its coordinates in trials.csv are wrong" \
        in said, said
    assert "out of the subject's reach" not in said
    # And 60 inches (1.5 m) higher: beyond any arm.
    trials.loc[row, "target_z"] = str(z + 60.0)
    trials.to_csv(copy_of / "trials.csv", index=False)
    said = _set_aside(copy_of, tid)
    assert "the target is out of the subject's reach, " in said and "where the arm reaches " \
        in said, said


def test_a_recording_ending_mid_reach_says_so(copy_of: Path) -> None:
    """A log cut halfway through the reach (its last line cut too, which is dropped and noted)
    leaves the fingertip short of the target while still moving: the reason says so, not that
    the target's coordinates are wrong."""
    path, _, tid = _first_raw(copy_of)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2 + 7])
    said = _set_aside(copy_of, tid)
    assert re.search(r"the recording ends at t = [\d.]+ s while the fingertip still moves at "
                     r"\d+ cm/s: the file is cut short", said), said
    assert "coordinates in trials.csv are wrong" not in said
    assert "out of the subject's reach" not in said  # the reach was not seen to its end


@pytest.mark.parametrize("sep", [";", "\t"])
def test_a_log_separated_otherwise_names_its_separator(copy_of: Path, sep: str) -> None:
    """A spreadsheet's export with ';' (and decimal commas) or tabs between the fields."""
    path, _, tid = _first_raw(copy_of)
    text = path.read_text()
    path.write_text(text.replace(",", sep).replace(".", "," if sep == ";" else "."))
    said = _set_aside(copy_of, tid)
    assert f"its fields are separated by {sep!r}, not commas" in said, said


def test_a_table_separated_by_semicolons_says_so_and_trailing_empty_rows_are_none(
        copy_of: Path) -> None:  # fmt: skip
    """A spreadsheet's export: ';' between the fields stops the run naming the separator;
    trailing ',,,,' rows (no field filled) are no rows at all."""
    table = copy_of / "trials.csv"
    text = table.read_text()
    empty = "," * text.split("\n", 1)[0].count(",")
    table.write_text(text + f"{empty}\n{empty}\n")
    ingest(copy_of)  # no problem from the empty rows: ingest would raise for a fatal one
    table.write_text(text.replace(",", ";"))
    said = stop_checked(copy_of)
    assert "trials.csv" in said and "its fields are separated by ';', not commas" in said, said
    assert "tracker-table" not in said  # that way out is for logs


def test_targets_in_another_unit_are_named_by_the_scale_every_miss_shares(copy_of: Path,
                                                                          ) -> None:  # fmt: skip
    """Targets measured in cm while [units].length says inches: each of S01's reaches alone
    reads as out of reach; all of them lie 2.54 times as far from HPT as the fingertips end."""
    unit = tomllib.loads((copy_of / "dataset.toml").read_text())["units"]["length"]
    assert unit == "in"
    trials = pd.read_csv(copy_of / "trials.csv", dtype=str, keep_default_na=False)
    mine = (trials.subject_id == "S01") & trials.target_x.ne("")
    for axis in ("target_x", "target_y", "target_z"):
        trials.loc[mine, axis] = [repr(2.54 * float(v)) for v in trials.loc[mine, axis]]
    trials.to_csv(copy_of / "trials.csv", index=False)
    q = _reasons(ingest(copy_of))
    said = q[(q.subject_id == "S01") & q.reason.str.contains("fingertip ends")].reason
    assert len(said) >= 20
    assert said.str.contains(r"lies 2\.5\d times as far from HPT as the fingertip ends: are "
                             r"trials\.csv's targets in cm, not \[units\]\.length 'in'\?").all()
    q2 = q[q.subject_id == "S02"]
    assert not q2.reason.str.contains("targets in cm").any()


def test_a_unit_slip_needs_a_shared_scale_that_a_unit_explains() -> None:
    from mocapik.ingest.target_units import unit_slip

    assert unit_slip([2.5, 2.6, 2.54, 2.4], "in") == "cm"
    assert unit_slip([0.1, 0.098, 0.103], "mm") == "cm"  # written in cm, read as mm
    assert unit_slip([1.3, 1.25, 1.4], "in") is None  # reached elsewhere: no unit's scale
    assert unit_slip([2.5, 1.1, 2.6], "in") is None  # no shared scale
    assert unit_slip([2.5, 2.6], "in") is None  # too few misses to tell


def test_missing_table_column_is_fatal(copy_of: Path) -> None:
    trials = pd.read_csv(copy_of / "trials.csv", dtype=str).drop(columns=["file"])
    trials.to_csv(copy_of / "trials.csv", index=False)
    assert re.search(r"trials.csv, line 1: missing column\(s\) file", stop_checked(copy_of))


def test_unknown_bird_in_landmarks(copy_of: Path) -> None:
    lm = pd.read_csv(copy_of / "landmarks.csv", dtype=str, keep_default_na=False)
    lm.loc[(lm.subject_id == "S02") & (lm.landmark == "FT"), "bird"] = "9"
    lm.to_csv(copy_of / "landmarks.csv", index=False)
    res = ingest(copy_of)
    assert {t.subject_id for t in res.trials} == {"S01"}
    assert _reasons(res).reason.str.contains(r"bird 9 is not in dataset.toml \[birds\]").any()


def test_landmark_implausibly_far_from_its_bird(copy_of: Path) -> None:
    lm = pd.read_csv(copy_of / "landmarks.csv", dtype=str, keep_default_na=False)
    row = (lm.subject_id == "S01") & (lm.landmark == "GH")
    lm.loc[row, "x"] = str(float(lm.loc[row, "x"].iloc[0]) + 50.0)  # 1.27 m off: a unit slip
    lm.to_csv(copy_of / "landmarks.csv", index=False)
    reasons = _reasons(ingest(copy_of)).reason
    assert reasons.str.contains(r"GH lies .* m from its bird: more than a segment's length").any()


def test_trial_without_a_reach(copy_of: Path) -> None:
    path, _, tid = _first_raw(copy_of)
    lines = path.read_text().split("\n")
    fixed = {}
    for k in range(1, len(lines)):
        f = lines[k].split(",")
        if len(f) == 8:
            first = fixed.setdefault(f[1], f[2:])
            f[2:] = [first[0], first[1], first[2], first[3], first[4], first[5]]
            # tiny jitter keeps the sensors alive but nothing moves
            f[2] = repr(float(first[0]) + 1e-4 * (k % 3)) if first[0] else f[2]
            lines[k] = ",".join(f)
    path.write_text("\n".join(lines))
    assert "no reach to detect" in _set_aside(copy_of, tid)


def test_one_subject_runs_to_the_report_without_between_subject_inference(
    tmp_path: Path,
) -> None:
    from mocapik.pipeline.runner import run_pipeline
    from mocapik.synth import SynthOptions, generate, write_dataset

    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=2)), tmp_path / "one")
    result = run_pipeline(tmp_path / "one", tmp_path / "out")
    assert result.report is not None and result.report.is_file()
    weights = pd.read_csv(tmp_path / "out" / "tables" / "visual_weights.csv")
    assert weights.note.str.contains("one subject: fitted on all its trials").all()
    t2 = pd.read_csv(tmp_path / "out" / "tables" / "table2_rms.csv")
    assert t2.p_coordination.isna().all() and not t2.significant.any()
    anova = pd.read_csv(tmp_path / "out" / "tables" / "anova.csv")
    assert anova.note.str.contains("fewer than 2 complete subjects").all()
    html = result.report.read_text()
    assert "One subject: no between-subject inference" in html
    import re

    text = re.sub(r'src="data:[^"]*"', "", html)  # the figures' bytes aside
    text = re.sub(r"<script>.*?</script>", "", text, flags=re.S)  # and plotly.js
    assert not re.search(r"\bnan\b", text)  # missing values read n/a


def test_ingest_error_survives_pickling() -> None:
    """A worker's (or Dask's) copy of the error keeps its problems and its message."""
    import pickle

    from mocapik.ingest.problems import Problem

    err = IngestError([Problem("trials.csv", "no such column", row=3, column="file"),
                       Problem("dataset.toml", "missing", fatal=True)])  # fmt: skip
    copy = pickle.loads(pickle.dumps(err))
    assert str(copy) == str(err) and copy.problems == err.problems


def test_linked_raw_files_resolve_like_their_targets(copy_of: Path) -> None:
    """A raw file (or folder) that is a link is followed: outside the dataset, it is set aside."""
    trials = pd.read_csv(copy_of / "trials.csv", dtype=str)
    outside = copy_of.parent / "elsewhere"
    outside.mkdir()
    first, second = copy_of / trials.loc[0, "file"], copy_of / trials.loc[1, "file"]
    shutil.copy(first, outside / "t.csv")
    first.unlink()
    first.symlink_to(outside / "t.csv")  # a file linked out of the dataset
    inside = copy_of / "raw" / "inside.csv"
    shutil.move(second, inside)
    second.symlink_to(inside)  # a file linked within it: still usable
    (copy_of / "raw" / "out").symlink_to(outside)  # a folder linked out of the dataset
    trials.loc[2, "file"] = "raw/out/t.csv"
    trials.to_csv(copy_of / "trials.csv", index=False)
    res = ingest(copy_of)
    q = _reasons(res)
    escaped = q[q.reason.str.contains("points outside the dataset directory")]
    assert set(escaped.trial_id) == {trials.loc[0, "trial_id"], trials.loc[2, "trial_id"]}
    assert trials.loc[1, "trial_id"] in {t.trial_id for t in res.trials}


def test_euler_zyx_quaternions_are_the_matrices_rotations() -> None:
    from scipy.spatial.transform import Rotation

    from mocapik.ingest.records import euler_zyx_matrix, euler_zyx_quaternions

    rng = np.random.default_rng(9)
    angles = rng.uniform(-np.pi, np.pi, (500, 3))
    angles[:, 1] /= 2
    angles[:3] = [[np.nan, 0.0, 0.0], [0.0, np.inf, 0.0], [0.0, 0.0, -np.inf]]
    quat = euler_zyx_quaternions(*angles.T)
    assert np.isnan(quat[:3]).all()
    np.testing.assert_allclose(np.linalg.norm(quat[3:], axis=1), 1.0, rtol=0, atol=1e-15)
    matrices = Rotation.from_quat(quat[3:]).as_matrix()
    np.testing.assert_allclose(matrices, euler_zyx_matrix(*angles[3:].T), rtol=0, atol=1e-14)
    oracle = Rotation.from_euler("ZYX", angles[3:]).as_quat()
    sign = np.sign(np.sum(oracle * quat[3:], axis=1))
    np.testing.assert_allclose(quat[3:] * sign[:, None], oracle, rtol=0, atol=1e-15)


@pytest.mark.parametrize("body", [
    "1,2,3\n4,5,6\n", "1,,3\n", "1,nan,inf\n-inf,NA,N/A\n", " 1, 2 ,3\n", "1e3,.5,+2\n",
    "1,2,3\r\n4,5,6\r\n", "1,2,3\n\n4,5,6\n", "1,2,3", "1,2\n", "1,2,3,4\n", "1,x,3\n",
    "True,2,3\n", "0x10,2,3\n", "1_000,2,3\n", "#c\n1,2,3\n", "1;2,3,4\n", '"1",2,3\n', "",
])  # fmt: skip
def test_float_table_reads_what_pandas_reads(body: str) -> None:
    """Arrow's fast reader takes a table only where it reads the same numbers as pandas; the
    rest goes to pandas, so the errors and notes are the same as before it."""
    import io

    from mocapik.ingest.records import TrialError, float_table, rows_with_text

    text, columns = "a,b,c\n" + body, ("a", "b", "c")

    def pandas_way() -> tuple[object, list[str]]:
        notes: list[str] = []
        try:
            got = pd.read_csv(io.StringIO(text), dtype=np.float64, engine="c",
                              on_bad_lines="error").to_numpy(np.float64)  # fmt: skip
        except pd.errors.ParserError as exc:
            return f"not a CSV table of 3 columns: {exc}", notes
        except ValueError:
            try:
                got = rows_with_text(text, columns, notes)
            except TrialError as exc:  # a column with no number at all
                return str(exc), notes
        return got, notes

    notes: list[str] = []
    expected, expected_notes = pandas_way()
    try:
        got: object = float_table(text, columns, notes)
    except TrialError as exc:
        got = str(exc)
    if isinstance(expected, str):
        assert got == expected
    else:
        assert isinstance(got, np.ndarray) and got.shape == np.shape(expected)
        np.testing.assert_array_equal(got, expected)
    assert [str(n) for n in notes] == [str(n) for n in expected_notes]


def test_euler_zyx_matrix_equals_scipy_intrinsic_zyx() -> None:
    # CONTRACT: R_tx_bird = Rz(azimuth) @ Ry(elevation) @ Rx(roll), scipy's intrinsic "ZYX"
    # (capitals; lower-case "zyx" is extrinsic, another rotation for the same numbers).
    from scipy.spatial.transform import Rotation

    from mocapik.ingest.cleaning import euler_zyx_matrix

    rng = np.random.default_rng(8)
    angles = rng.uniform(-np.pi, np.pi, (200, 3))
    angles[:, 1] /= 2  # elevation within +-90 degrees
    ours = euler_zyx_matrix(angles[:, 0], angles[:, 1], angles[:, 2])
    oracle = Rotation.from_euler("ZYX", angles).as_matrix()
    np.testing.assert_allclose(ours, oracle, rtol=0, atol=1e-14)
    extrinsic = Rotation.from_euler("zyx", angles).as_matrix()
    assert np.max(np.abs(ours - extrinsic)) > 0.1


def test_a_subject_whose_calibration_fails_unexpectedly_is_set_aside_alone(
    tiny_clean: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An error no check foresaw in one subject's calibration sets that subject's trials aside
    with its reason, as one in a trial does; before, it escaped and stopped the run."""
    import mocapik.ingest.subject_calibration as subject_calibration

    real = subject_calibration.calibrate

    def failing(subject_id: str, *args: object, **kwargs: object) -> object:
        if subject_id == "S01":
            raise ValueError("a matrix no one expected")
        return real(subject_id, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(subject_calibration, "calibrate", failing)
    res = ingest(tiny_clean)
    q = quarantine_frame(res.problems)
    assert {t.subject_id for t in res.trials} == {"S02"}
    s01 = q[q.subject_id == "S01"]
    assert len(s01) == 28
    assert s01.reason.str.endswith(": subject S01: calibration: unexpected problem "
                                   "(ValueError: a matrix no one expected)").all(), s01.reason
