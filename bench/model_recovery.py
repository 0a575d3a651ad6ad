"""Benchmark: model recovery at paper size over many seeds (issue 6).

    python bench/model_recovery.py --json OUT.json [--seeds 20]

For each seed and each truth (coordinated, noncoordinated) it generates the paper-size
synthetic dataset (10 subjects x 28 targets x 3 repetitions), runs the pipeline up to the
statistics, and reads the coordination effect on torso axial rotation (q3, RMS error).
``power``: fraction of coordinated-truth seeds where the coordinated model is better with
p < 0.05; ``false_positive_rate``: the same fraction under non-coordinated truth.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import pandas as pd

from mocapik.pipeline.runner import run_pipeline
from mocapik.synth import SynthOptions, generate, write_dataset


def _one(seed: int, truth: str) -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="mocapik-recovery-") as tmp:
        root = Path(tmp)
        write_dataset(generate(SynthOptions(seed=seed, truth=truth)), root / "ds")  # type: ignore[arg-type]
        run_pipeline(root / "ds", root / "out", until="statistics")
        q3 = pd.read_csv(root / "out" / "tables" / "table2_rms.csv").set_index("joint").loc["q3"]
    return {"noncoordinated_deg": float(q3["noncoordinated_mean_deg"]),
            "coordinated_deg": float(q3["coordinated_mean_deg"]),
            "p": float(q3["p_coordination"])}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    start = time.perf_counter()
    runs: dict[str, list[dict[str, float]]] = {"coordinated": [], "noncoordinated": []}
    for truth, rows in runs.items():
        for seed in range(args.seeds):
            row = _one(seed, truth)
            rows.append(row)
            print(f"{truth:15s} seed {seed:2d}: q3 RMS non-coordinated "
                  f"{row['noncoordinated_deg']:.2f}, coordinated {row['coordinated_deg']:.2f} "
                  f"deg, p {row['p']:.2g}", flush=True)  # fmt: skip

    def hits(rows: list[dict[str, float]]) -> float:
        good = [r["coordinated_deg"] < r["noncoordinated_deg"] and r["p"] < 0.05 for r in rows]
        return sum(good) / len(good)

    figures = {
        "seeds": args.seeds,
        "power": hits(runs["coordinated"]),
        "false_positive_rate": hits(runs["noncoordinated"]),
        "seconds": time.perf_counter() - start,
        "runs": runs,
    }
    print(f"power {figures['power']:.2f}, false-positive rate {figures['false_positive_rate']:.2f}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")


if __name__ == "__main__":
    main()
