"""Benchmark of `mocapik synth` at the seed paper's size (issue 3).

    python bench/synth.py --json OUT.json

Generates and writes 10 subjects x 28 targets x 3 repetitions = 840 trials with realistic
artifacts into a temporary folder; key `seconds_paper_size` (target: under 30 s).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from mocapik.synth import SynthOptions, generate, write_dataset

TARGET_S = 30.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    args = parser.parse_args()
    generate(SynthOptions(subjects=1, repetitions=1))  # compile the engine (or load its cache)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        dataset = generate(SynthOptions(subjects=10, repetitions=3, artifacts="realistic"))
        generated = time.perf_counter()
        write_dataset(dataset, Path(tmp) / "paper")
        done = time.perf_counter()
        n_files = sum(1 for _ in (Path(tmp) / "paper").rglob("*.csv"))
    figures = {
        "seconds_paper_size": done - start,
        "seconds_generate": generated - start,
        "seconds_write": done - generated,
        "trials": len(dataset.specs),
        "csv_files": n_files,
        "ratio_to_target": (done - start) / TARGET_S,
    }
    for key, value in figures.items():
        print(f"{key:24s} {value}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")


if __name__ == "__main__":
    main()
