"""Reading one raw tracker file into records: time, sensor, position [m], orientation.

Every recording kind (dataset.toml [tracker].kind) is read into the same rows,
:data:`RECORD_COLUMNS`: time [s], bird (sensor) number, the sensor's position in the
transmitter frame [m] and its orientation there as a unit quaternion (x, y, z, w: scipy's
order). This module reads Flock-of-Birds style files; :mod:`mocapik.ingest.trackers` today's
6-DOF tracker logs. The cleaning (:mod:`mocapik.ingest.cleaning`) works on these rows.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.ingest.problems import Repair
from mocapik.ingest.records import (
    RAW_COLUMNS,
    RECORD_COLUMNS,
    TrialError,
    check_angle_unit,
    csv_header,
    euler_zyx_matrix,
    quaternions_of,
    records,
    refuse_position_only,
    rows_with_text,
)
from mocapik.ingest.spec import DatasetSpec

__all__ = ["RAW_COLUMNS", "RECORD_COLUMNS", "TrialError", "quaternions_of", "read_records"]

FloatArray = NDArray[np.float64]

MAX_RAW_BYTES = 64 * 1024 * 1024  # a 5-bird, 100 Hz trial of 10 minutes is about 20 MB


def read_records(path: Path, spec: DatasetSpec, markers: Any = None, *,
                 still: bool = False) -> tuple[FloatArray, list[str]]:  # fmt: skip
    """Rows :data:`RECORD_COLUMNS` of one raw file, of the dataset's kind.

    The file is opened read-only. A blank, non-numeric or non-finite field makes that row's
    field NaN (a dropout, dropped later and counted in the notes). ``markers``: for the marker
    kinds, the subject's :class:`mocapik.ingest.markers.MarkerModel`. ``still``: a static
    trial, whose angles say nothing about their unit (:func:`check_angle_unit`).

    Raises:
        TrialError: unreadable, empty, too large, not UTF-8, or the wrong columns.
    """
    size = path.stat().st_size
    if size > MAX_RAW_BYTES:
        raise TrialError(f"{size / 2**20:.0f} MiB is larger than the {MAX_RAW_BYTES // 2**20} MiB "
                         "a trial file may have; split the recording into trials")  # fmt: skip
    if markers is not None:  # a marker or segment model: it reads its own files
        from mocapik.ingest.markers import MarkerError

        try:
            rows: tuple[FloatArray, list[str]] = markers.records(path)
            return rows
        except MarkerError as exc:
            raise TrialError(str(exc)) from None
    data = path.read_bytes()
    if not data.strip():
        raise TrialError("the file is empty")
    try:
        text = data.decode("utf-8-sig")  # Excel starts its CSV files with a byte-order mark
    except UnicodeDecodeError as exc:
        raise TrialError(f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    if spec.kind == "flock-of-birds":
        return _flock_of_birds(text, spec, still)
    from mocapik.ingest.trackers import read_tracker_log

    return read_tracker_log(text, spec, still)


def _flock_of_birds(text: str, spec: DatasetSpec,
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
                         f"({'; '.join(detail) or 'in that order'})")  # fmt: skip
    notes: list[str] = []
    try:
        # Fast path: every field a number or blank (blank -> NaN, a dropout).
        rows = pd.read_csv(io.StringIO(text), dtype=np.float64, engine="c",
                           on_bad_lines="error").to_numpy(np.float64)  # fmt: skip
    except pd.errors.ParserError as exc:  # a subclass of ValueError: first
        raise TrialError(f"not a CSV table of {len(RAW_COLUMNS)} columns: {exc}") from None
    except ValueError:
        rows = rows_with_text(text, RAW_COLUMNS, notes)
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
    return records(rows[:, :5], quaternions_of(euler_zyx_matrix(*angles.T))), notes


