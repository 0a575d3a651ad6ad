"""What every benchmark script shares: printing figures against targets, and timing a
`mocapik run` in a fresh process (with that process's own peak memory)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

Targets = dict[str, tuple[str, float]]

# What the `mocapik` console script runs (its entry point), with the arguments of one run.
_RUN = ("import sys; from mocapik.cli.main import entry; "
        "sys.argv = ['mocapik', 'run', sys.argv[1], '--out', sys.argv[2], '--quiet', "
        "*sys.argv[3:]]; entry()")  # fmt: skip


# A small launcher times the run and reads its peak memory. The benchmark process itself can
# hold gigabytes (the synthetic datasets): a child forked from it starts with that resident
# set, and Linux keeps the high-water mark across exec, so the run is started from here.
_LAUNCH = ("import resource, subprocess, sys, time; t = time.perf_counter(); "
           "r = subprocess.run(sys.argv[1:]); s = time.perf_counter() - t; "
           "print(s, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); "
           "sys.exit(r.returncode)")  # fmt: skip


def run_mocapik(dataset: Path, out: Path, workers: int | None = None,
                env: dict[str, str] | None = None) -> tuple[float, float]:  # fmt: skip
    """Wall seconds and peak resident memory [MB] of one `mocapik run` in a new process.

    Both are measured by the launcher around the run alone (not the launcher's own start-up);
    the memory is the largest resident set of the run's processes (its workers included).
    ``env``: variables set for the run (``NUMBA_CACHE_DIR``, say).
    """
    extra = ["--workers", str(workers)] if workers is not None else []
    child = subprocess.run([sys.executable, "-c", _LAUNCH, sys.executable, "-c", _RUN,
                            str(dataset), str(out), *extra], capture_output=True, text=True,
                           check=False, env={**os.environ, **(env or {})})  # fmt: skip
    if child.returncode != 0:
        raise SystemExit(f"mocapik run failed:\n{child.stderr}")
    seconds, rss_kib = child.stdout.strip().splitlines()[-1].split()
    return float(seconds), float(rss_kib) / 1024.0


def report(figures: dict[str, object], targets: Targets, json_path: Path | None) -> None:
    """Print each figure (with its target, if any) and write them as JSON if asked."""
    width = max(len(k) for k in figures) + 2
    for key, value in figures.items():
        target = targets.get(key)
        mark = f"   (target {target[0]} {target[1]})" if target else ""
        print(f"{key:{width}s} {value}{mark}")
    if json_path:
        doc = {**figures, "targets": {k: list(t) for k, t in targets.items()}}
        json_path.write_text(json.dumps(doc, indent=2) + "\n")
