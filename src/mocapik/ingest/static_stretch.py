"""A static trial with a gap too long to fill: calibrate from the longest stretch without it.

A static trial only has to hold still, so any stretch of it long enough will do. A cluster
hidden for half a second in the middle of one (an arm across a camera's view) had set the
whole static trial aside, and with it the subject's calibration, for the stature template.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.cleaning import CleaningParams, GapError, TrialPoses, clean_records
from mocapik.ingest.spec import DatasetSpec

FloatArray = NDArray[np.float64]


def cleaned_static(records: FloatArray, spec: DatasetSpec, params: CleaningParams,
                   notes: list[str], min_s: float) -> tuple[TrialPoses, str]:  # fmt: skip
    """:func:`clean_records` of a static trial's records, and what was left out ("": nothing).

    Where a gap is too long to fill, the records on its longer side (in time) are cleaned
    instead, and so on, then those on its shorter side; a side must span ``min_s`` [s] or more.

    Raises:
        GapError: the first gap, where no stretch of ``min_s`` is free of gaps.
        TrialError: as :func:`clean_records`.
    """
    try:
        return clean_records(records, spec, params, notes, still=True), ""
    except GapError as exc:
        time_s = records[:, 0]
        # NaN times (dropouts, which the cleaning drops) fall on neither side.
        sides = [records[time_s <= exc.start_s], records[time_s >= exc.end_s]]
        for side in sorted(sides, key=lambda rows: -_span_s(rows[:, 0])):
            if _span_s(side[:, 0]) < min_s:
                break
            try:
                poses, _ = cleaned_static(side, spec, params, notes, min_s)
            except GapError:
                continue
            return poses, (f"{exc}: the {poses.time_s[0]:.3f}-{poses.time_s[-1]:.3f} s "
                           "without it calibrates the subject")
        raise


def _span_s(time_s: FloatArray) -> float:
    """The time [s] between the first and the last finite time stamp (0: fewer than two)."""
    finite = time_s[np.isfinite(time_s)]
    return float(finite.max() - finite.min()) if len(finite) > 1 else 0.0
