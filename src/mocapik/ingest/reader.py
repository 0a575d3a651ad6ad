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
RATE_SLACK = 0.05  # 100 against 120 Hz is 20 % off; a C3D's 119.88 Hz against 120 is 0.1 %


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
        except MarkerError as exc:
            raise TrialError(str(exc)) from None
        check_rate(read[0], spec.sampling_hz)
        return read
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


def check_rate(rows: FloatArray, sampling_hz: float) -> None:
    """Refuse a marker file sampled at another rate than [tracker].sampling_hz.

    ``rows``: :data:`RECORD_COLUMNS` of a C3D or TRC file, whose times come from its own rate
    (POINT:RATE, or a TRC's Time column): the median time step of the sensor with the most
    records, or its mean where the times are rounded (0.008, 0.009 s at 120 Hz), gives that
    rate (the best-seen sensor: a cluster hidden in half the frames steps two frames at a time).
    Such a file would otherwise be resampled onto the dataset's clock, its missing samples
    counted as gaps filled. (A tracker log's stamps are the polling's, not the sampling's: its
    rate is judged by :func:`mocapik.pipeline.config.check_for_dataset` and the time unit's
    checks.)

    Raises:
        TrialError: naming both rates.
    """
    times = [np.sort(rows[(rows[:, 1] == bird) & np.isfinite(rows[:, 0]), 0])
             for bird in np.unique(rows[:, 1])]  # one row per frame: rounding may repeat one
    t = max(times, key=len, default=np.empty(0))
    if len(t) < 3:
        return
    # A gap lengthens the mean step, times rounded off the median.
    steps = [v for v in (float(np.median(np.diff(t))), float(t[-1] - t[0]) / (len(t) - 1))
             if v > 0]  # fmt: skip
    if not steps:
        return
    if min(abs(1.0 / (step * sampling_hz) - 1.0) for step in steps) > RATE_SLACK:
        rate = 1.0 / steps[0]
        raise TrialError(f"the file is sampled at {rate:.4g} Hz (its own rate), but "
                         f"[tracker].sampling_hz is {sampling_hz:g}: a file of another "
                         "session or system? Give such files a dataset of their own, or set "
                         "sampling_hz to the files' rate")  # fmt: skip
