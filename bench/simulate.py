"""Benchmark of one coordinated trial-step (issue 2).

    python bench/simulate.py --json OUT.json

(a) the engine (compiled kernel) over 1000 trials, per trial-step (one Euler sub-step: FK,
    both Jacobians, Eq. 9, CLIK); (b) the same algorithm as a plain per-trial numpy loop
    (mocapik.engine.reference, one trial at a time); (c) Pinocchio from Python computing only
    FK + the two frame Jacobians (FT, EYE) for the same configurations. Prints each figure and
    the ratios; the engine's output is also checked against the numpy reference.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
from _common import report

from mocapik.engine.integrate import simulate
from mocapik.engine.params import EngineParams
from mocapik.engine.reference import simulate_reference
from mocapik.engine.scenarios import reach_batch
from mocapik.joints import JOINT_NAMES
from mocapik.urdf import to_urdf

TARGETS = {"ratio_loop_over_engine": (">=", 100.0), "ratio_engine_over_pinocchio": ("<=", 0.5)}


def _best_of(repeats: int, fn) -> float:  # type: ignore[no-untyped-def]
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return float(best)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--loop-trials", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    params = EngineParams()
    batch, linkages = reach_batch(args.trials, seed=0)
    steps_per_trial = (batch.ft_des_m.shape[1] - 1) * params.substeps
    simulate(batch.select(slice(0, 1)), "coordinated", params)  # compile (or load the cache)
    engine_s = _best_of(args.repeats, lambda: simulate(batch, "coordinated", params))
    us_engine = engine_s / (args.trials * steps_per_trial) * 1e6

    loop_s = _best_of(
        1,
        lambda: [
            simulate_reference(batch.select(slice(i, i + 1)), "coordinated", params)
            for i in range(args.loop_trials)
        ],
    )
    us_loop = loop_s / (args.loop_trials * steps_per_trial) * 1e6

    check = slice(0, args.loop_trials)
    engine_q = simulate(batch, "coordinated", params).q_rad[check]
    ref_q = simulate_reference(
        batch.select(check), "coordinated", params
    ).q_rad
    max_diff = float(np.abs(engine_q - ref_q).max())

    import pinocchio as pin

    result = simulate(batch, "coordinated", params)
    qs = result.q_rad[:, ::10].reshape(-1, 14)[: args.trials]
    model = pin.buildModelFromXML(to_urdf(linkages[0]))
    data = model.createData()
    idx = [model.idx_qs[model.getJointId(n)] for n in JOINT_NAMES]
    pin_qs = np.zeros((len(qs), model.nq))
    pin_qs[:, idx] = qs
    ft, eye = model.getFrameId("FT"), model.getFrameId("EYE")
    frame = pin.LOCAL_WORLD_ALIGNED

    def pin_loop() -> None:
        for q in pin_qs:
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            pin.getFrameJacobian(model, data, ft, frame)
            pin.getFrameJacobian(model, data, eye, frame)

    us_pin = _best_of(args.repeats, pin_loop) / len(pin_qs) * 1e6

    figures = {
        "us_per_trial_step_engine": us_engine,
        "us_per_trial_step_loop": us_loop,
        "us_pinocchio_fk_jac": us_pin,
        "ratio_loop_over_engine": us_loop / us_engine,
        "ratio_engine_over_pinocchio": us_engine / us_pin,
        "max_abs_diff_engine_vs_reference_rad": max_diff,
        "trials": args.trials,
        "steps_per_trial": steps_per_trial,
        "machine": platform.platform(),
    }
    report(figures, TARGETS, args.json)


if __name__ == "__main__":
    main()
