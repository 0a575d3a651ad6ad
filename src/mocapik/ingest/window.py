"""A movement window given in trials.csv (``onset_s, offset_s``), checked against its recording.

The rule (docs/bad_input.md): a window is the recording's own stretch. One that reaches more
than :data:`WINDOW_SLACK_S` beyond the first or last time stamp is refused, not clipped, since
a clipped window silently analyses another stretch than the one the lab meant; one that fits
only once read as milliseconds is named so.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.reader import TrialError

WINDOW_SLACK_S = 0.1  # rounding of a window written by hand, or by another program's clock


def check_window(onset_s: float, offset_s: float, time_s: NDArray[np.float64]) -> None:
    """Refuse a given window (onset_s, offset_s [s]; NaN: not given) that the recording cannot hold.

    ``time_s``: the raw records' time stamps [s] (NaN allowed: dropouts).

    Raises:
        TrialError: the window runs backwards, or reaches beyond the recording.
    """
    given = [v for v in (onset_s, offset_s) if np.isfinite(v)]
    if not given:
        return
    if len(given) == 2 and offset_s <= onset_s:
        raise TrialError(f"offset_s = {offset_s:g} s is not after onset_s = {onset_s:g} s: the "
                          "movement window runs backwards")
    stamps = time_s[np.isfinite(time_s)]
    if not len(stamps):
        return
    t0, t1 = float(stamps.min()), float(stamps.max())

    def inside(values: list[float]) -> bool:
        return all(t0 - WINDOW_SLACK_S <= v <= t1 + WINDOW_SLACK_S for v in values)

    if inside(given):
        return
    names = " to ".join(f"{n} = {v:g} s" for n, v in zip(("onset_s", "offset_s"),
                                                           (onset_s, offset_s), strict=True)
                        if np.isfinite(v))  # fmt: skip
    span = f"the recording runs from {t0:.3f} s to {t1:.3f} s"
    if min(given) > t1 and inside([v / 1000.0 for v in given]):
        raise TrialError(f"{names} lies outside the recording ({span}): the window looks like "
                          "milliseconds; onset_s and offset_s are in seconds")
    raise TrialError(f"{names} reaches beyond the recording ({span}, "
                      f"+-{WINDOW_SLACK_S:g} s allowed): give a window inside it, or leave "
                      "onset_s and offset_s empty to have the movement detected")


def held_samples(time_s: NDArray[np.float64], onset_s: float,
                 offset_s: float) -> NDArray[np.bool_]:  # fmt: skip
    """Which samples (times ``time_s`` [s]) a window holds: a static trial's held stretch.

    ``onset_s..offset_s`` [s] where given; NaN: from the start, or to the end.
    """
    lo = onset_s if np.isfinite(onset_s) else -np.inf
    hi = offset_s if np.isfinite(offset_s) else np.inf
    return np.asarray((time_s >= lo) & (time_s <= hi))
