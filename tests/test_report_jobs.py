"""The report's figures: the same PNG bytes drawn here or in worker processes."""

from __future__ import annotations

import numpy as np

from mocapik.parallel import Execution, map_ordered
from mocapik.report.html import draw_here
from mocapik.report.jobs import FigureJob, draw


def _jobs() -> list[FigureJob]:
    rng = np.random.default_rng(3)
    return [FigureJob(f"h{k}", "residual_histogram", (rng.gamma(2.0, 1.0, 500),), f"h{k}")
            for k in range(4)]  # fmt: skip


def test_figures_drawn_in_workers_are_the_ones_drawn_here() -> None:
    jobs = _jobs()
    here = draw_here(jobs)
    assert all(png.startswith(b"\x89PNG") for png in here)
    assert len({*here}) == len(jobs)  # different data, different images
    assert map_ordered(draw, jobs, Execution(workers=2)) == here
