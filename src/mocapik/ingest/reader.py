"""Reading one raw tracker file into records: time, sensor, position [m], orientation.

Every recording kind (dataset.toml [tracker].kind) is read into the same rows,
:data:`RECORD_COLUMNS`: time [s], bird (sensor) number, the sensor's position in the
transmitter frame [m] and its orientation there as a unit quaternion (x, y, z, w: scipy's
order). This module reads Flock-of-Birds style files; :mod:`mocapik.ingest.trackers` today's
6-DOF tracker logs. The cleaning (:mod:`mocapik.ingest.cleaning`) works on these rows.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.kinds import recording_kind
from mocapik.ingest.records import (
    RAW_COLUMNS,
    RECORD_COLUMNS,
    TrialError,
    quaternions_of,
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
            read: tuple[FloatArray, list[str]] = markers.records(path)
            return read
        except MarkerError as exc:
            raise TrialError(str(exc)) from None
    data = path.read_bytes()
    if not data.strip():
        raise TrialError("the file is empty")
    try:
        text = data.decode("utf-8-sig")  # Excel starts its CSV files with a byte-order mark
    except UnicodeDecodeError as exc:
        raise TrialError(f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    reader = recording_kind(spec.kind).read_text
    if reader is None:  # a per-subject kind's file, read without the subject's reference
        raise TrialError(f"a {spec.kind} file is read through its subject's reference")
    rows, notes = reader(text, spec, still)
    if len(rows) == 0:
        raise TrialError("no records after the header")
    return rows, notes
