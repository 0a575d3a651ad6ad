"""``mocapik sweep``: a grid of parameter values, sharing the cached stages they have in common.

Each grid point runs the pipeline into ``OUT/points/<label>/`` with one cache, ``OUT/.cache``:
points that differ only in ``simulate.*`` share ingest, reconstruction and weights. The
comparison table ``OUT/sweep.csv`` has one row per point and joint (Table 2's columns and the
point's parameters).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from mocapik.atomic import write_bytes_atomic
from mocapik.csv_bytes import csv_bytes
from mocapik.parallel import Execution
from mocapik.pipeline.config import ConfigError, load_config, parse_value
from mocapik.pipeline.runner import Reporter, RunResult, run_pipeline

PointDone = Callable[[int, int, dict[str, str], RunResult], None]


def parse_grid(items: list[str]) -> list[tuple[str, list[str]]]:
    """``stage.key=v1,v2,...`` strings as (key, [values as text])."""
    grid = []
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected stage.key=v1,v2,...")
        key, values = item.split("=", 1)
        texts = [v.strip() for v in values.split(",") if v.strip()]
        if not texts:
            raise ConfigError(f"--set {item!r}: no values")
        grid.append((key.strip(), texts))
    return grid


def _label(point: dict[str, str]) -> str:
    text = "_".join(f"{k.split('.')[-1]}={v}" for k, v in point.items())
    return "".join(c if c.isalnum() or c in "-_=." else "_" for c in text) or "default"


def sweep(
    dataset: Path,
    out: Path,
    items: list[str],
    *,
    config_file: Path | None = None,
    execution: Execution | None = None,
    reporter: Reporter | None = None,
    force: bool = False,
    on_point: PointDone | None = None,
) -> Path:
    """Run every grid point (up to the statistics); returns the path of ``sweep.csv``.

    Every point's parameters are checked before the first runs. ``force``: recompute every
    stage of every point; ``on_point(k, n, point, result)``: called as each point is done.
    """
    grid = parse_grid(items)
    keys = [k for k, _ in grid]
    points = [dict(zip(keys, values, strict=True))
              for values in itertools.product(*(v for _, v in grid))]  # fmt: skip
    configs = [load_config(config_file, [f"{k}={v}" for k, v in point.items()])
               for point in points]  # fmt: skip
    rows = []
    for k, (point, config) in enumerate(zip(points, configs, strict=True)):
        target = out / "points" / _label(point)
        result = run_pipeline(dataset, target, config, until="statistics", reporter=reporter,
                              execution=execution, cache_dir=out / ".cache",
                              force=force)  # fmt: skip
        if on_point is not None:
            on_point(k + 1, len(points), point, result)
        table = pd.read_csv(target / "tables" / "table2_rms.csv")
        for key, value in point.items():
            table.insert(0, key, parse_value(value))
        rows.append(table)
    frame = pd.concat(rows, ignore_index=True)
    path = out / "sweep.csv"
    write_bytes_atomic(path, csv_bytes(frame))
    return path
