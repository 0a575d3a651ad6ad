"""Benchmark: model recovery at paper size over many seeds, under three truths (issues 6, 20).

    python bench/model_recovery.py --json OUT.json [--seeds 20] [--subjects 10]

For each seed and each truth it generates the synthetic dataset (``--subjects`` x 28 targets x
``--repetitions``, `mocapik synth`'s default geometry and static trials), runs the pipeline up
to the statistics and reads Table 2 (RMS error): per joint, whether the coordinated model comes
out significantly better or significantly worse by the report's rule (Holm-corrected p < 0.05
over the 14 joints, the sign of the paired difference).

Truths: ``coordinated`` (Eq. 9 generated the data), ``noncoordinated`` (the sequential law did)
and ``joint-space`` (neither: per-joint minimum-jerk paths, `docs/synth.md`).

Keys: ``power`` and ``false_positive_rate`` as before (torso axial rotation, q3, uncorrected
p < 0.05 with the coordinated model better, under the coordinated and the non-coordinated
truth); per truth, ``<truth>_coordinated_better_joints`` and ``<truth>_coordinated_worse_joints``
(the mean over seeds of the number of the 14 joints), and ``<truth>_seeds_coordinated_better_q3``
(the share of seeds).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import report

from mocapik.pipeline.runner import run_pipeline
from mocapik.synth import SynthOptions, generate, write_dataset
from mocapik.synth.builtin import BUILTIN_OPTIONS

TRUTHS = ("coordinated", "noncoordinated", "joint-space")


def _one(seed: int, truth: str, subjects: int, repetitions: int) -> dict[str, float]:
    options = SynthOptions(seed=seed, truth=truth, subjects=subjects,  # type: ignore[arg-type]
                           repetitions=repetitions, geometry=BUILTIN_OPTIONS.geometry,
                           static=BUILTIN_OPTIONS.static)  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="mocapik-recovery-") as tmp:
        root = Path(tmp)
        write_dataset(generate(options), root / "ds")
        run_pipeline(root / "ds", root / "out", until="statistics")
        table = pd.read_csv(root / "out" / "tables" / "table2_rms.csv").set_index("joint")
    q3 = table.loc["q3"]
    sig = table["significance"].fillna("")
    return {"noncoordinated_deg": float(q3["noncoordinated_mean_deg"]),
            "coordinated_deg": float(q3["coordinated_mean_deg"]),
            "p": float(q3["p_coordination"]),
            "better_joints": int((sig == "improvement").sum()),
            "worse_joints": int((sig == "worsening").sum()),
            "better": " ".join(sig.index[sig == "improvement"]),
            "worse": " ".join(sig.index[sig == "worsening"]),
            "better_q3": bool(sig.loc["q3"] == "improvement")}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--subjects", type=int, default=10)
    parser.add_argument("--repetitions", type=int, default=3)
    args = parser.parse_args()
    start = time.perf_counter()
    runs: dict[str, list[dict[str, float]]] = {truth: [] for truth in TRUTHS}
    for seed in range(args.seeds):  # the truths interleaved, seed by seed
        for truth in TRUTHS:
            row = _one(seed, truth, args.subjects, args.repetitions)
            runs[truth].append(row)
            print(f"{truth:15s} seed {seed:2d}: coordinated significantly better on "
                  f"{row['better_joints']} joints, worse on {row['worse_joints']}; q3 RMS "
                  f"non-coordinated {row['noncoordinated_deg']:.2f}, coordinated "
                  f"{row['coordinated_deg']:.2f} deg, p {row['p']:.2g}", flush=True)  # fmt: skip

    def hits(rows: list[dict[str, float]]) -> float:
        good = [r["coordinated_deg"] < r["noncoordinated_deg"] and r["p"] < 0.05 for r in rows]
        return sum(good) / len(good)

    figures: dict[str, object] = {
        "seeds": args.seeds, "subjects": args.subjects, "repetitions": args.repetitions,
        "power": hits(runs["coordinated"]),
        "false_positive_rate": hits(runs["noncoordinated"]),
    }  # fmt: skip
    for truth, rows in runs.items():
        figures[f"{truth}_coordinated_better_joints"] = float(
            np.mean([r["better_joints"] for r in rows]))
        figures[f"{truth}_coordinated_worse_joints"] = float(
            np.mean([r["worse_joints"] for r in rows]))
        figures[f"{truth}_seeds_coordinated_better_q3"] = float(
            np.mean([r["better_q3"] for r in rows]))
    figures["seconds"] = time.perf_counter() - start
    report(figures, {}, None)
    if args.json:
        args.json.write_text(json.dumps({**figures, "runs": runs, "targets": {}}, indent=2)
                             + "\n")  # fmt: skip


if __name__ == "__main__":
    main()
