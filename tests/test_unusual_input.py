"""Bad or unusual input that was used silently, misread or refused (issue 34).

Each test here failed on the main of 2026-12-23 (8a3d6c1).
"""

from __future__ import annotations

import csv
import os
import shutil
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from mocapik.cli.main import app
from mocapik.ingest.load import ingest
from mocapik.ingest.problems import quarantine_frame

from .conftest import edit_toml, quarantine_checked, stop_checked


@pytest.fixture()
def clean_copy(tmp_path: Path, tiny_clean: Path) -> Path:
    out = tmp_path / "clean"
    shutil.copytree(tiny_clean, out)
    return out


def _trials(root: Path) -> pd.DataFrame:
    return pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)


def _reasons(root: Path) -> pd.Series:
    q = quarantine_checked(root)
    return q.groupby(["subject_id", "trial_id"])["reason"].agg(" | ".join)


def _one_line(text: str) -> str:
    return " ".join(text.split())


def test_a_seat_the_targets_contradict_stops_naming_it(copy_of: Path) -> None:
    # 5 m in front of where the subjects sit (the dataset is in inches).
    edit_toml(copy_of, "hip_point = [0.0, 0.0, 0.0]", "hip_point = [196.85, 0.0, 0.0]")
    said = stop_checked(copy_of)
    assert "[seat].hip_point = [196.85, 0, 0] (in): seen from it, the targets of 56 of 56 reach " \
           "trials lie at other azimuths than trials.csv labels them" in said, said


def test_a_seat_no_reach_can_hang_from_is_named(copy_of: Path) -> None:
    # 1 m below the seat: the targets' azimuths still agree, but no torso reaches down there.
    edit_toml(copy_of, "hip_point = [0.0, 0.0, 0.0]", "hip_point = [0.0, 0.0, -39.37]")
    res = ingest(copy_of)
    assert not res.trials
    q = quarantine_frame(res.problems)
    seat = q.reason.str.contains("dataset.toml [seat].hip_point is not where this subject sits",
                                 regex=False)  # fmt: skip
    assert set(q[seat].subject_id) == {"S01", "S02"}
    assert q[seat].reason.str.contains("HPT lies 1.", regex=False).all(), q[seat].reason.iloc[0]


def test_a_window_in_milliseconds_or_beyond_the_recording_is_refused(copy_of: Path) -> None:
    trials = _trials(copy_of)
    trials["onset_s"], trials["offset_s"] = "", ""
    trials.loc[0, ["onset_s", "offset_s"]] = ["500", "1200"]  # ms on a ~1.6 s trial
    trials.loc[1, ["onset_s", "offset_s"]] = ["-5", "99"]
    trials.loc[2, ["onset_s", "offset_s"]] = ["0.9", "0.3"]
    trials.to_csv(copy_of / "trials.csv", index=False)
    reasons = _reasons(copy_of)

    def reason(k: int) -> str:
        return str(reasons.get((trials.loc[k, "subject_id"], trials.loc[k, "trial_id"]), ""))

    assert "onset_s = 500 s to offset_s = 1200 s lies outside the recording" in reason(0)
    assert "the window looks like milliseconds" in reason(0)
    assert "onset_s = -5 s to offset_s = 99 s reaches beyond the recording" in reason(1)
    assert "offset_s = 0.3 s is not after onset_s = 0.9 s" in reason(2)
    assert reason(3) == ""  # the others are untouched


def test_a_level_only_some_subjects_hold_is_said_on_the_console_and_in_the_report(
    clean_copy: Path, tmp_path: Path
) -> None:
    trials = _trials(clean_copy)
    moved = (trials.subject_id == "S01") & (trials.target_azimuth_deg.astype(float) == 45.0)
    assert moved.any()
    trials.loc[moved, "target_azimuth_deg"] = "47"  # off the grid, within the label's tolerance
    trials.to_csv(clean_copy / "trials.csv", index=False)
    out = tmp_path / "out"
    done = CliRunner().invoke(app, ["run", str(clean_copy), "--out", str(out)])
    assert done.exit_code == 0, done.output
    said = _one_line(done.output)
    assert "warning: no effect could be tested: " in said, said
    assert "target_azimuth_deg = 47 is held by 1 of 2 subjects (S01)" in said
    assert "target_azimuth_deg = 45 is held by 1 of 2 subjects (S02)" in said
    report = _one_line((out / "report.html").read_text())
    assert "The design:</b> " in report
    assert "target_azimuth_deg = 47 is held by 1 of 2 subjects (S01)" in report


