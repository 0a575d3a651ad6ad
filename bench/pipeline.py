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
import shutil
import tempfile
from pathlib import Path

from _common import report, run_mocapik

from mocapik.synth.builtin import builtin_dataset

TARGETS = {"seconds_total": ("<", 20.0), "peak_rss_mb": ("<", 1024.0),
           "seconds_cached_rerun": ("<", 2.0)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    args = parser.parse_args()
    dataset = builtin_dataset()
    work = Path(tempfile.mkdtemp(prefix="mocapik-bench-"))
    try:
        # Warm the numba cache in a throw-away run so the cold run measures mocapik, not LLVM.
        run_mocapik(dataset, work / "warm")
        cold_s, rss = run_mocapik(dataset, work / "out")
        cached_s, _ = run_mocapik(dataset, work / "out")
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
    report(figures, TARGETS, args.json)


if __name__ == "__main__":
    main()
