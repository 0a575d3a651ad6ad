"""Reading one raw tracker file into numbers (numpy and pandas only: no scipy).

The cleaning (:mod:`mocapik.ingest.cleaning`) works on the arrays this module returns.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.errors import MocapikError
from mocapik.ingest.metadata import DatasetSpec

FloatArray = NDArray[np.float64]

RAW_COLUMNS = ("time_s", "bird", "x", "y", "z", "azimuth", "elevation", "roll")
MAX_RAW_BYTES = 64 * 1024 * 1024  # a 5-bird, 100 Hz trial of 10 minutes is about 20 MB


class TrialError(MocapikError):
    """This trial cannot be used; the message says why (it goes to quarantine)."""


def read_records(path: Path, spec: DatasetSpec) -> tuple[FloatArray, list[str]]:
    """Rows ``(time_s, bird, x, y, z [m], azimuth, elevation, roll [rad])`` of one raw file.

    The file is opened read-only. Rows with a blank, non-numeric or non-finite field become NaN
    in that field (dropped later, counted in the notes).

    Raises:
        TrialError: unreadable, empty, too large, not UTF-8, or the wrong columns.
    """
    size = path.stat().st_size
    if size > MAX_RAW_BYTES:
        raise TrialError(f"{size / 2**20:.0f} MiB is larger than the {MAX_RAW_BYTES // 2**20} MiB "
                         "a trial file may have; split the recording into trials")  # fmt: skip
    data = path.read_bytes()
    if not data.strip():
        raise TrialError("the file is empty")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TrialError(f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    header = text.split("\n", 1)[0].strip().split(",")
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
        rows = _rows_with_text(text, notes)
    if len(rows) == 0:
        raise TrialError("no records after the header")
    if not text.endswith("\n"):
        last = rows[-1]
        if np.isnan(last).any():
            notes.append(f"line {len(rows) + 1} is truncated (no end of line): dropped")
    rows[:, 2:5] *= spec.metres_per_unit
    rows[:, 5:8] *= spec.radians_per_unit
    return rows, notes


def _rows_with_text(text: str, notes: list[str]) -> FloatArray:
    """The slow path: find the fields that are not numbers, name them, and make them NaN."""
    try:
        frame = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False,
                            on_bad_lines="error")  # fmt: skip
    except pd.errors.ParserError as exc:
        raise TrialError(f"not a CSV table of {len(RAW_COLUMNS)} columns: {exc}") from None
    rows = np.empty((len(frame), len(RAW_COLUMNS)))
    for c, col in enumerate(RAW_COLUMNS):
        text_col = frame[col].str.strip()
        values = pd.to_numeric(text_col, errors="coerce").to_numpy(np.float64)
        wrong = np.isnan(values) & text_col.ne("").to_numpy()
        if wrong.any():
            first = int(np.flatnonzero(wrong)[0])
            notes.append(f"{int(wrong.sum())} row(s) with text in {col} (first: line "
                         f"{first + 2}, {text_col.iloc[first]!r}) dropped")  # fmt: skip
        rows[:, c] = values
    return rows
