"""Benchmark: the three models for every trial of the paper-size dataset (issue 5).

    python bench/simulate_dataset.py --json OUT.json

Ingests and reconstructs the built-in synthetic dataset (10 subjects x 28 targets x 3
repetitions = 840 trials; not timed), fits the weights, then times (a) ``simulate_trials``
(the compiled engine, three models, one thread per model) and (b) the same trials with the plain
numpy reference, one trial at a time, on ``--loop-trials`` trials and scaled to all of them.
Prints the figures and the ratio; checks that both give the same angles on those trials.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import report

from mocapik.engine.params import MODELS
from mocapik.engine.reference import simulate_reference
from mocapik.measured import concat_measured
from mocapik.parallel import Execution
from mocapik.pipeline import stages
from mocapik.pipeline.config import load_config, stage_params
from mocapik.pipeline.record import TaskMap
from mocapik.pipeline.subjects import ingest_and_reconstruct
from mocapik.simulation import movement_batch, simulate_trials
from mocapik.synth.builtin import builtin_dataset

TARGETS = {"seconds_paper_size": ("<", 1.0), "ratio_loop_over_engine": (">=", 100.0)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--loop-trials", type=int, default=12)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    params = stage_params(load_config())
    with tempfile.TemporaryDirectory() as tmp:
        ing, outcomes = ingest_and_reconstruct(builtin_dataset(), Path(tmp), params,
                                               TaskMap(Execution()))  # fmt: skip
        parts = [o.measured for o in outcomes if o.measured is not None]
        rec = stages.ReconstructResult(concat_measured(parts, ing.dataset.spec.sampling_hz),
                                       ing.dataset.spec.name, len(ing.anthropometry))  # fmt: skip
    wts = stages.run_weights(rec, params)
    measured = rec.measured
    n = len(measured.table)
    simulate_trials(measured, wts.weights, params.simulate)  # compile or load the cache
    best = np.inf
    for _ in range(args.repeats):
        start = time.perf_counter()
        sim = simulate_trials(measured, wts.weights, params.simulate)
        best = min(best, time.perf_counter() - start)

    batch = movement_batch(measured, wts.weights, params.simulate)
    picks = np.linspace(0, n - 1, args.loop_trials).round().astype(int)
    start = time.perf_counter()
    worst = 0.0
    for i in picks:
        one = batch.select(slice(i, i + 1))
        for m, model in enumerate(MODELS):
            ref = simulate_reference(one, model, params.simulate)
            k = int(batch.n_samples[i])
            worst = max(worst, float(np.abs(ref.q_rad[0, :k] - sim.q_rad[m, i, :k]).max()))
    loop_s = (time.perf_counter() - start) / len(picks) * n

    figures = {
        "trials": n,
        "samples_per_trial_mean": float(batch.n_samples.mean()),
        "seconds_paper_size": float(best),
        "seconds_loop": float(loop_s),
        "seconds_loop_is_scaled_from_trials": len(picks),
        "ratio_loop_over_engine": float(loop_s / best),
        "max_abs_diff_engine_vs_loop_rad": worst,
        "machine": platform.platform(),
    }
    report(figures, TARGETS, args.json)


if __name__ == "__main__":
    main()
