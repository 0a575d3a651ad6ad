"""Raw files read ahead of the ingest workers, and the forked call behind it (issue 8)."""

from __future__ import annotations

import dataclasses
import os
import shutil
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from mocapik.ingest.metadata import read_dataset
from mocapik.ingest.prefetch import (
    STOP,
    ReadAhead,
    read_ahead,
    records_name,
    take_dataset,
    take_records,
)
from mocapik.ingest.records import read_records
from mocapik.parallel import ExecutionError, Forked


@pytest.fixture()
def dataset(tmp_path: Path, tiny_realistic: Path) -> Path:
    out = tmp_path / "ds"
    shutil.copytree(tiny_realistic, out)
    return out


def _listed(root: Path) -> list[str]:
    trials = read_dataset(root).trials
    return [str(f) for f in trials.sort_values("subject_id", kind="stable")["file"]]


def test_records_read_ahead_are_the_ones_a_worker_reads(dataset: Path, tmp_path: Path) -> None:
    files = _listed(dataset)
    (dataset / files[3]).write_text("")  # unreadable: left to its worker, which reports it
    folder = tmp_path / "ahead"
    folder.mkdir()
    assert read_ahead(dataset, folder) == len(files) - 1
    want = read_dataset(dataset)
    ahead = take_dataset(folder)  # the metadata too, as read and checked here
    assert ahead is not None and take_dataset(folder) is None
    np.testing.assert_equal(dataclasses.asdict(ahead.spec), dataclasses.asdict(want.spec))
    assert ahead.problems == want.problems
    for table in ("subjects", "landmarks", "trials"):
        assert getattr(ahead, table).equals(getattr(want, table)), table
    spec = want.spec
    for file in files:
        if file == files[3]:
            assert take_records(folder, file) is None
            continue
        rows, notes = take_records(folder, file)
        want_rows, want_notes = read_records(spec.root / file, spec)
        np.testing.assert_array_equal(rows, want_rows)  # NaN where the file has dropouts
        assert notes == want_notes
        assert take_records(folder, file) is None  # taken: removed
    assert os.listdir(folder) == []


def test_read_ahead_stops_and_waits_for_the_workers(dataset: Path, tmp_path: Path) -> None:
    folder = tmp_path / "ahead"
    folder.mkdir()
    (folder / STOP).touch()
    assert read_ahead(dataset, folder) == 0
    assert take_dataset(folder) is not None  # the metadata is left before any file is read
    (folder / STOP).unlink()
    files = _listed(dataset)
    done: list[int] = []
    helper = threading.Thread(target=lambda: done.append(read_ahead(dataset, folder, 8, 8)))
    helper.start()
    deadline = time.monotonic() + 30
    while take_dataset(folder) is None and time.monotonic() < deadline:  # as the ingest does
        time.sleep(0.01)
    while len(os.listdir(folder)) < 16 and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.3)
    assert sorted(os.listdir(folder)) == sorted(records_name(f) for f in files[:16])  # waits
    for file in files[:12]:  # a worker takes some: it goes on
        assert take_records(folder, file) is not None
    while len(os.listdir(folder)) < 8 + 4 and time.monotonic() < deadline:
        time.sleep(0.01)
    (folder / STOP).touch()
    helper.join(30)
    assert not helper.is_alive() and 16 < done[0] < len(files)


def test_read_ahead_process_leaves_nothing_behind(dataset: Path) -> None:
    ahead = ReadAhead(dataset)
    folder = ahead.folder
    assert folder.is_dir()
    ahead.stop()
    assert not folder.exists()


def _fails() -> None:
    raise ValueError("no such trial")


def _dies() -> None:
    os._exit(3)


def test_forked_call_returns_raises_or_says_it_died() -> None:
    assert Forked(sum, [1, 2, 3]).result() == 6
    with pytest.raises(ValueError, match="no such trial"):
        Forked(_fails).result()
    with pytest.raises(ExecutionError, match=r"_dies ended without a result \(exit code 3\)"):
        Forked(_dies).result()
    job = Forked(sum, [4])
    assert job.result() == job.result() == 4  # asked twice: the same answer


def test_a_run_without_a_scratch_folder_reads_the_files_itself(
    dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import tempfile

    from mocapik.ingest import ingest
    from mocapik.parallel import Execution
    from mocapik.pipeline.runner import load_stage, run_pipeline

    def full(*args: object, **kwargs: object) -> str:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(tempfile, "mkdtemp", full)
    out = tmp_path / "out"
    result = run_pipeline(dataset, out, until="ingest", execution=Execution(workers=2))
    assert result.stages_run == ["ingest"]
    assert "no read-ahead: [Errno 28] No space left on device" in (out / "run.log").read_text()
    manifest = load_stage(dataset, out, "ingest")
    assert [p.message for p in manifest.problems] == [p.message for p in ingest(dataset).problems]