def test_a_head_with_both_ears_at_one_point_is_refused_naming_them(copy_of: Path) -> None:
    lm = pd.read_csv(copy_of / "landmarks.csv", dtype=str, keep_default_na=False)
    s01 = lm.subject_id == "S01"
    trl = lm[s01 & (lm.landmark == "TRL")][["x", "y", "z"]].to_numpy()[0]
    lm.loc[s01 & (lm.landmark == "TRR"), ["x", "y", "z"]] = trl
    lm.to_csv(copy_of / "landmarks.csv", index=False)
    _assert_s01_set_aside_naming(copy_of, "subject S01: TRL and TRR lie 0.0 cm apart")


def _assert_s01_set_aside_naming(root: Path, expect: str) -> None:
    """S01 alone is set aside, every trial of it; most of them (not those with a reason of
    their own, a gap say) for ``expect``, said of the subject."""
    res = ingest(root)
    assert {t.subject_id for t in res.trials} == {"S02"}
    q = quarantine_frame(res.problems)
    mine = q[(q.subject_id == "S01") & q.trial_id.ne("")]
    assert len(mine) == 28
    named = mine.reason.str.contains(expect, regex=False) & mine.reason.str.contains(
        "subject S01: ", regex=False)  # fmt: skip
    assert named.sum() >= 20, mine.reason.iloc[0]


@pytest.mark.parametrize(
    ("landmark", "expect"),
    [("EYE", "EYE lies 0.0 cm from the line"), ("swap", "left and right are swapped in TRL, TRR"),
     ("back", "EYE lies behind the line through TRL and TRR"),
     ("GH", "GH and EJC lie 0.0 cm apart")],
    ids=["eye-between-the-ears", "ears-swapped", "eye-behind-the-ears", "no-hand"],
)  # fmt: skip
def test_geometry_that_cannot_be_a_head_or_a_limb_is_refused(copy_of: Path, landmark: str,
                                                             expect: str) -> None:  # fmt: skip
    lm = pd.read_csv(copy_of / "landmarks.csv", dtype=str, keep_default_na=False)
    s01 = lm.subject_id == "S01"

    def xyz(name: str) -> list[float]:
        return [float(v) for v in lm[s01 & (lm.landmark == name)][["x", "y", "z"]].iloc[0]]

    if landmark == "EYE":  # midway between the tragions
        mid = [(a + b) / 2 for a, b in zip(xyz("TRL"), xyz("TRR"), strict=True)]
        lm.loc[s01 & (lm.landmark == "EYE"), ["x", "y", "z"]] = [repr(v) for v in mid]
    elif landmark == "back":  # the eye's place mirrored through the tragions' midpoint
        back = [a + b - e for a, b, e in zip(xyz("TRL"), xyz("TRR"), xyz("EYE"), strict=True)]
        lm.loc[s01 & (lm.landmark == "EYE"), ["x", "y", "z"]] = [repr(v) for v in back]
    elif landmark == "swap":
        left, right = xyz("TRL"), xyz("TRR")
        lm.loc[s01 & (lm.landmark == "TRL"), ["x", "y", "z"]] = [repr(v) for v in right]
        lm.loc[s01 & (lm.landmark == "TRR"), ["x", "y", "z"]] = [repr(v) for v in left]
    else:  # GH digitised at EJC, on the same bird
        ejc = lm[s01 & (lm.landmark == "EJC")][["bird", "x", "y", "z"]].to_numpy()[0]
        lm.loc[s01 & (lm.landmark == "GH"), ["bird", "x", "y", "z"]] = ejc
    lm.to_csv(copy_of / "landmarks.csv", index=False)
    _assert_s01_set_aside_naming(copy_of, expect)


def test_a_misspelt_subject_in_landmarks_csv_is_named(copy_of: Path) -> None:
    lm = pd.read_csv(copy_of / "landmarks.csv", dtype=str, keep_default_na=False)
    lm.loc[lm.subject_id == "S01", "subject_id"] = "S1"
    lm.to_csv(copy_of / "landmarks.csv", index=False)
    _assert_s01_metadata_names(copy_of, "subject S01 has no rows; its trials are set aside "
                               "(landmarks.csv has rows for S1, which subjects.csv does not "
                               "list: a misspelt subject_id?)")  # fmt: skip


