"""Reliability (issue 7): crashes, kills, disk faults, fuzzed input, read-only raw data."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mocapik.ingest.load import ingest
from mocapik.ingest.problems import IngestError
from mocapik.pipeline.runner import RunError, run_pipeline

TABLES = ("table2_rms.csv", "table3_end_posture.csv", "anova.csv", "trial_errors.csv",
          "visual_weights.csv", "quarantine.csv")  # fmt: skip


@pytest.fixture(scope="module")
def dataset(small_realistic: Path) -> Path:
    return small_realistic


@pytest.fixture(scope="module")
def reference(small_reference: Path) -> Path:
    return small_reference


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _tree_hashes(root: Path) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): _digest(p) for p in sorted(root.rglob("*"))
            if p.is_file()}  # fmt: skip


def _assert_nothing_looks_finished_unless_it_is(out: Path) -> None:
    prov = out / "provenance.json"
    if not prov.is_file():
        return
    doc = json.loads(prov.read_text())
    for rel, digest in doc["outputs"].items():
        assert _digest(out / rel) == digest, rel


# Where each kill lands: this long after the run's log shows the line (a stage begun, or the
# last one done, before provenance.json is written). Each run resumes the one killed before it,
# so the kills fall in ingest, the statistics, the report and after it, and a resumed run is
# killed as a fresh one is.
KILL_AFTER_LOG_LINE = (("stage ingest: running", 0.5), ("stage statistics: running", 0.5),
                       ("stage report: running", 1.0), ("stage report: done", 0.0))  # fmt: skip
FIXTURE_OK = [HealthCheck.function_scoped_fixture]  # each example copies into its own folder


def _processes_of(out: Path) -> list[int]:
    """Processes whose command line names ``out`` (a run and the workers it forked)."""
    found = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                cmdline = (proc / "cmdline").read_bytes()
            except OSError:  # ended meanwhile
                continue
            if str(out).encode() in cmdline.split(b"\0"):
                found.append(int(proc.name))
    return found


def _run_killed_after(code: str, dataset: Path, out: Path, line: str, delay_s: float) -> bool:
    """Run ``code`` on ``dataset`` into ``out``; SIGKILL its main process ``delay_s`` after its
    run.log shows ``line``. False if it ended first (then it must have succeeded)."""
    log = out / "run.log"
    start = log.stat().st_size if log.exists() else 0  # the log is appended to by each run
    child = subprocess.Popen([sys.executable, "-c", code, str(dataset), str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 120.0
    while child.poll() is None and time.monotonic() < deadline:
        if log.exists() and line.encode() in log.read_bytes()[start:]:
            time.sleep(delay_s)
            break
        time.sleep(0.02)
    killed = child.poll() is None
    if killed:
        os.kill(child.pid, signal.SIGKILL)  # the main process only
    child.wait()
    assert killed or child.returncode == 0, f"the run ended with {child.returncode} before {line!r}"
    return killed


def test_killed_runs_finish_byte_identical(dataset: Path, reference: Path, tmp_path: Path) -> None:
    """SIGKILL the main process of a 2-worker `mocapik run` at several moments, as the OOM killer
    or a closed terminal does, each run resuming the one killed before it: no worker is left
    behind, nothing looks finished that is not, the lock is free, and the last run's tables
    equal an uninterrupted run's."""
    code = ("import sys; from mocapik.cli.main import app; "
            "sys.argv = ['mocapik', 'run', sys.argv[1], '--out', sys.argv[2], '--quiet', "
            "'--workers', '2']; app()")  # fmt: skip
    out = tmp_path / "run"
    killed_at = []
    for line, delay in KILL_AFTER_LOG_LINE:
        if _run_killed_after(code, dataset, out, line, delay):
            killed_at.append(line)
        deadline = time.monotonic() + 5.0
        while _processes_of(out) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _processes_of(out) == [], f"processes left behind after a kill at {line!r}"
        if out.exists():
            _assert_nothing_looks_finished_unless_it_is(out)
    run_pipeline(dataset, out)
    for name in TABLES:
        assert _digest(out / "tables" / name) == _digest(reference / "tables" / name), name
    assert len(killed_at) >= 3, f"the runs ended before most kill points: killed at {killed_at}"


