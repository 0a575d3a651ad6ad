"""Benchmark: model recovery at paper size over many seeds, under three truths (issues 6, 20, 32).

    python bench/model_recovery.py --json OUT.json [--seeds 20] [--subjects 10] [--workers 2]
        [--cache DIR]

For each seed and each truth it generates the synthetic dataset (``--subjects`` x 28 targets x
``--repetitions``, `mocapik synth`'s default geometry and static trials), runs the whole
pipeline to its verdict (`mocapik power`'s studies: ``--cache`` keeps each seed's outcome, so a
rerun with more seeds reuses the ones done) and reads the verdict and Table 2 (RMS error).

Truths: ``coordinated`` (Eq. 9 generated the data), ``noncoordinated`` (the sequential law did)
and ``joint-space`` (neither: per-joint minimum-jerk paths, `docs/synth.md`); the verdict that
names each: coordinated, noncoordinated, neither.

Keys: ``confusion`` (truth x verdict, the share of seeds) and ``<truth>_right`` (the share of
seeds whose verdict names the truth; target >= 0.95, 19 of 20); ``power`` and
``false_positive_rate`` as before (torso axial rotation, q3, uncorrected p < 0.05 with the
coordinated model better, under the coordinated and the non-coordinated truth); per truth,
``<truth>_coordinated_better_joints`` and ``<truth>_coordinated_worse_joints`` (the mean over
seeds of the number of the 14 joints the paper's rule marks) and
``<truth>_seeds_coordinated_better_q3`` (the share of seeds).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import report

from mocapik.parallel import Execution
from mocapik.power import Design, power, studies
from mocapik.synth.options import TRUTHS
from mocapik.verdict import VERDICTS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--subjects", type=int, default=10)
    parser.add_argument("--repetitions", type=int, default=3)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--cache", type=Path, help="keep each seed's outcome here")
    args = parser.parse_args()
    start = time.perf_counter()
    design = Design(subjects=(args.subjects,), repetitions=args.repetitions, seeds=args.seeds)
    with tempfile.TemporaryDirectory(prefix="mocapik-recovery-") as tmp:
        out = args.cache or Path(tmp)

        def progress(done: int, total: int) -> None:
            print(f"{done}/{total} studies, {time.perf_counter() - start:.0f} s", flush=True)

        tables = power(design, out, Execution(args.workers), progress)
        by_truth: dict[str, list[dict[str, Any]]] = {t: [] for t in TRUTHS}
        for study in studies(design, out):
            by_truth[study.truth].append(json.loads(Path(study.path).read_text()))
    verdicts = tables["power_verdicts.csv"].set_index("truth")
    figures: dict[str, Any] = {"machine": platform.platform(), "seeds": args.seeds,
                               "subjects": args.subjects,
                               "repetitions": args.repetitions, "workers": args.workers}
    figures["confusion"] = {t: {v: float(verdicts.loc[t, f"p_{v}"]) for v in VERDICTS}
                            for t in TRUTHS}  # fmt: skip
    for t in TRUTHS:
        figures[f"{t}_right"] = float(verdicts.loc[t, "p_right"])

    def q3_hits(rows: list[dict[str, Any]]) -> float:
        q3 = [r["table2"]["q3"] for r in rows]
        return float(np.mean([(q["coordinated_deg"] < q["noncoordinated_deg"])
                              and q["p"] is not None and q["p"] < 0.05 for q in q3]))

    figures["power"] = q3_hits(by_truth["coordinated"])
    figures["false_positive_rate"] = q3_hits(by_truth["noncoordinated"])
    for t, rows in by_truth.items():
        marks = [[m["mark"] for m in r["table2"].values()] for r in rows]
        figures[f"{t}_coordinated_better_joints"] = float(np.mean(
            [m.count("improvement") for m in marks]))
        figures[f"{t}_coordinated_worse_joints"] = float(np.mean(
            [m.count("worsening") for m in marks]))
        figures[f"{t}_seeds_coordinated_better_q3"] = float(np.mean(
            [r["table2"]["q3"]["mark"] == "improvement" for r in rows]))
    figures["verdicts"] = {t: [r["verdict"] for r in rows] for t, rows in by_truth.items()}
    figures["seconds"] = time.perf_counter() - start
    targets = {f"{t}_right": (">=", 0.95) for t in TRUTHS}
    report(figures, targets, args.json)


if __name__ == "__main__":
    main()
