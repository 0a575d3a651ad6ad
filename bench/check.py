"""Benchmark: `mocapik check` on the paper-size built-in dataset (issue 35).

    python bench/check.py --json OUT.json [--repeats 5]

``mocapik check`` (a fresh process, as a user runs it: the interpreter's start and the CLI's
imports included) on the built-in dataset (840 reaches and 10 static trials: ``files``),
already generated and not timed: the full check (every raw file read and cleaned by the
run's own ingest, on every core) and ``--quick`` (the tables and dataset.toml only),
``--repeats`` times interleaved; medians.
``seconds_check_one_worker``: the full check on one process (``--workers 1``), the work the
cores share. ``seconds_init``: ``mocapik init`` on the same dataset's raw folder (a new
process, into a new folder), interleaved with the checks; a figure, no target.
"""

from __future__ import annotations

import argparse
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
from _common import report

from mocapik.synth.builtin import builtin_dataset

TARGETS = {"seconds_check": ("<", 1.0)}


def _mocapik(*args: str) -> float:
    """Wall seconds of one `mocapik ARGS` in a new process (it must exit 0)."""
    start = time.perf_counter()
    child = subprocess.run([sys.executable, "-m", "mocapik", *args], capture_output=True,
                           text=True, check=False)  # fmt: skip
    seconds = time.perf_counter() - start
    if child.returncode != 0:
        raise SystemExit(f"mocapik {args[0]} failed:\n{child.stdout}\n{child.stderr}")
    return seconds


def _check(dataset: Path, *extra: str) -> float:
    """Wall seconds of one `mocapik check` in a new process (it must find no problem)."""
    return _mocapik("check", str(dataset), *extra)


def _init(raw: Path, out: Path) -> float:
    """Wall seconds of one `mocapik init RAW --out OUT` in a new process (OUT removed after)."""
    try:
        return _mocapik("init", str(raw), "--out", str(out))
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved runs (medians)")
    args = parser.parse_args()
    dataset = builtin_dataset()
    _check(dataset)  # the page cache warm, as for a user's second look
    full, quick, one, init = [], [], [], []
    with tempfile.TemporaryDirectory(prefix="mocapik-bench-init-") as tmp:
        for _ in range(args.repeats):
            full.append(_check(dataset))
            quick.append(_check(dataset, "--quick"))
            one.append(_check(dataset, "--workers", "1"))
            init.append(_init(dataset / "raw", Path(tmp) / "dataset"))
    figures: dict[str, object] = {
        "files": len(pd.read_csv(dataset / "trials.csv")),
        "seconds_check": statistics.median(full),
        "seconds_check_runs": [round(v, 2) for v in full],
        "seconds_check_quick": statistics.median(quick),
        "seconds_check_one_worker": statistics.median(one),
        "seconds_init": statistics.median(init),
        "seconds_init_runs": [round(v, 2) for v in init],
        "machine": platform.platform(),
    }
    report(figures, TARGETS, args.json)


if __name__ == "__main__":
    main()