def test_raw_input_is_never_modified(dataset: Path, reference: Path, tmp_path: Path) -> None:
    before = _tree_hashes(dataset)
    shutil.copytree(reference, tmp_path / "out")
    run_pipeline(dataset, tmp_path / "out")  # a cached rerun reads everything again
    assert _tree_hashes(dataset) == before


def test_disk_full_mid_run_leaves_nothing_that_looks_complete(
    dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import errno

    import mocapik.pipeline.outputs as runner

    real, real_file = runner.write_bytes_atomic, runner.write_file_atomic
    calls = {"n": 0}

    def full_disk(path: Path) -> None:  # the fourth output written, whichever way
        calls["n"] += 1
        if calls["n"] == 4:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))

    def failing(path: Path, data: bytes) -> None:
        full_disk(path)
        real(path, data)

    def failing_file(path: Path, write: Any) -> str:
        full_disk(path)
        return real_file(path, write)

    monkeypatch.setattr(runner, "write_bytes_atomic", failing)
    monkeypatch.setattr(runner, "write_file_atomic", failing_file)
    out = tmp_path / "full"
    with pytest.raises(OSError, match="No space left"):
        run_pipeline(dataset, out)
    assert not (out / "provenance.json").exists()
    assert not list(out.rglob("*.tmp"))
    monkeypatch.setattr(runner, "write_bytes_atomic", real)
    monkeypatch.setattr(runner, "write_file_atomic", real_file)
    run_pipeline(dataset, out)  # the next run completes from the cache
    _assert_nothing_looks_finished_unless_it_is(out)


def test_out_that_is_a_file_is_refused(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "file"
    out.write_text("not a folder")
    with pytest.raises((RunError, OSError)):
        run_pipeline(dataset, out)


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


@settings(max_examples=25, deadline=None, suppress_health_check=FIXTURE_OK)
@given(
    cuts=st.lists(st.integers(min_value=0, max_value=20000), max_size=3),
    junk=st.lists(st.text(min_size=1, max_size=12), max_size=3),
    scale=st.sampled_from([1.0, -1.0, 1e6, 0.0]),
)
def test_fuzzed_raw_file_is_accepted_or_set_aside(
    dataset: Path, tmp_path: Path, cuts: list[int], junk: list[str], scale: float
) -> None:
    work = tmp_path / f"fz{abs(hash((tuple(cuts), tuple(junk), scale))) % 10**9}"
    _copy(dataset, work)
    raw = sorted((work / "raw").rglob("*.csv"))[3]
    text = raw.read_text()
    lines = text.split("\n")
    body = lines[1:]
    for c in cuts:  # delete, duplicate or corrupt lines
        if body:
            i = c % len(body)
            body[i] = body[i][: c % (len(body[i]) + 1)]
    for k, j in enumerate(junk):
        body.insert((k * 37) % (len(body) + 1), j)
    if scale != 1.0 and len(body) > 5:
        f = body[5].split(",")
        if len(f) == 8:
            f[2] = repr(float(f[2] or 0) * scale)
            body[5] = ",".join(f)
    raw.write_text("\n".join([lines[0], *body]))
    try:
        result = ingest(work)
    except IngestError as exc:
        assert "raw/" in str(exc) or "dataset" in str(exc)
        return
    for trial in result.trials:
        assert np.all(np.isfinite(trial.landmarks_m))
    reasons = [str(p) for p in result.problems]
    rel = raw.relative_to(work).as_posix()
    kept = any(t.poses.time_s.size and f"raw/{t.subject_id}/{t.trial_id}.csv" == rel
               for t in result.trials)  # fmt: skip
    assert kept or any(rel in r for r in reasons)


@settings(max_examples=25, deadline=None, suppress_health_check=FIXTURE_OK)
@given(edit=st.text(max_size=40), where=st.integers(min_value=0, max_value=2000))
def test_fuzzed_dataset_toml_is_accepted_or_a_clear_error(
    dataset: Path, tmp_path: Path, edit: str, where: int
) -> None:
    work = tmp_path / f"tz{abs(hash((edit, where))) % 10**9}"
    _copy(dataset, work)
    toml = (work / "dataset.toml").read_text()
    i = where % (len(toml) + 1)
    (work / "dataset.toml").write_text(toml[:i] + edit + toml[i + len(edit) // 2 :])
    try:
        result = ingest(work)
    except IngestError as exc:
        assert str(exc).startswith("the dataset cannot be used")
        return
    for trial in result.trials:
        assert np.all(np.isfinite(trial.landmarks_m))
