"""``mocapik check``: every problem a run would meet at ingest, at once, not running (issue 35)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
from typer.testing import CliRunner

from mocapik.check import check_dataset
from mocapik.cli.main import app


def _one_line(text: str) -> str:
    return " ".join(text.split())


def test_a_dataset_without_problems_gets_its_summary(tiny_clean: Path) -> None:
    done = CliRunner().invoke(app, ["check", str(tiny_clean), "--workers", "1"])
    assert done.exit_code == 0, done.output
    said = _one_line(done.output)
    assert "flock-of-birds, 100 Hz, lengths in m, angles in deg" in said
    assert "subjects 2; trials: 56 reach, 0 static, 0 pointer" in said
    assert "models: manual, visual and coordinated" in said
    assert "S01: 28 reach trials, calibrated from the template's directions with its reaches' " \
           "lengths (no static trial); its reaches end on their targets in L as given (the turn " \
           "that fits them best 0.0 degrees, within 0.3 cm RMS)" in said, said
    assert "no problem found (the raw files read and cleaned as a run would" in said


def test_every_problem_at_once_the_same_the_run_names(copy_of: Path, tmp_path: Path) -> None:
    trials = pd.read_csv(copy_of / "trials.csv", dtype=str, keep_default_na=False)
    trials.loc[1, "target_height"] = "middle"  # a row of trials.csv
    trials.to_csv(copy_of / "trials.csv", index=False)
    raw = copy_of / trials.loc[2, "file"]
    frame = pd.read_csv(raw)
    frame.assign(time_s=frame.time_s * 1000.0).to_csv(raw, index=False)  # a raw file in ms
    (copy_of / trials.loc[3, "file"]).write_text("")  # an empty raw file
    report = check_dataset(copy_of)
    assert report.read_raw and not report.summary
    found = {(p.file, str(p)) for p in report.problems}
    said = " | ".join(str(p) for p in report.problems)
    assert "target_height must be eye or low, got 'middle'" in said
    assert "the time column looks like milliseconds" in said
    assert "the file is empty" in said
    # What the run would set aside at ingest is what check names, to the letter.
    done = CliRunner().invoke(app, ["reconstruct", str(copy_of), "--out", str(tmp_path / "o"),
                                    "--quiet"])  # fmt: skip
    assert done.exit_code == 0, done.output
    q = pd.read_csv(tmp_path / "o" / "tables" / "quarantine.csv", dtype=str,
                    keep_default_na=False)  # fmt: skip
    ingest_rows = q[(q.stage == "ingest") & ~q.reason.str.contains("not listed in trials.csv")]
    assert set(zip(ingest_rows.file, ingest_rows.reason, strict=True)) == found
    # And on the command line: each with its place and the next step, exit 2.
    cli = CliRunner().invoke(app, ["check", str(copy_of), "--workers", "2"])
    assert cli.exit_code == 2
    out = _one_line(cli.output)
    assert "trials.csv, line 3, column 'target_height': target_height must be eye or low" in out
    assert "[set aside; next: edit that row of trials.csv]" in out
    assert f"{len(found)} problem(s), 0 of them stopping the run" in out


def test_problems_that_stop_a_run_are_all_named(copy_of: Path) -> None:
    toml = (copy_of / "dataset.toml").read_text()
    toml = toml.replace('length = "in"', 'length = "furlong"').replace(
        "sampling_hz = 100.0", "sampling_rate = 100.0")  # fmt: skip
    (copy_of / "dataset.toml").write_text(toml)
    done = CliRunner().invoke(app, ["check", str(copy_of)])
    assert done.exit_code == 2
    out = _one_line(done.output)
    assert "dataset.toml: unknown length unit 'furlong' in [units]" in out
    assert "unknown key [tracker].sampling_rate: did you mean 'sampling_hz'?" in out
    assert "[stops the run; next: edit dataset.toml]" in out
    assert "(the raw files are read once these are fixed)" in out
    bad = CliRunner().invoke(app, ["check", str(copy_of), "--set", "simulate.alfa=1"])
    assert bad.exit_code == 2 and "[simulate] has no key 'alfa'" in _one_line(bad.output)


def test_quick_reads_no_raw_file(copy_of: Path) -> None:
    trials = pd.read_csv(copy_of / "trials.csv", dtype=str, keep_default_na=False)
    (copy_of / trials.loc[0, "file"]).write_text("")
    quick = check_dataset(copy_of, quick=True)
    assert not quick.problems and not quick.read_raw
    assert any("raw files not read: --quick" in line for line in quick.summary)
    full = check_dataset(copy_of)
    assert full.read_raw
    assert any(f"{trials.loc[0, 'file']}: the file is empty" == str(p) for p in full.problems)


def test_quick_loads_neither_the_cleaning_nor_the_statistics(tiny_clean: Path) -> None:
    """``check --quick`` reads tables only: scipy's filters, optimisers and statistics and the
    compiled kernels (over a second to load) stay unloaded, in a fresh interpreter."""
    loaded = _loaded_by_check(tiny_clean, "quick=True")
    heavy = {"scipy.signal", "scipy.optimize", "scipy.stats", "scipy.interpolate", "numba",
             "statsmodels"}  # fmt: skip
    assert not loaded & heavy, sorted(loaded & heavy)


def test_a_tracker_datasets_full_check_loads_no_compiled_kernel(tiny_clean: Path) -> None:
    """The full check of tracker logs reads and cleans every file without numba (0.3 s per
    worker to import): the optical clusters' fitting, which needs it, has no part in them.
    Old main imported it to read whether a reason named two swapped labels."""
    loaded = _loaded_by_check(tiny_clean, "execution=Execution(1)")
    assert not {m for m in loaded if m.split(".")[0] == "numba"}, sorted(loaded)[:5]
    assert "mocapik.ingest.markers" not in loaded


def _loaded_by_check(root: Path, how: str) -> set[str]:
    """The modules a fresh interpreter holds after ``check_dataset(root, <how>)`` finds no
    problem."""
    code = ("import sys\nfrom pathlib import Path\nfrom mocapik.check import check_dataset\n"
            "from mocapik.parallel import Execution\n"
            f"report = check_dataset(Path({str(root)!r}), {how})\n"
            "assert not report.problems, report.problems\n"
            "print(' '.join(sorted(sys.modules)))\n")  # fmt: skip
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)  # fmt: skip
    return set(done.stdout.split())


def test_a_subject_with_no_reach_is_in_the_summary(tiny_clean: Path, tmp_path: Path) -> None:
    root = tmp_path / "ds"
    shutil.copytree(tiny_clean, root)
    trials = pd.read_csv(root / "trials.csv", dtype=str, keep_default_na=False)
    trials[trials.subject_id != "S02"].to_csv(root / "trials.csv", index=False)
    done = CliRunner().invoke(app, ["check", str(root), "--workers", "1"])
    said = _one_line(done.output)
    assert done.exit_code == 0, said
    assert "S02: no reach trial listed: it takes no part in the run" in said


def test_nothing_left_to_reconstruct_stops_check_as_it_stops_the_run(
    copy_of: Path, tmp_path: Path
) -> None:
    """A trials.csv with its header alone, then one whose every file is missing: check
    passed the first ("no problem found") and named only the missing files of the second,
    where the run stops."""
    trials = pd.read_csv(copy_of / "trials.csv", dtype=str, keep_default_na=False)
    for table, expect in ((trials.iloc[:0], "no reach trial is listed (kind reach, or empty): "
                                            "there is nothing to reconstruct"),
                          (trials.assign(file="raw/gone.csv"), "every listed trial was set "
                           "aside at ingest: there is nothing to reconstruct")):  # fmt: skip
        table.to_csv(copy_of / "trials.csv", index=False)
        report = check_dataset(copy_of)
        stops = [str(p) for p in report.problems if p.fatal]
        assert stops == [f"trials.csv: {expect}"], stops
        run = CliRunner().invoke(app, ["reconstruct", str(copy_of), "--out",
                                       str(tmp_path / "o"), "--quiet"])  # fmt: skip
        assert run.exit_code == 2 and f"error: {expect}" in _one_line(run.output), run.output
        cli = CliRunner().invoke(app, ["check", str(copy_of), "--workers", "1"])
        assert cli.exit_code == 2 and "[stops the run; next: edit trials.csv]" in _one_line(
            cli.output)  # fmt: skip


def test_a_gap_too_long_to_fill_says_what_would_fill_it(copy_of: Path) -> None:
    """A bird's 0.29 s gap: the next step names the max_gap_s that fills it, and that setting
    does (the run then keeps the trial; the dataset's own 0.41 s hand dropout stays named)."""
    trials = pd.read_csv(copy_of / "trials.csv")
    raw = copy_of / trials.loc[0, "file"]
    frame = pd.read_csv(raw)
    t0 = frame.time_s.min() + 0.2
    frame[~((frame.bird == 2) & frame.time_s.between(t0, t0 + 0.28))].to_csv(raw, index=False)
    cli = CliRunner().invoke(app, ["check", str(copy_of), "--workers", "1"])
    assert cli.exit_code == 2
    out = _one_line(cli.output)
    assert "bird 2 (head) has no records for 0.29" in out, out
    assert ("[set aside; next: fill the gap in the capture software, or let the run interpolate "
            "across it (--set ingest.max_gap_s=0.3, every gap up to that), or take its row out "
            "of trials.csv") in out, out
    filled = CliRunner().invoke(app, ["check", str(copy_of), "--workers", "1", "--set",
                                      "ingest.max_gap_s=0.3"])  # fmt: skip
    assert trials.loc[0, "file"] in cli.output and trials.loc[0, "file"] not in filled.output


def test_a_subjects_bad_row_is_the_next_step_of_its_trials(copy_of: Path) -> None:
    """A stature given in metres sets the subject's trials aside; each trial's next step is
    the subject's row, not its raw file (on 6ab0967: 'subject S01 has bad metadata (see its
    other rows) [...; next: fix or export the raw file again ...]'), and the same for a bird
    of landmarks.csv that is no bird of the dataset."""
    subjects = pd.read_csv(copy_of / "subjects.csv", dtype=str)
    subjects.loc[0, "stature_cm"] = "1.75"
    subjects.to_csv(copy_of / "subjects.csv", index=False)
    landmarks = pd.read_csv(copy_of / "landmarks.csv", dtype=str)
    other = landmarks.index[(landmarks.subject_id != subjects.loc[0, "subject_id"])
                            & (landmarks.landmark == "EJC")][0]  # fmt: skip
    landmarks.loc[other, "bird"] = "9"
    landmarks.to_csv(copy_of / "landmarks.csv", index=False)
    cli = CliRunner().invoke(app, ["check", str(copy_of), "--workers", "1"])
    assert cli.exit_code == 2
    out = _one_line(cli.output)
    for sid, table in ((subjects.loc[0, "subject_id"], "subjects.csv"),
                       (landmarks.loc[other, "subject_id"], "landmarks.csv")):  # fmt: skip
        said = (f"set aside: subject {sid} in {table} cannot be used (said with its line) "
                f"[set aside; next: edit subject {sid} in {table} (its problem is listed)]")
        assert said in out, out
    assert "fix or export the raw file again" not in out, out


def test_a_transmitter_rotation_turned_off_the_targets_frame_is_noted(copy_of: Path) -> None:
    """[transmitter].rotation turned 8 degrees about L's z (a heading measured by hand a little
    off): every trial still passes each check, and went unsaid; the fingertip's reach ends,
    turned onto their targets, say so now, per subject (measured 7.6 and 8.1 degrees). The
    dataset as written gives no such note."""
    import re
    import tomllib

    import numpy as np

    plain = CliRunner().invoke(app, ["check", str(copy_of), "--workers", "1"])
    assert "about L's z" not in plain.output, plain.output
    doc = tomllib.loads((copy_of / "dataset.toml").read_text())
    a = np.radians(8.0)
    turn = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    rows = turn @ np.array(doc["transmitter"]["rotation"])
    shift = turn @ np.array(doc["transmitter"]["translation"])
    text = re.sub(r"^rotation = .*$", "rotation = " + str(rows.round(6).tolist()),
                  (copy_of / "dataset.toml").read_text(), flags=re.M)  # fmt: skip
    text = re.sub(r"^translation = .*$", "translation = " + str(shift.round(5).tolist()), text,
                  flags=re.M)  # fmt: skip
    (copy_of / "dataset.toml").write_text(text)
    cli = CliRunner().invoke(app, ["check", str(copy_of), "--workers", "1"])
    out = _one_line(cli.output)
    said = re.findall(r"note: dataset.toml: subject (\w+): turned (\d+\.\d) degrees clockwise "
                      r"about L's z \(seen from above\)", out)  # fmt: skip
    assert sorted(s for s, _ in said) == ["S01", "S02"], out
    assert all(7.0 <= float(d) <= 9.0 for _, d in said), said
    assert "[transmitter].rotation turns the lab that much off the targets' frame" in out
