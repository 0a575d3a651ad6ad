"""Raw records grouped by sensor, and rows of numbers as text: what the synthetic writers share."""

from __future__ import annotations

import numpy as np


def rows_by_sensor(rows: np.ndarray) -> tuple[list[int], dict[int, np.ndarray], int]:
    """The sensors, each one's rows in time order, and how many rows a wide table gets."""
    sensors = sorted({int(b) for b in rows[:, 1]})
    mine = {k: np.flatnonzero(rows[:, 1] == k) for k in sensors}
    for k in sensors:
        mine[k] = mine[k][np.argsort(rows[mine[k], 0], kind="stable")]
    return sensors, mine, min(len(idx) for idx in mine.values())


def rows_text(values: np.ndarray, formats: tuple[str, ...], sep: str = ",") -> str:
    """Rows (N, C) as lines of text, field c by ``formats[c]`` ("%.4f", "%d", ...); NaN blank.

    A row at a time (one ``%`` each): the bytes ``np.char.mod`` or pandas' ``to_csv`` give a
    column at a time, several times faster.
    """
    row = sep.join(formats)
    lines = []
    for r in values.tolist():
        if any(v != v for v in r):  # a field not seen: blank
            lines.append(sep.join("" if v != v else f % v for f, v in zip(formats, r, strict=True)))
        else:
            lines.append(row % tuple(r))
    return "".join(line + "\n" for line in lines)
