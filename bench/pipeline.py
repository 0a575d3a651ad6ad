"""Benchmark: `mocapik run` on the paper-size synthetic dataset (issue 6).

    python bench/pipeline.py --json OUT.json

Runs ``mocapik run`` (a fresh process, the built-in dataset of 840 trials, already generated
and not timed) into a new output folder, then again with nothing changed. Reports seconds per
stage (from provenance.json), ``seconds_total`` (wall clock of the cold run),
``seconds_cached_rerun`` and ``peak_rss_mb`` (the cold run's peak resident memory).
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mocapik.synth.builtin import builtin_dataset

TARGETS = {"seconds_total": ("<", 20.0), "peak_rss_mb": ("<", 1024.0),
           "seconds_cached_rerun": ("<", 2.0)}  # fmt: skip


def _run(dataset: Path, out: Path) -> tuple[float, float]:
    """Wall seconds and peak RSS [MB] of one `mocapik run` in a child process."""
    code = ("import sys; from mocapik.cli.main import app; "
            "sys.argv=['mocapik','run',sys.argv[1],'--out',sys.argv[2],'--quiet']; "
            "app()")  # fmt: skip
    start = time.perf_counter()
    child = subprocess.run([sys.executable, "-c", code, str(dataset), str(out)], check=False,
                           capture_output=True, text=True)  # fmt: skip
    seconds = time.perf_counter() - start
    if child.returncode != 0:
        raise SystemExit(f"mocapik run failed:\n{child.stderr}")
    rss_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    return seconds, rss_mb


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    args = parser.parse_args()
    dataset = builtin_dataset()
    work = Path(tempfile.mkdtemp(prefix="mocapik-bench-"))
    try:
        # Warm the numba cache in a throw-away run so the cold run measures mocapik, not LLVM.
        _run(dataset, work / "warm")
        cold_s, rss = _run(dataset, work / "out")
        cached_s, _ = _run(dataset, work / "out")
        prov = json.loads((work / "out" / "provenance.json").read_text())
    finally:
        shutil.rmtree(work, ignore_errors=True)
    figures: dict[str, object] = {
        "trials": prov["counts"]["trials_listed"],
        "seconds_total": cold_s,
        "seconds_in_stages": prov["seconds"].get("total"),
        **{f"seconds_{k}": v for k, v in prov["seconds"].items() if k != "total"},
        "seconds_cached_rerun": cached_s,
        "peak_rss_mb": rss,
        "machine": platform.platform(),
    }
    for key, value in figures.items():
        target = TARGETS.get(key)
        mark = f"   (target {target[0]} {target[1]})" if target else ""
        print(f"{key:28s} {value}{mark}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")


if __name__ == "__main__":
    main()
