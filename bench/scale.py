"""Benchmark: growth with dataset size and speed-up with workers (issue 8).

    python bench/scale.py --json OUT.json [--sizes 10,30,100]

Generates synthetic datasets of 10, 30 and 100 subjects (28 targets x 3 repetitions each; not
timed) and times `mocapik run` on each in a fresh process (``seconds_<n>``, peak resident
memory ``peak_rss_mb_<n>``), then the 10-subject run with 1 and with 2 workers
(``speedup_2_workers``). The numba cache is warmed first so compilation is not counted.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mocapik.synth import SynthOptions, generate, write_dataset

CODE = ("import sys; from mocapik.cli.main import app; "
        "sys.argv=['mocapik','run',sys.argv[1],'--out',sys.argv[2],'--quiet','--workers',"
        "sys.argv[3]]; app()")  # fmt: skip
TARGETS = {"time_per_trial_ratio_100_over_10": ("<=", 1.1), "peak_rss_mb_100": ("<", 2048.0),
           "speedup_2_workers": (">=", 1.7)}  # fmt: skip


def _run(dataset: Path, out: Path, workers: int) -> tuple[float, float]:
    """Wall seconds and peak RSS [MB] of one `mocapik run` in a child process."""
    start = time.perf_counter()
    wrapper = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]); "
               "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); "
               "sys.exit(r.returncode)")  # fmt: skip
    child = subprocess.run([sys.executable, "-c", wrapper, sys.executable, "-c", CODE,
                            str(dataset), str(out), str(workers)], capture_output=True,
                           text=True, check=False)  # fmt: skip
    seconds = time.perf_counter() - start
    if child.returncode != 0:
        raise SystemExit(f"mocapik run failed:\n{child.stderr}")
    rss_kb = float(child.stdout.strip().splitlines()[-1])
    return seconds, rss_kb / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--sizes", default="10,30,100")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    work = Path(tempfile.mkdtemp(prefix="mocapik-scale-"))
    figures: dict[str, object] = {"machine": platform.platform()}
    try:
        for n in sizes:
            write_dataset(generate(SynthOptions(subjects=n, seed=7)), work / f"ds{n}")
        _run(work / f"ds{sizes[0]}", work / "warm", 2)  # numba cache, file cache
        for n in sizes:
            seconds, rss = _run(work / f"ds{n}", work / f"out{n}", 2)
            figures[f"seconds_{n}"] = seconds
            figures[f"peak_rss_mb_{n}"] = rss
            figures[f"ms_per_trial_{n}"] = seconds / (n * 84) * 1000
            print(f"{n:4d} subjects: {seconds:7.1f} s, peak {rss:7.0f} MB", flush=True)
        if 10 in sizes and 100 in sizes:
            figures["time_per_trial_ratio_100_over_10"] = (
                figures["ms_per_trial_100"] / figures["ms_per_trial_10"]  # type: ignore[operator]
            )
        one, _ = _run(work / f"ds{sizes[0]}", work / "w1", 1)
        two, _ = _run(work / f"ds{sizes[0]}", work / "w2", 2)
        figures["seconds_1_worker"] = one
        figures["seconds_2_workers"] = two
        figures["speedup_2_workers"] = one / two
    finally:
        shutil.rmtree(work, ignore_errors=True)
    for key, value in figures.items():
        target = TARGETS.get(key)
        mark = f"   (target {target[0]} {target[1]})" if target else ""
        print(f"{key:34s} {value}{mark}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")


if __name__ == "__main__":
    main()
