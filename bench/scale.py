"""Benchmark: growth with dataset size and the speed-up of a second worker.

    python bench/scale.py --json OUT.json [--sizes 10,30,100,300] [--repeats 3]

Generates synthetic datasets of 10, 30, 100 and 300 subjects (28 targets x 3 repetitions each; not
timed), warms the numba cache, then times `mocapik run` on each size in a fresh process with 1
and with 2 workers, in turns, ``--repeats`` times each. Every figure is a median of those
interleaved runs: ``seconds_<n>_1_worker``, ``seconds_<n>_2_workers``,
``speedup_2_workers_<n>`` (the medians' ratio; ``speedup_2_workers`` is the one at the first
size, start-up included), ``peak_rss_mb_<n>`` (the largest of the 2-worker runs, workers
included), ``ms_per_trial_<n>`` (2 workers, the default on this machine) and
``peak_rss_ratio_<n>_over_10`` (how the memory a run holds grows with the study).
"""

from __future__ import annotations

import argparse
import platform
import shutil
import statistics
import tempfile
from pathlib import Path

from _common import report, run_mocapik

from mocapik.synth import SynthOptions, generate, write_dataset

TARGETS = {"speedup_2_workers_100": (">=", 1.6), "time_per_trial_ratio_100_over_10": ("<=", 1.1),
           "peak_rss_mb_100": ("<", 1200.0), "peak_rss_ratio_100_over_10": ("<=", 1.5)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--sizes", default="10,30,100,300")
    parser.add_argument("--repeats", type=int, default=3,
                        help="runs with 1 and with 2 workers at each size, in turns")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    work = Path(tempfile.mkdtemp(prefix="mocapik-scale-"))
    figures: dict[str, object] = {"machine": platform.platform(), "repeats": args.repeats}
    try:
        for n in sizes:
            write_dataset(generate(SynthOptions(subjects=n, seed=7)), work / f"ds{n}")
        run_mocapik(work / f"ds{sizes[0]}", work / "warm", 2)  # numba cache, file cache
        for n in sizes:
            seconds: dict[int, list[float]] = {1: [], 2: []}
            rss: list[float] = []
            for k in range(args.repeats):
                for w in (1, 2):
                    s, mb = run_mocapik(work / f"ds{n}", work / f"out{n}_w{w}_{k}", w)
                    seconds[w].append(s)
                    if w == 2:
                        rss.append(mb)
                    shutil.rmtree(work / f"out{n}_w{w}_{k}", ignore_errors=True)
            one, two = statistics.median(seconds[1]), statistics.median(seconds[2])
            figures[f"seconds_{n}_1_worker"] = one
            figures[f"seconds_{n}_2_workers"] = two
            figures[f"speedup_2_workers_{n}"] = one / two
            figures[f"peak_rss_mb_{n}"] = max(rss)
            figures[f"ms_per_trial_{n}"] = two / (n * 84) * 1000
            figures[f"seconds_{n}_runs"] = {str(w): [round(t, 2) for t in seconds[w]]
                                            for w in (1, 2)}  # fmt: skip
            print(f"{n:4d} subjects: {one:7.1f} s / {two:7.1f} s (1 / 2 workers), "
                  f"peak {max(rss):7.0f} MB", flush=True)  # fmt: skip
        figures["speedup_2_workers"] = figures[f"speedup_2_workers_{sizes[0]}"]
        if 10 in sizes and 100 in sizes:
            figures["time_per_trial_ratio_100_over_10"] = (
                figures["ms_per_trial_100"] / figures["ms_per_trial_10"]  # type: ignore[operator]
            )
        for n in sizes:
            if 10 in sizes and n != 10:
                figures[f"peak_rss_ratio_{n}_over_10"] = (
                    figures[f"peak_rss_mb_{n}"] / figures["peak_rss_mb_10"]  # type: ignore[operator]
                )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    report(figures, TARGETS, args.json)


if __name__ == "__main__":
    main()
