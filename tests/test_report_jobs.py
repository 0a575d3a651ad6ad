"""The figure pool: every figure drawn once, by a worker or by the caller, to the same bytes.

The pool forks (Linux, where CI runs; elsewhere the report draws its figures itself).
"""

from __future__ import annotations

import numpy as np
import pytest

from mocapik.report.jobs import FigureJob, FigurePool, draw


def _jobs() -> list[FigureJob]:
    rng = np.random.default_rng(3)
    return [FigureJob(f"h{k}", "residual_histogram", (rng.gamma(2.0, 1.0, 500),), f"h{k}",
                      cost=float(k % 3))
            for k in range(6)]  # fmt: skip


def test_stolen_and_pooled_figures_are_the_drawn_ones() -> None:
    jobs = _jobs()
    pool = FigurePool(1)
    try:
        pool.submit(jobs)
        pool.submit(jobs[:2])  # already queued: not queued again
        assert all(pool.has(j) for j in jobs)
        stolen = []
        while (job := pool.steal()) is not None:
            stolen.append(job)
            if len(stolen) == 2:
                break
        # The worker holds one job; the rest wait, largest first, for whoever is free.
        assert [j.cost for j in stolen] == sorted((j.cost for j in stolen), reverse=True)
        assert all(not pool.has(j) for j in stolen)
        for job in jobs:
            if job not in stolen:
                assert pool.take(job) == draw(job)
                assert not pool.has(job)
        with pytest.raises(KeyError, match=r"h\d"):
            pool.take(stolen[0])
    finally:
        pool.close()


def test_a_worker_never_holds_more_than_one_job() -> None:
    jobs = _jobs()
    pool = FigurePool(1)
    try:
        pool.submit(jobs)
        taken = 0
        while pool.steal() is not None:
            taken += 1
        # All but the one the worker started (two if it finished one meanwhile): a plain
        # process pool would have handed every job out at once.
        assert len(jobs) - 2 <= taken <= len(jobs) - 1
    finally:
        pool.close()
