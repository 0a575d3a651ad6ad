"""Bad input that was accepted silently, refused though valid, or printed wrongly (issue 21).

Each test here failed on the main of 2026-12-16 (08a0048).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from mocapik.cli.main import app
from mocapik.ingest.load import ingest
from mocapik.ingest.problems import quarantine_frame

from .conftest import edit_toml, quarantine_checked, stop_checked


@pytest.mark.parametrize(
    ("old", "new", "expect"),
    [
        ("sampling_hz = 100.0", "sampling_hz = 100.0\nsampling_rate = 50.0",
         "unknown key [tracker].sampling_rate: did you mean 'sampling_hz'?"),
        ('name = "', 'nmae = "x"\nname = "', "unknown key nmae: did you mean 'name'?"),
        ("sampling_hz = 100.0", "sampling_hz = true", "[tracker].sampling_hz has the wrong type"),
        ("format_version = 1", "format_version = true", "format_version has the wrong type"),
        ("rotation = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]",
         "rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]",
         "is a reflection (determinant -1), not a rotation"),
        ('kind = "flock-of-birds"', 'kind = "vicon-markers"',
         "[tracker].kind 'vicon-markers' is not a recording kind mocapik reads"),
        ("hip_point = [0.0, 0.0, 0.0]", "hip_point = [false, 0.0, 0.0]",
         "[seat].hip_point must be"),
    ],
    ids=["misspelled-key", "misspelled-top-key", "bool-rate", "bool-version", "reflection",
         "unknown-kind", "bool-in-array"],
)  # fmt: skip
def test_dataset_toml_mistakes_are_refused(copy_of: Path, old: str, new: str,
                                           expect: str) -> None:  # fmt: skip
    text = (copy_of / "dataset.toml").read_text()
    if old not in text:  # the synthetic writer's exact spelling
        pytest.fail(f"dataset.toml has no {old!r}:\n{text}")
    edit_toml(copy_of, old, new)
    assert expect in stop_checked(copy_of)


def _set_hpt(root: Path, bird: str, xyz: tuple[str, str, str]) -> None:
    lm = pd.read_csv(root / "landmarks.csv", dtype=str, keep_default_na=False)
    hpt = lm["landmark"] == "HPT"
    if not hpt.any():
        extra = lm[lm["landmark"] == "T1"].copy()
        extra["landmark"] = "HPT"
        lm = pd.concat([lm, extra], ignore_index=True)
        hpt = lm["landmark"] == "HPT"
    lm.loc[hpt, "bird"] = bird
    lm.loc[hpt, ["x", "y", "z"]] = list(xyz)
    lm.to_csv(root / "landmarks.csv", index=False)


def test_hpt_on_the_torso_bird_or_from_the_seat_with_empty_numbers(copy_of: Path) -> None:
    before = ingest(copy_of)
    assert before.trials
    _set_hpt(copy_of, "", ("", "", ""))  # the seat gives HPT: no numbers needed
    seat = ingest(copy_of)
    assert len(seat.trials) == len(before.trials)
    assert not [p for p in seat.problems if p.file == "landmarks.csv"]
    # On the torso bird: it is the torso's pivot, fixed in the torso frame. Digitised as a lab
    # would: the seat's hip point in the torso bird's frame at the first sample.
    trial = before.trials[0]
    torso = next(b for b, seg in before.dataset.spec.birds.items() if seg == "torso")
    k = trial.poses.birds.index(torso)
    rot, pos = trial.poses.rot_bird_to_L[0, k], trial.poses.pos_m[0, k]
    offset_in = rot.T @ (before.dataset.spec.hip_point_m - pos) / 0.0254
    _set_hpt(copy_of, str(torso), tuple(repr(float(v)) for v in offset_in))  # type: ignore[arg-type]
    on_torso = ingest(copy_of)
    assert not [p for p in on_torso.problems if p.file == "landmarks.csv"]
    assert len(on_torso.trials) == len(before.trials)


def test_ids_that_would_name_files_outside_out_are_refused(copy_of: Path, tmp_path: Path) -> None:
    subjects = pd.read_csv(copy_of / "subjects.csv", dtype=str)
    trials = pd.read_csv(copy_of / "trials.csv", dtype=str)
    landmarks = pd.read_csv(copy_of / "landmarks.csv", dtype=str, keep_default_na=False)
    first = subjects.loc[0, "subject_id"]
    evil = "../../evil"
    for frame in (subjects, trials, landmarks):
        frame.loc[frame["subject_id"] == first, "subject_id"] = evil
    trials.loc[trials.index[-1], "trial_id"] = ".."
    subjects.to_csv(copy_of / "subjects.csv", index=False)
    trials.to_csv(copy_of / "trials.csv", index=False)
    landmarks.to_csv(copy_of / "landmarks.csv", index=False)
    res = ingest(copy_of)
    q = quarantine_frame(res.problems)
    reasons = " | ".join(q.reason)
    assert "subject_id '../../evil' cannot name files (it has a path separator)" in reasons
    assert "trial_id '..' cannot name files (it starts with a dot)" in reasons
    assert {t.subject_id for t in res.trials} == set(subjects["subject_id"]) - {evil}
    out = tmp_path / "deep" / "er" / "out"
    done = CliRunner().invoke(app, ["export", str(copy_of), "--out", str(out), "--quiet"])
    assert done.exit_code == 0, done.output
    written = {p.resolve() for p in tmp_path.rglob("*") if p.is_file()}
    outside = [p for p in written if not (p.is_relative_to(out.resolve())
                                          or p.is_relative_to(copy_of.resolve()))]  # fmt: skip
    assert outside == []


def test_path_inside_refuses_a_name_that_climbs_out(tmp_path: Path) -> None:
    from mocapik.atomic import path_inside
    from mocapik.errors import MocapikError

    assert path_inside(tmp_path, "a", "b.mot") == tmp_path / "a" / "b.mot"
    for parts in (("..", "x.mot"), ("/etc", "x"), ("a/../../x",)):
        with pytest.raises(MocapikError, match="outside the output folder"):
            path_inside(tmp_path, *parts)


def test_messages_print_exactly_through_the_console(copy_of: Path, tmp_path: Path) -> None:
    # rich reads [...] as markup: "[tracker].sampling_hz" had printed as ".sampling_hz".
    edit_toml(copy_of, "sampling_hz = 100.0", "sampling_hz = 0.5")
    done = subprocess.run([sys.executable, "-m", "mocapik", "run", str(copy_of), "--out",
                           str(tmp_path / "out"), "--quiet"], capture_output=True, text=True,
                          check=False)  # fmt: skip
    assert done.returncode == 2
    assert "[tracker].sampling_hz must be within 1..10000 Hz, got 0.5" in done.stderr
    helps = subprocess.run([sys.executable, "-m", "mocapik", "run", "--help"],
                           capture_output=True, text=True, check=False)  # fmt: skip
    assert "mocapik[dask]" in helps.stdout
    predict = subprocess.run([sys.executable, "-m", "mocapik", "predict", "--help"],
                             capture_output=True, text=True, check=False)  # fmt: skip
    assert "DATASET:ID" in predict.stdout


def _first_raw(root: Path) -> tuple[Path, str]:
    trials = pd.read_csv(root / "trials.csv", dtype=str)
    return root / trials.loc[0, "file"], str(trials.loc[0, "trial_id"])


def _reason_for(root: Path, trial_id: str) -> str:
    q = quarantine_checked(root)
    return " | ".join(q[q.trial_id == trial_id].reason)


@pytest.mark.parametrize(
    ("mutate", "expect"),
    [
        (lambda raw: raw.assign(time_s=raw.time_s * 1000.0),
         "the time column looks like milliseconds, not seconds"),
        (lambda raw: raw.assign(time_s=1.25), "the time column does not advance"),
        (lambda raw: pd.concat([raw, raw], ignore_index=True), "two recordings in one file?"),
        (lambda raw: raw.assign(azimuth=raw.azimuth / 57.3, elevation=raw.elevation / 57.3,
                                roll=raw.roll / 57.3),
         "they look like radians, not 'deg'"),
        # A sensor lost for most of the trial (an occluded cluster's virtual bird): its few
        # records are far apart on average, but each pair at the declared rate.
        (lambda raw: raw[~((raw.bird == 5) & raw.time_s.between(raw.time_s.min() + 0.1,
                                                                 raw.time_s.max() - 0.1))],
         "bird 5 (hand) has no records for"),
        # The hand's sensor stops updating mid-reach: the fingertip stops short of the target,
        # which had been blamed on the target's coordinates.
        (lambda raw: raw.assign(**{c: raw[c].where(~((raw.bird == 5) & (
            raw.time_s > raw.time_s.min() + 0.5)), raw.loc[(raw.bird == 5) & (
            raw.time_s > raw.time_s.min() + 0.5), c].iloc[0]) for c in (
            "x", "y", "z", "azimuth", "elevation", "roll")}),
         "bird 5 (hand) repeats one pose for"),
        # Frozen later, while the hand moves at 58 cm/s: its fingertip then 0.15 m or less
        # from the target, old main kept the trial, its reach cut at the freeze, without a word.
        (lambda raw: raw.assign(**{c: raw[c].where(~((raw.bird == 5) & (
            raw.time_s > raw.time_s.min() + 1.0)), raw.loc[(raw.bird == 5) & (
            raw.time_s > raw.time_s.min() + 1.0), c].iloc[0]) for c in (
            "x", "y", "z", "azimuth", "elevation", "roll")}),
         "stopped updating mid-movement, so its records there are stale"),
    ],
    ids=["time-in-ms", "identical-stamps", "pasted-files", "radians-declared-deg",
         "sensor-lost-for-most-of-the-trial", "sensor-frozen-mid-reach",
         "sensor-frozen-while-moving"],
)  # fmt: skip
def test_the_check_that_fires_is_the_one_that_explains(copy_of: Path, mutate,  # type: ignore[no-untyped-def]
                                                        expect: str) -> None:  # fmt: skip
    path, trial_id = _first_raw(copy_of)
    raw = pd.read_csv(path)
    mutate(raw).to_csv(path, index=False)
    assert expect in _reason_for(copy_of, trial_id)


def test_a_declared_rate_far_off_the_time_stamps_is_named(copy_of: Path) -> None:
    edit_toml(copy_of, "sampling_hz = 100.0", "sampling_hz = 1000.0")
    res = ingest(copy_of)
    assert not res.trials
    q = quarantine_frame(res.problems)
    assert q.reason.str.contains("[tracker].sampling_hz = 1000 means 0.001 s", regex=False).any()


def test_degrees_declared_as_radians_are_named(copy_of: Path) -> None:
    edit_toml(copy_of, 'angle = "deg"', 'angle = "rad"')
    q = quarantine_checked(copy_of)
    assert q.reason.str.contains("they look like degrees, not 'rad'").any()


def test_a_run_with_every_trial_set_aside_stops_and_says_why(copy_of: Path,
                                                             tmp_path: Path) -> None:  # fmt: skip
    from mocapik.pipeline.runner import RunError, run_pipeline

    edit_toml(copy_of, 'angle = "deg"', 'angle = "rad"')
    out = tmp_path / "out"
    with pytest.raises(RunError) as info:
        run_pipeline(copy_of, out)
    message = str(info.value)
    assert "every listed trial was set aside at ingest" in message
    assert "trial(s) of 56 listed were set aside; the most common reasons:" in message
    assert "they look like degrees, not 'rad'" in message
    q = pd.read_csv(out / "tables" / "quarantine.csv")
    assert len(q[q.trial_id.notna()]) >= 55
    assert not (out / "provenance.json").exists()


def test_a_run_in_which_no_trial_survives_simulation_stops_and_says_why(
    tiny_clean: Path, tmp_path: Path
) -> None:
    from mocapik.pipeline.config import load_config
    from mocapik.pipeline.runner import RunError, run_pipeline

    config = load_config(overrides=["simulate.tolerance_m=1e-9"])
    out = tmp_path / "out"
    with pytest.raises(RunError, match="no trial is left for the statistics") as info:
        run_pipeline(tiny_clean, out, config)
    assert "model failed" in str(info.value)  # the most common reason, from quarantine.csv
    q = pd.read_csv(out / "tables" / "quarantine.csv")
    failed = q[q.stage == "simulate"]
    assert len(failed[["subject_id", "trial_id"]].drop_duplicates()) == 56


def test_trials_csv_that_contradicts_itself_or_repeats_a_file(copy_of: Path) -> None:
    trials = pd.read_csv(copy_of / "trials.csv", dtype=str)
    straight = trials.index[trials.target_azimuth_deg.astype(float) == 0][0]
    trials.loc[straight, "target_azimuth_deg"] = "75"  # 75 degrees off its own coordinates
    trials.loc[1, "repetition"] = "1.5"
    trials.loc[2, "file"] = trials.loc[3, "file"]  # one recording under two trial ids
    trials.to_csv(copy_of / "trials.csv", index=False)
    lm = pd.read_csv(copy_of / "landmarks.csv", dtype=str, keep_default_na=False)
    sid = lm.loc[lm.landmark == "EYE", "subject_id"].iloc[-1]
    lm.loc[(lm.landmark == "EYE") & (lm.subject_id == sid), "bird"] = "2.5"
    lm.to_csv(copy_of / "landmarks.csv", index=False)
    q = quarantine_checked(copy_of)
    reasons = q.groupby(["subject_id", "trial_id"])["reason"].agg(" | ".join)

    def reason(k: int) -> str:
        return str(reasons[(trials.loc[k, "subject_id"], trials.loc[k, "trial_id"])])

    assert "target_azimuth_deg is 75 but the target's position" in reason(straight)
    assert "repetition must be a whole number, got 1.5" in reason(1)
    first = f"{trials.loc[2, 'subject_id']}/{trials.loc[2, 'trial_id']}"
    assert f"is already listed as trial {first}" in reason(3)
    assert q.reason.str.contains("bird must be a bird number or empty, got '2.5'").any()


def test_a_symbolic_link_loop_in_raw_is_a_reason_not_a_crash(copy_of: Path) -> None:
    path, trial_id = _first_raw(copy_of)
    path.unlink()
    loop = path.with_name("loop.csv")
    loop.symlink_to(path.name)
    path.symlink_to(loop.name)  # path -> loop -> path
    (copy_of / "raw" / "up").symlink_to("..")  # a folder loop, unlisted
    assert "is a symbolic link that loops" in _reason_for(copy_of, trial_id) or (
        "does not exist" in _reason_for(copy_of, trial_id))


def test_output_folders_that_would_mix_datasets_are_refused(
    tiny_clean: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from mocapik.api import default_out, resolve_out
    from mocapik.pipeline.runner import RunError, run_pipeline

    ds = tmp_path / "ds"
    shutil.copytree(tiny_clean, ds)
    with pytest.raises(RunError, match="lies inside the dataset"):
        run_pipeline(ds, ds / "results", until="ingest")
    assert not (ds / "results").exists()
    assert default_out("..") == Path("reports") / "dataset"
    assert default_out("../up") == Path("reports") / "_up"
    # Same name, other folder, other content: refused without --force (was replaced).
    twin = tmp_path / "twin"
    shutil.copytree(tiny_clean, twin)
    trials = pd.read_csv(twin / "trials.csv", dtype=str)
    trials.iloc[:-1].to_csv(twin / "trials.csv", index=False)
    out = tmp_path / "out"
    run_pipeline(ds, out, until="ingest")
    with pytest.raises(RunError, match="holds the results of another dataset"):
        run_pipeline(twin, out, until="ingest")
    # The same folder, edited, is the same dataset.
    pd.read_csv(ds / "trials.csv", dtype=str).iloc[:-2].to_csv(ds / "trials.csv", index=False)
    run_pipeline(ds, out, until="ingest")
    # Default folders: the twin gets its own once the first has run there.
    monkeypatch.chdir(tmp_path)
    first = resolve_out(ds, None)
    run_pipeline(ds, first, until="ingest")
    second = resolve_out(twin, None)
    assert second != first and second.parent == first.parent
    assert resolve_out(ds, None) == first


def test_the_command_line_says_exactly_what_happened(tiny_clean: Path, tmp_path: Path) -> None:
    import re

    cli = CliRunner()
    out = tmp_path / "out"
    rec = cli.invoke(app, ["reconstruct", str(tiny_clean), "--out", str(out), "--workers", "1"])
    assert rec.exit_code == 0, rec.output
    assert "failed in simulation" not in rec.output and "reconstructed 56" in rec.output
    far = cli.invoke(app, ["predict", "--subject", f"{tiny_clean}:S01", "--target", "3.0", "0.0",
                           "0.5", "--out", str(out)])  # fmt: skip
    assert far.exit_code == 1, far.output
    assert "error: the target is out of reach: the fingertip ends" in far.output
    flags = re.search(r"flags (\S+)", far.output)
    assert flags is not None and not flags.group(1).isdigit()
    assert "TASK_ERROR" in flags.group(1)
    helps = cli.invoke(app, ["predict", "--help"])
    assert "[m]" in helps.output and "lab frame L" in helps.output
    sweep = cli.invoke(app, ["sweep", str(tiny_clean), "--set", "simulate.alpha=0,1", "--out",
                             str(tmp_path / "sw"), "--workers", "1", "--force"])  # fmt: skip
    assert sweep.exit_code == 0, sweep.output
    assert "point 1/2 simulate.alpha=0:" in sweep.output
    assert "point 2/2 simulate.alpha=1:" in sweep.output


def test_trc_times_carry_no_float_noise() -> None:
    import numpy as np

    from mocapik.export import trc_text

    time_s = 0.002 * np.arange(10) + 0.0  # 0.018000000000000002 among them
    assert repr(float(time_s[9])) != "0.018"
    text = trc_text("t", time_s, np.zeros((10, 11, 3)), 500.0)
    assert "\n10\t0.018\t" in text
    # A rate given as a numpy float is written as a number (its repr is "np.float64(500.0)").
    numpy_rate = trc_text("t", time_s, np.zeros((10, 11, 3)), np.float64(500.0))
    assert numpy_rate.splitlines()[2].startswith("500.0\t500.0\t10\t11\tm\t500.0\t")


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("sampling_hz = 100.0", "sampling_hz = 0.5"),
        ("sampling_hz = 100.0", "sampling_hz = 100.0\nsampling_rate = 50.0"),
        ('1 = "torso"', '1 = "pelvis"'),
        ("hip_point = [0.0, 0.0, 0.0]", "hip_point = [nan, 0.0, 0.0]"),
        ("rotation = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]",
         "rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]"),
    ],
    ids=["rate", "unknown-key", "segment", "nan-hip-point", "reflection"],
)  # fmt: skip
def test_every_catalogued_message_prints_verbatim(copy_of: Path, tmp_path: Path, old: str,
                                                  new: str) -> None:  # fmt: skip
    edit_toml(copy_of, old, new)
    message = stop_checked(copy_of)
    done = CliRunner().invoke(app, ["run", str(copy_of), "--out", str(tmp_path / "o"), "--quiet"])
    assert done.exit_code == 2
    printed = " ".join(done.output.split())  # the console may wrap long lines
    for line in message.splitlines():
        assert " ".join(line.split()) in printed, line


@pytest.mark.parametrize(
    ("item", "expect"),
    [
        ("simulate.alpha=-5", "[simulate].alpha must be within 0.0..100.0, got -5.0"),
        ("simulate.alpha=1e9", "[simulate].alpha must be within 0.0..100.0"),
        ("ingest.cutoff_hz=nan", "[ingest].cutoff_hz must be a finite number, got nan"),
        ("ingest.filter_order=0", "[ingest].filter_order must be within 1..10, got 0"),
        ("ingest.max_gap_s=-0.1", "[ingest].max_gap_s must be within 0.0..10.0"),
        ("simulate.substeps=true", "[simulate].substeps must be int, got bool"),
    ],
)  # fmt: skip
def test_parameters_are_checked_before_any_work(item: str, expect: str) -> None:
    from mocapik.pipeline.config import ConfigError, load_config

    with pytest.raises(ConfigError) as info:
        load_config(overrides=[item])
    assert expect in str(info.value) and f"--set {item!r}" in str(info.value)


def test_a_cutoff_above_nyquist_is_refused_before_any_work(tiny_clean: Path,
                                                           tmp_path: Path) -> None:  # fmt: skip
    done = CliRunner().invoke(app, ["run", str(tiny_clean), "--out", str(tmp_path / "o"),
                                    "--set", "ingest.cutoff_hz=80", "--quiet"])  # fmt: skip
    assert done.exit_code == 2
    assert ("ingest.cutoff_hz = 80 Hz is not below this dataset's Nyquist frequency 50 Hz"
            in " ".join(done.output.split()))  # fmt: skip
    assert not (tmp_path / "o" / ".cache").exists()


def test_predict_keeps_its_files_inside_out(tiny_clean: Path, tmp_path: Path) -> None:
    out = tmp_path / "a" / "out"
    args = ["predict", "--subject", f"{tiny_clean}:../../../evil", "--target", "0.4", "-0.3",
            "0.5", "--out", str(out)]  # fmt: skip
    done = CliRunner().invoke(app, args)
    assert done.exit_code == 2
    assert "no reconstructed trials of subject '../../../evil'" in done.output
    assert not [p for p in tmp_path.rglob("*evil*")]
    from mocapik.sweep import _label

    assert "/" not in _label({"simulate.projection": "../../x"})


def test_every_repair_is_in_repairs_csv_and_the_report(tiny_realistic: Path,
                                                       tmp_path: Path) -> None:  # fmt: skip
    from mocapik.pipeline.runner import run_pipeline

    result = run_pipeline(tiny_realistic, tmp_path / "out")
    repairs = pd.read_csv(tmp_path / "out" / "tables" / "repairs.csv")
    assert list(repairs.columns) == ["subject_id", "trial_id", "sensor", "kind", "count",
                                     "seconds"]  # fmt: skip
    assert {"flips_undone", "gaps_filled", "duplicates_dropped"} <= set(repairs.kind)
    gaps = repairs[repairs.kind == "gaps_filled"]
    assert (gaps.seconds > 0).all() and (gaps.seconds < 0.1 * gaps["count"]).all()
    assert (repairs["count"] >= 1).all()
    kept = pd.read_csv(tmp_path / "out" / "data" / "trials.csv")
    repaired = set(zip(repairs.subject_id, repairs.trial_id, strict=True))
    assert repaired <= set(zip(kept.subject_id, kept.trial_id, strict=True))
    assert result.report is not None and "<h3>Repairs (repairs.csv)</h3>" in (
        result.report.read_text())


def test_fixed_weights_skip_the_regression(tiny_clean: Path, tmp_path: Path) -> None:
    import numpy as np

    from mocapik.pipeline.config import load_config
    from mocapik.pipeline.runner import load_stage, run_pipeline

    config = load_config(overrides=["weights.manual=fixed", "weights.visual=fixed"])
    out = tmp_path / "out"
    run_pipeline(tiny_clean, out, config, until="weights")
    table = pd.read_csv(out / "tables" / "visual_weights.csv")
    assert table.note.str.contains("no regression").all()
    assert (table[[c for c in table.columns if c.startswith("coef_")
                   and c != "coef_intercept"]] == 0).all().all()  # fmt: skip
    w = load_stage(tiny_clean, out, "weights", config).weights
    fixed = np.asarray(config["weights"]["fixed"])
    np.testing.assert_allclose(w, np.broadcast_to(fixed, w.shape), rtol=1e-12)


def test_a_long_gap_outside_the_movement_window_does_not_sink_the_trial(
        tmp_path: Path) -> None:  # fmt: skip
    from mocapik.ingest.load import ingest
    from mocapik.synth import SynthOptions, generate, write_dataset

    root = tmp_path / "gap"  # tracker noise: a still sensor's samples are not repeats
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=3)), root)
    truth = pd.read_csv(root / "truth" / "trials.csv").set_index(["subject_id", "trial_id"])
    onset, offset = truth.loc[("S01", "T001"), ["onset_s", "offset_s"]]
    path = root / "raw" / "S01" / "T001.csv"
    raw = pd.read_csv(path)
    # Bird 2 drops out for 0.1 s in the rest before the movement (more than ingest.max_gap_s
    # fills), ending more than the 0.25 s margin before the onset.
    out = (raw["bird"] == 2) & (raw["time_s"] > 0.015) & (raw["time_s"] < onset - 0.27)
    assert out.sum() >= 8
    raw[~out].to_csv(path, index=False)
    # No window in trials.csv: it is detected on the fingertip path of a provisional cleaning
    # that fills the gap, and the gap lies outside it.
    ing = ingest(root)
    assert not [p for p in ing.problems if p.trial_id == "T001"]
    trial = next(t for t in ing.trials if t.trial_id == "T001")
    assert "outside_window_dropped" in [getattr(n, "kind", "") for n in trial.poses.notes]
    assert trial.poses.time_s[0] > onset - 0.27 - 0.25  # the rest before the gap's end: gone
    assert abs(trial.onset_s - onset) < 0.1 and abs(trial.offset_s - offset) < 0.15
    # With the movement window given in trials.csv, the same.
    trials = pd.read_csv(root / "trials.csv")
    trials["onset_s"], trials["offset_s"] = float("nan"), float("nan")  # detected, but T001's
    first = trials.index[(trials["subject_id"] == "S01") & (trials["trial_id"] == "T001")][0]
    trials.loc[first, ["onset_s", "offset_s"]] = [onset, offset]
    trials.to_csv(root / "trials.csv", index=False)
    ing = ingest(root)
    assert not [p for p in ing.problems if p.trial_id == "T001"]
    trial = next(t for t in ing.trials if t.trial_id == "T001")
    kinds = [getattr(n, "kind", "") for n in trial.poses.notes]
    assert "outside_window_dropped" in kinds
    assert trial.poses.time_s[0] >= onset - 0.25 - 0.011


def test_a_long_gap_inside_the_detected_movement_window_sets_the_trial_aside(
        tmp_path: Path) -> None:  # fmt: skip
    from mocapik.ingest.load import ingest
    from mocapik.synth import SynthOptions, generate, write_dataset

    root = tmp_path / "gap"
    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=3)), root)
    truth = pd.read_csv(root / "truth" / "trials.csv").set_index(["subject_id", "trial_id"])
    onset, offset = truth.loc[("S01", "T001"), ["onset_s", "offset_s"]]
    path = root / "raw" / "S01" / "T001.csv"
    raw = pd.read_csv(path)
    middle = (onset + offset) / 2
    out = (raw["bird"] == 3) & (raw["time_s"] > middle - 0.05) & (raw["time_s"] < middle + 0.05)
    raw[~out].to_csv(path, index=False)
    ing = ingest(root)
    mine = [p for p in ing.problems if p.trial_id == "T001"]
    assert len(mine) == 1 and "longer than the 0.050 s ingest.max_gap_s fills" in mine[0].message
