"""Raw records grouped by sensor: what every synthetic writer of another kind starts from."""

from __future__ import annotations

import numpy as np


def rows_by_sensor(rows: np.ndarray) -> tuple[list[int], dict[int, np.ndarray], int]:
    """The sensors, each one's rows in time order, and how many rows a wide table gets."""
    sensors = sorted({int(b) for b in rows[:, 1]})
    mine = {k: np.flatnonzero(rows[:, 1] == k) for k in sensors}
    for k in sensors:
        mine[k] = mine[k][np.argsort(rows[mine[k], 0], kind="stable")]
    return sensors, mine, min(len(idx) for idx in mine.values())
