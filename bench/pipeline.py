"""Benchmark: `mocapik run` on the paper-size synthetic dataset (issue 6).

    python bench/pipeline.py --json OUT.json

Runs ``mocapik run`` (a fresh process, the built-in dataset of 840 trials, already generated
and not timed) into a new output folder, then again with nothing changed, ``--repeats`` times
interleaved (this machine is shared: medians count). Reports seconds per stage (from the
last cold run's provenance.json), ``seconds_total`` (wall clock of a cold run: the median),
``seconds_cached_rerun`` (the median), ``peak_rss_mb`` (the largest peak resident memory of a
run's processes, over the cold runs), and ``seconds_first_run_after_install``: one cold run
with an empty numba cache (``NUMBA_CACHE_DIR``), the run a new user meets.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import statistics
import tempfile
from pathlib import Path

from _common import report, run_mocapik

from mocapik.synth.builtin import builtin_dataset

TARGETS = {"seconds_total": ("<", 8.0), "peak_rss_mb": ("<", 600.0),
           "seconds_cached_rerun": ("<", 0.5),
           "seconds_first_run_after_install": ("<", 12.0)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--repeats", type=int, default=3, help="cold + cached pairs (medians)")
    args = parser.parse_args()
    dataset = builtin_dataset()
    work = Path(tempfile.mkdtemp(prefix="mocapik-bench-"))
    try:
        # The first run after install: numba compiles every kernel into an empty cache.
        first_s, _ = run_mocapik(dataset, work / "first",
                                 env={"NUMBA_CACHE_DIR": str(work / "numba")})  # fmt: skip
        # Warm the numba cache in a throw-away run so the cold runs measure mocapik, not LLVM.
        run_mocapik(dataset, work / "warm")
        cold, cached, peaks = [], [], []
        for k in range(args.repeats):
            seconds, rss = run_mocapik(dataset, work / f"out{k}")
            cold.append(seconds)
            peaks.append(rss)
            cached.append(run_mocapik(dataset, work / f"out{k}")[0])
        prov = json.loads((work / f"out{args.repeats - 1}" / "provenance.json").read_text())
    finally:
        shutil.rmtree(work, ignore_errors=True)
    figures: dict[str, object] = {
        "trials": prov["counts"]["trials_listed"],
        "seconds_total": statistics.median(cold),
        "seconds_total_runs": [round(v, 2) for v in cold],
        "seconds_in_stages": prov["seconds"].get("total"),
        **{f"seconds_{k}": v for k, v in prov["seconds"].items() if k != "total"},
        "seconds_cached_rerun": statistics.median(cached),
        "seconds_cached_rerun_runs": [round(v, 3) for v in cached],
        "peak_rss_mb": max(peaks),
        "seconds_first_run_after_install": first_s,
        "machine": platform.platform(),
    }
    report(figures, TARGETS, args.json)


if __name__ == "__main__":
    main()
