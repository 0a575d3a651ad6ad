"""Kind ``flock-of-birds``: one row per bird sample, ``time_s,bird,x,y,z,azimuth,elevation,roll``.

Positions in the transmitter frame in [units].length, orientations as ZYX Euler angles in
[units].angle (``R_tx_bird = Rz(azimuth) Ry(elevation) Rx(roll)``), as the data contract says.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.problems import Repair
from mocapik.ingest.records import (
    RAW_COLUMNS,
    TrialError,
    check_angle_unit,
    csv_header,
    euler_zyx_quaternions,
    float_table,
    records,
    refuse_position_only,
)
from mocapik.ingest.spec import DatasetSpec
from mocapik.ingest.table_fields import header_hint

FloatArray = NDArray[np.float64]


def read_flock_of_birds(text: str, spec: DatasetSpec,
                        still: bool = False) -> tuple[FloatArray, list[str]]:  # fmt: skip
    """``time_s,bird,x,y,z,azimuth,elevation,roll`` rows (ZYX Euler angles) as records."""
    header = list(csv_header(text))
    refuse_position_only(header, ("azimuth", "elevation", "roll"), spec.kind)
    if tuple(h.strip() for h in header) != RAW_COLUMNS:
        missing = [c for c in RAW_COLUMNS if c not in header]
        extra = [c for c in header if c not in RAW_COLUMNS]
        detail = []
        if missing:
            detail.append(f"missing {', '.join(missing)}")
        if extra:
            detail.append(f"unexpected {', '.join(repr(c) for c in extra)}")
        raise TrialError(f"line 1: the header must be {','.join(RAW_COLUMNS)} "
                         f"({'; '.join(detail) or 'in that order'})"
                         f"{header_hint(header, RAW_COLUMNS)}")  # fmt: skip
    notes: list[str] = []
    rows = float_table(text, RAW_COLUMNS, notes)
    if len(rows) == 0:
        raise TrialError("no records after the header")
    if not text.endswith("\n"):
        last = rows[-1]
        if np.isnan(last).any():
            notes.append(Repair(f"line {len(rows) + 1} is truncated (no end of line): dropped",
                                sensor=0, kind="truncated_line_dropped", number=1))
    check_angle_unit(rows[:, 5:8], spec, still=still)
    rows[:, 2:5] *= spec.metres_per_unit
    angles = rows[:, 5:8] * spec.radians_per_unit
    return records(rows[:, :5], euler_zyx_quaternions(*angles.T)), notes
