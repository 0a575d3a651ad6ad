"""Reading one raw tracker file into records: time, sensor, position [m], orientation.

Every recording kind (dataset.toml [tracker].kind) is read into the same rows,
:data:`RECORD_COLUMNS`: time [s], bird (sensor) number, the sensor's position in the
transmitter frame [m] and its orientation there as a unit quaternion (x, y, z, w: scipy's
order). This module reads Flock-of-Birds style files; :mod:`mocapik.ingest.trackers` today's
6-DOF tracker logs. The cleaning (:mod:`mocapik.ingest.cleaning`) works on these rows.
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.errors import MocapikError
from mocapik.ingest.metadata import DatasetSpec
from mocapik.ingest.problems import Repair

FloatArray = NDArray[np.float64]

RAW_COLUMNS = ("time_s", "bird", "x", "y", "z", "azimuth", "elevation", "roll")
RECORD_COLUMNS = ("time_s", "bird", "x_m", "y_m", "z_m", "qx", "qy", "qz", "qw")
MAX_RAW_BYTES = 64 * 1024 * 1024  # a 5-bird, 100 Hz trial of 10 minutes is about 20 MB


class TrialError(MocapikError):
    """This trial cannot be used; the message says why (it goes to quarantine)."""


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


# Orientation columns of every layout mocapik reads (Euler angles, quaternions).
ORIENTATION_COLUMNS = {"azimuth", "elevation", "roll", "Q0", "Qx", "Qy", "Qz", "qw", "qx", "qy",
                       "qz"}  # fmt: skip


def refuse_position_only(header: list[str] | tuple[str, ...], orientation: tuple[str, ...],
                         kind: str) -> None:  # fmt: skip
    """A log with positions but none of the orientation columns its kind needs.

    Raises:
        TrialError: saying what orientation data the linkage needs.
    """
    names = {h.strip() for h in header}
    any_orientation = set(orientation) | ORIENTATION_COLUMNS
    if (names & any_orientation or any(re.fullmatch(r"w\d+", h) for h in names)
            or not ({"x", "y", "z", "Tx", "Ty", "Tz"} & names
                    or any(h.startswith("loc") for h in names))):  # fmt: skip
        return  # orientations of some layout (the header check names the right one)
    raise TrialError(f"line 1: the log has positions but no orientations (a {kind} log gives "
                     f"each sensor's {', '.join(orientation)}): the linkage needs every sensor's "
                     "orientation as well as its position (6 DOF), to place its segment; a "
                     "position-only (3-DOF) sensor cannot be a bird. Record orientations, or "
                     "use optical markers in clusters (kind c3d-markers); a position-only "
                     "sensor on a landmark (the fingertip, say) beside the birds can be declared "
                     "in dataset.toml [landmark_tracks], e.g. 6 = \"FT\"")  # fmt: skip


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


def csv_header(text: str) -> tuple[str, ...]:
    """The column names of a CSV text's first line, unquoted (RFC 4180) and stripped."""
    first = text.split("\n", 1)[0].strip()
    return tuple(h.strip() for h in next(csv.reader([first]), []))


def records(time_bird_pos: FloatArray, quat_xyzw: FloatArray) -> FloatArray:
    """Rows :data:`RECORD_COLUMNS` from (N, 5) time, bird, position [m] and (N, 4) quaternions."""
    return np.ascontiguousarray(np.concatenate([time_bird_pos, quat_xyzw], axis=1))


def quaternions_of(matrices: FloatArray) -> FloatArray:
    """(N, 4) unit quaternions (x, y, z, w) of (N, 3, 3) rotations; NaN where not finite."""
    from scipy.spatial.transform import Rotation

    out = np.full((len(matrices), 4), np.nan)
    finite = np.all(np.isfinite(matrices.reshape(len(matrices), -1)), axis=1)
    if finite.any():
        out[finite] = Rotation.from_matrix(matrices[finite]).as_quat()
    return out


def euler_zyx_matrix(azimuth: FloatArray, elevation: FloatArray, roll: FloatArray) -> FloatArray:
    """``Rz(azimuth) @ Ry(elevation) @ Rx(roll)`` for arrays of angles [rad], (N, 3, 3)."""
    ca, sa = np.cos(azimuth), np.sin(azimuth)
    ce, se = np.cos(elevation), np.sin(elevation)
    cr, sr = np.cos(roll), np.sin(roll)
    out = np.empty((len(ca), 3, 3))
    out[:, 0, 0] = ca * ce
    out[:, 0, 1] = ca * se * sr - sa * cr
    out[:, 0, 2] = ca * se * cr + sa * sr
    out[:, 1, 0] = sa * ce
    out[:, 1, 1] = sa * se * sr + ca * cr
    out[:, 1, 2] = sa * se * cr - ca * sr
    out[:, 2, 0] = -se
    out[:, 2, 1] = ce * sr
    out[:, 2, 2] = ce * cr
    return out


def check_angle_unit(angles: FloatArray, spec: DatasetSpec, *, still: bool = False) -> None:
    """A trial whose angles (in the declared unit) cannot be in that unit.

    ``still``: a static trial. Sensors square to the transmitter (or virtual birds whose frames
    are the lab's at rest) hold every angle near 0 while the subject keeps still, so small
    angles there are no sign of radians; angles over 2 pi still rule radians out.
    """
    declared = np.abs(angles)
    declared = declared[np.isfinite(declared)]
    if not len(declared):
        return
    largest = float(declared.max())
    if spec.angle_unit == "rad" and largest > 2.0 * np.pi + 1e-6:
        raise TrialError(f"angles up to {largest:.1f} are larger than 2 pi: they look like "
                         "degrees, not 'rad' as dataset.toml [units].angle says")  # fmt: skip
    if spec.angle_unit == "deg" and largest <= np.pi + 1e-6 and not still:
        raise TrialError(f"every angle of every bird is within +-{largest:.2f}: they look like "
                         "radians, not 'deg' as dataset.toml [units].angle says")  # fmt: skip


def rows_with_text(text: str, columns: tuple[str, ...], notes: list[str]) -> FloatArray:
    """The slow path: find the fields that are not numbers, name them, and make them NaN."""
    try:
        frame = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False,
                            on_bad_lines="error")  # fmt: skip
    except pd.errors.ParserError as exc:
        raise TrialError(f"not a CSV table of {len(columns)} columns: {exc}") from None
    rows = np.empty((len(frame), len(columns)))
    for c, col in enumerate(columns):
        rows[:, c] = column_numbers(frame[col], col, 0, notes)
    return rows


def column_numbers(column: pd.Series, name: str, skip_rows: int, notes: list[str]) -> FloatArray:
    """A text column as numbers: blank is NaN; text is NaN too, counted and named in ``notes``.

    ``skip_rows``: lines before the header (for the line numbers the note gives).
    """
    text = column.str.strip()
    values = pd.to_numeric(text, errors="coerce").to_numpy(np.float64)
    wrong = np.isnan(values) & text.ne("").to_numpy()
    if wrong.any():
        first = int(np.flatnonzero(wrong)[0])
        notes.append(Repair(f"{int(wrong.sum())} row(s) with text in {name} (first: line "
                            f"{first + skip_rows + 2}, {text.iloc[first]!r}) dropped", sensor=0,
                            kind="text_rows_dropped", number=int(wrong.sum())))  # fmt: skip
    return np.asarray(values, dtype=np.float64)
