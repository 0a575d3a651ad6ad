"""What every benchmark script shares: printing figures against targets, and timing a
`mocapik run` in a fresh process (with that process's own peak memory)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

Targets = dict[str, tuple[str, float]]

# What the `mocapik` console script runs (its entry point), with the arguments of one run.
_RUN = ("import sys; from mocapik.cli.main import entry; "
        "sys.argv = ['mocapik', 'run', sys.argv[1], '--out', sys.argv[2], '--quiet', "
        "*sys.argv[3:]]; entry()")  # fmt: skip


def run_mocapik(dataset: Path, out: Path, workers: int | None = None) -> tuple[float, float]:
    """Wall seconds and peak resident memory [MB] of one `mocapik run` in a new process.

    The child is reaped with ``os.wait4``, which gives its own usage (its workers included:
    the largest resident set of any of them) without a wrapper process, whose start-up would
    be timed too.
    """
    extra = ["--workers", str(workers)] if workers is not None else []
    with tempfile.TemporaryFile() as err:
        start = time.perf_counter()
        child = subprocess.Popen([sys.executable, "-c", _RUN, str(dataset), str(out), *extra],
                                 stdout=subprocess.DEVNULL, stderr=err)  # fmt: skip
        _, status, usage = os.wait4(child.pid, 0)
        seconds = time.perf_counter() - start
        child.returncode = os.waitstatus_to_exitcode(status)
        if child.returncode != 0:
            err.seek(0)
            raise SystemExit(f"mocapik run failed:\n{err.read().decode(errors='replace')}")
    return seconds, usage.ru_maxrss / 1024.0  # [KiB] on Linux


def report(figures: dict[str, object], targets: Targets, json_path: Path | None) -> None:
    """Print each figure (with its target, if any) and write them as JSON if asked."""
    width = max(len(k) for k in figures) + 2
    for key, value in figures.items():
        target = targets.get(key)
        mark = f"   (target {target[0]} {target[1]})" if target else ""
        print(f"{key:{width}s} {value}{mark}")
    if json_path:
        json_path.write_text(json.dumps(figures, indent=2) + "\n")