def test_a_landmark_given_twice_names_both_lines(copy_of: Path) -> None:
    lm = pd.read_csv(copy_of / "landmarks.csv", dtype=str, keep_default_na=False)
    eye = lm[(lm.subject_id == "S01") & (lm.landmark == "EYE")]
    pd.concat([lm, eye]).to_csv(copy_of / "landmarks.csv", index=False)
    first = int(eye.index[0]) + 2
    _assert_s01_metadata_names(copy_of, f"landmark EYE of subject S01 is given more than once "
                               f"(lines {first}, {len(lm) + 2}): keep one")  # fmt: skip


def _assert_s01_metadata_names(root: Path, expect: str) -> None:
    """S01 alone is set aside, for what landmarks.csv says of it (``expect``, word for word)."""
    res = ingest(root)
    assert {t.subject_id for t in res.trials} == {"S02"}
    q = quarantine_frame(res.problems)
    said = q[(q.subject_id == "S01") & q.file.eq("landmarks.csv")].reason
    assert said.str.contains(expect, regex=False).any(), list(said)


def test_a_trials_csv_written_on_windows_reads_its_paths(copy_of: Path) -> None:
    before = ingest(copy_of)
    trials = (copy_of / "trials.csv").read_text()
    (copy_of / "trials.csv").write_text(trials.replace("raw/", "raw\\").replace("/", "\\"))
    assert "raw\\S01\\T001.csv" in (copy_of / "trials.csv").read_text()
    q = quarantine_checked(copy_of)
    after = ingest(copy_of)
    assert len(q) == len(quarantine_frame(before.problems))
    assert [(t.subject_id, t.trial_id) for t in after.trials] == [
        (t.subject_id, t.trial_id) for t in before.trials]
    assert all((a.poses.pos_m == b.poses.pos_m).all()
               for a, b in zip(after.trials, before.trials, strict=True))  # fmt: skip


def test_a_file_listed_in_another_letter_case_names_the_one_there(copy_of: Path) -> None:
    trials = _trials(copy_of)
    trials.loc[0, "file"] = trials.loc[0, "file"].upper()
    trials.to_csv(copy_of / "trials.csv", index=False)
    reason = _reason_for(copy_of, str(trials.loc[0, "trial_id"]))
    assert f"raw file {trials.loc[0, 'file']} is listed but does not exist; " \
           f"{trials.loc[0, 'file'].replace('RAW', 'raw').replace('.CSV', '.csv')} does " \
           "(file names are case-sensitive here)" in reason, reason


@pytest.mark.parametrize(("given", "hint"), [("1.75", "in metres? give 175.0"),
                                             ("69", "in inches? give 175.3"),
                                             ("1750", "in mm? give 175.0")])
def test_a_stature_in_another_unit_says_which(copy_of: Path, given: str, hint: str) -> None:
    subjects = pd.read_csv(copy_of / "subjects.csv", dtype=str, keep_default_na=False)
    subjects.loc[subjects.subject_id == "S01", "stature_cm"] = given
    subjects.to_csv(copy_of / "subjects.csv", index=False)
    q = quarantine_checked(copy_of)
    said = q[q.file.eq("subjects.csv")].reason
    assert said.str.contains(f"stature_cm {float(given)} is outside 100..250 cm: {hint} "
                             "(stature_cm is in cm)", regex=False).any(), list(said)


