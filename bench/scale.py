"""Benchmark: growth with dataset size and speed-up with workers (issue 8).

    python bench/scale.py --json OUT.json [--sizes 10,30,100]

Generates synthetic datasets of 10, 30 and 100 subjects (28 targets x 3 repetitions each; not
timed) and times `mocapik run` on each in a fresh process (``seconds_<n>``, peak resident
memory ``peak_rss_mb_<n>``); then the 10-subject run with 1 and with 2 workers, in turns,
``--repeats`` (5) times each (``speedup_2_workers``: the fastest of each;
``speedup_2_workers_median``: the medians'; ``speedup_2_workers_paired_median``: the median
of each pair's ratio), and one pair at the
second size (``speedup_2_workers_30``). The numba cache is warmed first so compilation is
not counted.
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

TARGETS = {"time_per_trial_ratio_100_over_10": ("<=", 1.1), "peak_rss_mb_100": ("<", 2048.0),
           "speedup_2_workers": (">=", 1.7)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--sizes", default="10,30,100")
    parser.add_argument("--repeats", type=int, default=5,
                        help="runs with 1 and with 2 workers at the first size; the fastest "
                             "of each gives speedup_2_workers")
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    work = Path(tempfile.mkdtemp(prefix="mocapik-scale-"))
    figures: dict[str, object] = {"machine": platform.platform()}
    try:
        for n in sizes:
            write_dataset(generate(SynthOptions(subjects=n, seed=7)), work / f"ds{n}")
        run_mocapik(work / f"ds{sizes[0]}", work / "warm", 2)  # numba cache, file cache
        for n in sizes:
            seconds, rss = run_mocapik(work / f"ds{n}", work / f"out{n}", 2)
            figures[f"seconds_{n}"] = seconds
            figures[f"peak_rss_mb_{n}"] = rss
            figures[f"ms_per_trial_{n}"] = seconds / (n * 84) * 1000
            print(f"{n:4d} subjects: {seconds:7.1f} s, peak {rss:7.0f} MB", flush=True)
        if 10 in sizes and 100 in sizes:
            figures["time_per_trial_ratio_100_over_10"] = (
                figures["ms_per_trial_100"] / figures["ms_per_trial_10"]  # type: ignore[operator]
            )
        # 1 and 2 workers in turns, each the fastest of --repeats runs: noise on a shared
        # machine only ever adds time; one pair of runs here varied by 10-15 % each, and
        # 1-worker runs took 11.7-16.4 s within ten minutes. The medians' ratio is beside it.
        runs: dict[int, list[float]] = {1: [], 2: []}
        for k in range(args.repeats):
            for w in (1, 2):
                runs[w].append(run_mocapik(work / f"ds{sizes[0]}", work / f"w{w}_run{k}", w)[0])
        figures["seconds_1_worker"] = min(runs[1])
        figures["seconds_2_workers"] = min(runs[2])
        figures["speedup_2_workers"] = min(runs[1]) / min(runs[2])
        figures["speedup_2_workers_median"] = (statistics.median(runs[1])
                                               / statistics.median(runs[2]))  # fmt: skip
        # Each 1-worker run with the 2-worker run right after it: the machine's drift over
        # minutes cancels within a pair (beside the fastest runs' ratio, not instead of it).
        figures["speedup_2_workers_paired_median"] = statistics.median(
            one / two for one, two in zip(runs[1], runs[2], strict=True))
        figures["seconds_1_worker_runs"] = [round(t, 2) for t in runs[1]]
        figures["seconds_2_workers_runs"] = [round(t, 2) for t in runs[2]]
        for n in sizes[1:2]:  # the same at the next size (one pair): how the fixed costs weigh
            one, _ = run_mocapik(work / f"ds{n}", work / f"w1_{n}", 1)
            two, _ = run_mocapik(work / f"ds{n}", work / f"w2_{n}", 2)
            figures[f"speedup_2_workers_{n}"] = one / two
    finally:
        shutil.rmtree(work, ignore_errors=True)
    report(figures, TARGETS, args.json)


if __name__ == "__main__":
    main()
