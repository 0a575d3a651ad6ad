"""The dataset hash's memo: a rerun reads no unchanged file, and misses no changed one."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

from mocapik.pipeline import cache
from mocapik.pipeline.cache import dataset_hash


@pytest.fixture(autouse=True)
def _settled(monkeypatch: pytest.MonkeyPatch) -> None:
    """Files count as settled at once (a run waits 2 s after a file's last change)."""
    monkeypatch.setattr(cache, "SETTLE_S", -1.0)


def _dataset(root: Path) -> Path:
    (root / "raw" / "S1").mkdir(parents=True)
    (root / "dataset.toml").write_text('name = "x"\n')
    for k in range(3):
        (root / "raw" / "S1" / f"T{k}.csv").write_text(f"time_s,bird\n0.0,{k}\n")
    old = time.time() - 60.0
    for p in root.rglob("*"):
        os.utime(p, (old, old))
    return root


def test_a_file_changed_a_moment_ago_is_not_memoised(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cache, "SETTLE_S", 2.0)
    root, memo = _dataset(tmp_path / "ds"), tmp_path / "memo.json"
    assert dataset_hash(root, memo) == dataset_hash(root)  # change times are now (utime)
    assert not memo.exists() or json.loads(memo.read_text()) == {}


def test_the_memo_gives_the_same_hash_without_reading(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    root, memo = _dataset(tmp_path / "ds"), tmp_path / "memo.json"
    plain = dataset_hash(root)
    assert dataset_hash(root, memo) == plain
    assert len(json.loads(memo.read_text())) == 4  # dataset.toml and the three raw files

    def no_reading(path: Path) -> str:
        raise AssertionError(f"{path} was read again")

    monkeypatch.setattr(cache, "file_sha256", no_reading)
    assert dataset_hash(root, memo) == plain


def test_a_change_that_keeps_size_and_time_is_still_seen(tmp_path: Path) -> None:
    root, memo = _dataset(tmp_path / "ds"), tmp_path / "memo.json"
    before = dataset_hash(root, memo)
    path = root / "raw" / "S1" / "T1.csv"
    st = path.stat()
    path.write_text(path.read_text().replace(",1", ",7"))  # the same size
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))  # and the modification time put back
    after = dataset_hash(root, memo)
    assert after != before and after == dataset_hash(root)
    assert after[1]["raw/S1/T1.csv"] != before[1]["raw/S1/T1.csv"]


def test_a_broken_memo_is_ignored(tmp_path: Path) -> None:
    root, memo = _dataset(tmp_path / "ds"), tmp_path / "memo.json"
    memo.write_text("{not json")
    assert dataset_hash(root, memo) == dataset_hash(root)
    assert json.loads(memo.read_text())  # rewritten