@pytest.mark.parametrize("decimals", [6, 4, 3])
def test_a_transmitter_rotation_written_with_few_decimals_is_its_nearest_rotation(
    copy_of: Path, decimals: int
) -> None:
    """Rounded (init writes 6 decimals; by hand, 3 or 4), R R^T departs from I by up to
    1.7e-6, 1.6e-4, 1.7e-3. Old main refused any departure over 1e-6: 2.4 % of the headings
    init wrote, every 4-decimal one."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    from mocapik.ingest.metadata import read_spec

    exact = Rotation.random(2000, random_state=1).as_matrix()[23]  # a heading of 129 degrees
    rounded = np.round(exact, decimals)
    assert np.abs(rounded @ rounded.T - np.eye(3)).max() > 1e-6
    rows = ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in rounded)
    edit_toml(copy_of, "rotation = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]",
              f"rotation = [{rows}]")  # fmt: skip
    rot = read_spec(copy_of).rot_tx_to_L
    assert np.abs(rot @ rot.T - np.eye(3)).max() < 1e-12 and np.linalg.det(rot) > 0
    assert np.abs(rot - exact).max() < 10.0 ** -decimals


def test_a_transmitter_matrix_no_rounding_explains_is_refused_with_its_nearest_rotation(
    copy_of: Path,
) -> None:
    edit_toml(copy_of, "rotation = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]",
              "rotation = [[0.99, 0.1, 0.0], [0.1, -0.99, 0.0], [0.0, 0.0, -1.0]]")  # fmt: skip
    said = stop_checked(copy_of)
    assert "[transmitter].rotation is not a rotation matrix (R R^T departs from I by up to " \
           "0.0099, more than rounding to 3 decimals explains); the nearest rotation is " \
           "[[0.994937, 0.100499, 0.000000], [0.100499, -0.994937, 0.000000], " \
           "[0.000000, 0.000000, -1.000000]]" in said, said


def test_two_birds_on_one_segment_stop_naming_both(copy_of: Path) -> None:
    """Old main took [birds] 1 = "torso", 2 = "torso" and set every subject aside for its head
    landmarks on "bird 2 (torso)"."""
    edit_toml(copy_of, '2 = "head"', '2 = "torso"')
    assert "[birds]: torso is given to birds 1 and 2; a segment carries one bird (which of them " \
           "is on the torso?)" in stop_checked(copy_of)


def test_a_transmitter_left_z_down_is_named_in_every_trial(copy_of: Path) -> None:
    """The Flock of Birds' z-down flip forgotten (the identity for [transmitter].rotation):
    old main judged every reach upside down, and blamed its target."""
    edit_toml(copy_of, "rotation = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]",
              "rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]")  # fmt: skip
    q = quarantine_checked(copy_of)
    reasons = q[q.trial_id.ne("")].reason
    named = reasons.str.contains("degrees from the subject's right, -y in L (median over the "
                                 "trial): the recording is not in L", regex=False)  # fmt: skip
    assert named.sum() >= 50, reasons.tolist()[:3]  # of 56; a few go for a gap first


def test_an_id_with_a_trailing_space_is_the_same_id(copy_of: Path) -> None:
    subjects = (copy_of / "subjects.csv").read_text()
    (copy_of / "subjects.csv").write_text(subjects + "S01 ,m,40,170.0\n")
    assert "subject_id 'S01' appears more than once" in stop_checked(copy_of)


def _first_raw(root: Path) -> tuple[Path, str]:
    trials = _trials(root)
    return root / trials.loc[0, "file"], str(trials.loc[0, "trial_id"])


def _reason_for(root: Path, trial_id: str) -> str:
    q = quarantine_checked(root)
    return " | ".join(q[q.trial_id == trial_id].reason)


@pytest.mark.parametrize(("damage", "hint"), [
    ("upper", "the names differ from it only in letter case (they are case-sensitive)"),
    ("no-header", "the first line holds numbers: the file has no header line (add it)"),
    ("from-0", "the file numbers its sensors from 0, one below dataset.toml's; number them as "
               "dataset.toml does, or renumber [birds]"),
])  # fmt: skip
def test_a_log_s_header_or_numbering_off_says_how(copy_of: Path, damage: str, hint: str) -> None:
    path, trial_id = _first_raw(copy_of)
    header, *rows = path.read_text().splitlines()
    if damage == "upper":
        header = header.upper()
    elif damage == "no-header":
        header, *rows = rows
    else:
        rows = [",".join([f, str(int(b) - 1), *rest]) for f, b, *rest in
                (r.split(",") for r in rows)]  # fmt: skip
    path.write_text("\n".join([header, *rows]) + "\n")
    reason = _reason_for(copy_of, trial_id)
    assert hint in reason, reason


def test_a_file_with_one_record_says_so(copy_of: Path) -> None:
    path, trial_id = _first_raw(copy_of)
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:2]) + "\n")  # the header and one row of bird 1
    reason = _reason_for(copy_of, trial_id)
    assert "bird 1 (torso) has a single record in this trial (at t = 0 s)" in reason, reason
    assert "has no records" not in reason


def test_a_rate_declared_ten_times_too_low_is_named_before_the_cutoff(
    clean_copy: Path, tmp_path: Path
) -> None:
    edit_toml(clean_copy, "sampling_hz = 100.0", "sampling_hz = 10.0")
    done = CliRunner().invoke(app, ["run", str(clean_copy), "--out", str(tmp_path / "o"),
                                    "--quiet"])  # fmt: skip
    assert done.exit_code == 2
    said = _one_line(done.output)
    assert "dataset.toml [tracker].sampling_hz = 10 means samples 0.1 s apart, but the time " \
           "stamps of raw/S01/T001.csv are 0.01 s apart (100 Hz)" in said, said
    assert "cutoff" not in said


def test_a_listed_folder_or_fifo_is_said_to_be_no_regular_file(copy_of: Path) -> None:
    trials = _trials(copy_of)
    folder, fifo = copy_of / trials.loc[0, "file"], copy_of / trials.loc[1, "file"]
    folder.unlink()
    folder.mkdir()
    fifo.unlink()
    os.mkfifo(fifo)
    reasons = _reasons(copy_of)
    first = str(reasons[(trials.loc[0, "subject_id"], trials.loc[0, "trial_id"])])
    second = str(reasons[(trials.loc[1, "subject_id"], trials.loc[1, "trial_id"])])
    assert f"raw file {trials.loc[0, 'file']} is listed but is a folder" in first
    assert f"raw file {trials.loc[1, 'file']} is listed but is no regular file" in second
    assert "does not exist" not in first + second


def test_messages_carry_no_numpy_reprs(copy_of: Path) -> None:
    path, _ = _first_raw(copy_of)
    raw = pd.read_csv(path)
    raw.assign(time_s=1.25).to_csv(path, index=False)
    trials = _trials(copy_of)
    trials.loc[1, "repetition"] = "1.5"
    trials.to_csv(copy_of / "trials.csv", index=False)
    q = quarantine_checked(copy_of)
    reasons = " | ".join(q.reason)
    assert "every time stamp is 1.25: the time column does not advance" in reasons
    assert "repetition must be a whole number, got 1.5" in reasons
    assert "np.float64" not in reasons


@pytest.mark.parametrize("how", ["byte-order-mark", "every-field-quoted"])
def test_valid_csv_dialects_of_raw_files_are_read(copy_of: Path, how: str) -> None:
    before = ingest(copy_of)
    path, trial_id = _first_raw(copy_of)
    if how == "byte-order-mark":
        path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    else:
        raw = pd.read_csv(path, dtype=str, keep_default_na=False)
        raw.to_csv(path, index=False, quoting=csv.QUOTE_ALL)
    after = ingest(copy_of)
    assert _reason_for(copy_of, trial_id) == ""
    old = next(t for t in before.trials if t.trial_id == trial_id and t.subject_id == "S01")
    new = next(t for t in after.trials if t.trial_id == trial_id and t.subject_id == "S01")
    assert (old.landmarks_m == new.landmarks_m).all()


def test_a_file_listed_again_after_its_first_listing_was_set_aside_is_used(copy_of: Path) -> None:
    trials = _trials(copy_of)
    trials.loc[2, "file"] = trials.loc[3, "file"]
    trials.loc[2, "target_height"] = "middle"  # the first listing is set aside for its row
    trials.to_csv(copy_of / "trials.csv", index=False)
    reasons = _reasons(copy_of)
    assert "target_height must be eye or low" in str(
        reasons[(trials.loc[2, "subject_id"], trials.loc[2, "trial_id"])])
    assert (trials.loc[3, "subject_id"], trials.loc[3, "trial_id"]) not in reasons.index


def test_the_summary_counts_what_happened_to_listed_trials(copy_of: Path,
                                                           tmp_path: Path) -> None:  # fmt: skip
    raw = copy_of / "raw" / "S01"
    shutil.copy(raw / "T001.csv", raw / "T999.csv")  # unlisted files: no trial
    (raw / "extra.c3d").write_bytes(b"")
    trials = _trials(copy_of)
    trials.loc[0, "target_height"] = "middle"  # one listed trial set aside at ingest
    trials.to_csv(copy_of / "trials.csv", index=False)
    done = CliRunner().invoke(app, ["reconstruct", str(copy_of), "--out", str(tmp_path / "o"),
                                    "--set", "reconstruct.max_residual_mm=1.5"])  # fmt: skip
    assert done.exit_code == 0, done.output
    said = _one_line(done.output)
    q = pd.read_csv(tmp_path / "o" / "tables" / "quarantine.csv", dtype=str,
                    keep_default_na=False)  # fmt: skip
    reach = set(zip(trials.subject_id, trials.trial_id, strict=True))
    listed = q[[(a, b) in reach for a, b in zip(q.subject_id, q.trial_id, strict=True)]]
    at_ingest = len(listed[listed.stage == "ingest"][["subject_id", "trial_id"]].drop_duplicates())
    by_fit = int(listed.stage.eq("reconstruct").sum())
    assert at_ingest >= 1 and by_fit >= 1  # the gate at 1.5 mm sets some aside
    total = at_ingest + by_fit
    assert (f"trials listed 56, set aside {total} ({at_ingest} at ingest, {by_fit} by the fit), "
            f"reconstructed {56 - total}") in said, said
    assert "2 raw file(s) not listed in trials.csv were ignored" in said
    assert {"raw/S01/T999.csv", "raw/S01/extra.c3d"} <= set(q.file)
