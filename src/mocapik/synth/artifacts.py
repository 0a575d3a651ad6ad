"""What real Flock-of-Birds recordings have, added to clean synthetic records on purpose.

Every artifact is listed (kind, subject, trial, bird, time span) so tests can check that the
pipeline finds each one. Rows are ``(time_s, bird, x, y, z, azimuth, elevation, roll)`` in SI.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

KINDS = (
    "dropout",  # rows of one bird missing for 20-50 ms (fillable)
    "blank_field",  # one field of one row left empty
    "hemisphere_flip",  # a bird's position sign flipped for 50-200 ms
    "time_jitter",  # every time stamp moved by N(0, 0.3 ms)
    "duplicated_row",  # a row written twice
    "out_of_order_row",  # two consecutive rows swapped
    "long_sensor_loss",  # the hand bird missing for 400 ms: the trial is unusable
    "angle_wrap",  # the torso bird faces backward: its azimuth wraps at +-180 degrees
)
JITTER_SD_S = 0.0003


@dataclass(frozen=True)
class Artifact:
    """One artifact in one trial's raw file."""

    kind: str
    subject_id: str
    trial_id: str
    bird: int
    start_s: float
    end_s: float


def plan_artifacts(
    trials: list[tuple[str, str, float, float]], rng: np.random.Generator
) -> list[Artifact]:
    """Choose the artifacts of a dataset.

    Args:
        trials: (subject_id, trial_id, onset_s, offset_s) of every trial.
        rng: the generator's random stream.
    """
    n = len(trials)
    out: list[Artifact] = []
    picks = rng.permutation(n)
    n_dropout = max(1, n // 10)
    n_flip = max(1, min(3, n // 20))
    n_loss = max(1, min(2, n // 40))
    cursor = 0

    def take(k: int) -> list[int]:
        nonlocal cursor
        chosen = [int(i) for i in picks[cursor : cursor + k]]
        cursor += k
        return chosen

    for i in take(n_dropout):
        sid, tid, on, off = trials[i]
        start = float(rng.uniform(on, off))
        out.append(Artifact("dropout", sid, tid, int(rng.integers(1, 6)), start,
                            start + float(rng.uniform(0.02, 0.05))))  # fmt: skip
        out.append(Artifact("blank_field", sid, tid, int(rng.integers(1, 6)),
                            float(rng.uniform(on, off)), 0.0))  # fmt: skip
    for i in take(n_flip):
        sid, tid, on, off = trials[i]
        start = float(rng.uniform(on, off))
        out.append(Artifact("hemisphere_flip", sid, tid, int(rng.integers(1, 6)), start,
                            start + float(rng.uniform(0.05, 0.2))))  # fmt: skip
    for i in take(n_loss):
        sid, tid, on, off = trials[i]
        start = on + 0.2 * (off - on)
        out.append(Artifact("long_sensor_loss", sid, tid, 5, start, start + 0.4))
    (i_dup,) = take(1)
    sid, tid, on, off = trials[i_dup]
    out.append(Artifact("duplicated_row", sid, tid, int(rng.integers(1, 6)), on, 0.0))
    (i_ooo,) = take(1)
    sid, tid, on, off = trials[i_ooo]
    out.append(Artifact("out_of_order_row", sid, tid, 5, off, 0.0))
    return out


def apply_artifacts(
    rows: FloatArray, artifacts: list[Artifact], rng: np.random.Generator, *, jitter: bool
) -> FloatArray:
    """Raw rows with this trial's artifacts applied (a new array; ``rows`` is not changed)."""
    rows = rows.copy()
    keep = np.ones(len(rows), dtype=bool)
    for art in artifacts:
        of_bird = rows[:, 1] == art.bird
        span = of_bird & (rows[:, 0] >= art.start_s) & (rows[:, 0] <= art.end_s)
        if art.kind in ("dropout", "long_sensor_loss"):
            keep &= ~span
        elif art.kind == "hemisphere_flip":
            rows[span, 2:5] *= -1.0
        elif art.kind == "blank_field":
            row = int(np.argmin(np.abs(rows[:, 0] - art.start_s) + 1e9 * ~of_bird))
            rows[row, int(rng.integers(2, 8))] = np.nan
    if jitter:
        rows[:, 0] += rng.normal(0.0, JITTER_SD_S, len(rows))
    rows = rows[keep]
    for art in artifacts:
        of_bird = np.flatnonzero(rows[:, 1] == art.bird)
        row = int(of_bird[np.argmin(np.abs(rows[of_bird, 0] - art.start_s))])
        if art.kind == "duplicated_row":
            rows = np.insert(rows, row + 1, rows[row], axis=0)
        elif art.kind == "out_of_order_row" and 0 < row < len(rows) - 1:
            rows[[row, row + 1]] = rows[[row + 1, row]]
    return rows
