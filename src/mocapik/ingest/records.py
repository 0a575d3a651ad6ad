"""The records every recording kind is read into, and the primitives its readers share.

Rows :data:`RECORD_COLUMNS`: time [s], bird (sensor) number, the sensor's position in the
transmitter frame [m] and its orientation there as a unit quaternion (x, y, z, w: scipy's
order). A leaf of the ingest package: the readers of every kind import it, it imports none.
"""

from __future__ import annotations

import csv
import io
import re
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.errors import MocapikError
from mocapik.ingest.problems import Repair

if TYPE_CHECKING:
    from mocapik.ingest.spec import DatasetSpec

FloatArray = NDArray[np.float64]

RAW_COLUMNS = ("time_s", "bird", "x", "y", "z", "azimuth", "elevation", "roll")
RECORD_COLUMNS = ("time_s", "bird", "x_m", "y_m", "z_m", "qx", "qy", "qz", "qw")


class TrialError(MocapikError):
    """This trial cannot be used; the message says why (it goes to quarantine)."""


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


def euler_zyx_quaternions(azimuth: FloatArray, elevation: FloatArray,
                          roll: FloatArray) -> FloatArray:  # fmt: skip
    """(N, 4) unit quaternions (x, y, z, w) of ``Rz(azimuth) @ Ry(elevation) @ Rx(roll)`` [rad].

    The product of the three half-angle quaternions, written out: the rotation of
    :func:`euler_zyx_matrix` without forming it (a trial's conversion through matrices costs
    as much as reading its file). NaN wherever an angle is not finite.
    """
    with np.errstate(invalid="ignore"):  # an infinite angle: NaN, a dropout
        ca, sa = np.cos(0.5 * azimuth), np.sin(0.5 * azimuth)
        ce, se = np.cos(0.5 * elevation), np.sin(0.5 * elevation)
        cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    out = np.empty((len(ca), 4))
    out[:, 0] = sr * ce * ca - cr * se * sa
    out[:, 1] = cr * se * ca + sr * ce * sa
    out[:, 2] = cr * ce * sa - sr * se * ca
    out[:, 3] = cr * ce * ca + sr * se * sa
    return out


def float_table(text: str, columns: tuple[str, ...], notes: list[str]) -> FloatArray:
    """The rows below a CSV text's header as numbers, (N, len(columns)): blank is NaN.

    Arrow's reader first, twice as fast as pandas' on a trial's file; a table it will not take
    (a ragged row, a field that is not a number) is read as before, by pandas, whose messages
    name the line, and a field that is not a number by :func:`rows_with_text` (noted). Where
    Arrow takes a table, it reads the same numbers as pandas (tested).

    Raises:
        TrialError: not a CSV table of that many columns.
    """
    import pyarrow as pa
    from pyarrow import csv as pa_csv

    names = [f"c{k}" for k in range(len(columns))]
    try:
        table = pa_csv.read_csv(
            pa.py_buffer(text.encode("utf-8")),
            read_options=pa_csv.ReadOptions(use_threads=False, skip_rows=1, column_names=names),
            convert_options=pa_csv.ConvertOptions(column_types=dict.fromkeys(names,
                                                                             pa.float64())))
        return np.column_stack([np.asarray(c.to_numpy(), dtype=np.float64)
                                for c in table.columns]).reshape(table.num_rows, len(names))
    except ValueError:  # pyarrow.ArrowInvalid among them
        pass
    try:
        return np.asarray(pd.read_csv(io.StringIO(text), dtype=np.float64, engine="c",
                                      on_bad_lines="error").to_numpy(np.float64))  # fmt: skip
    except pd.errors.ParserError as exc:  # a subclass of ValueError: first
        raise TrialError(f"not a CSV table of {len(columns)} columns: {exc}") from None
    except ValueError:
        return rows_with_text(text, columns, notes)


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


# What a sensor that saw nothing logs (NDI Track: "MISSING").
NOT_A_NUMBER = ("nan", "na", "n/a", "null", "none", "missing")


def column_numbers(column: pd.Series, name: str, skip_rows: int, notes: list[str]) -> FloatArray:
    """A text column as numbers: blank is NaN; text is NaN too, counted and named in ``notes``.

    ``skip_rows``: lines before the header (for the line numbers the note gives).

    Raises:
        TrialError: not one field is a number, and the first is text, not a NaN of a sensor
            that saw nothing (decimal commas, a column of names).
    """
    text = column.str.strip()
    values = pd.to_numeric(text, errors="coerce").to_numpy(np.float64)
    wrong = np.isnan(values) & text.ne("").to_numpy()
    if wrong.any():
        first = int(np.flatnonzero(wrong)[0])
        field = str(text.iloc[first])
        if not np.isfinite(values).any() and field.lower().lstrip("+-") not in NOT_A_NUMBER:
            # Every row would go: say why, not "no records" later (a column of NaN says that).
            hint = (": decimal commas? Export with decimal points"
                    if re.fullmatch(r"[-+]?\d*,\d+", field) else
                    ": a clock time? The column must hold numbers (seconds, or its unit)"
                    if re.fullmatch(r"\d+:\d\d(:\d\d)?([.,]\d+)?", field) else "")  # fmt: skip
            raise TrialError(f"column {name} holds no number (line {first + skip_rows + 2}: "
                             f"{field!r}){hint}")  # fmt: skip
        notes.append(Repair(f"{int(wrong.sum())} row(s) with text in {name} (first: line "
                            f"{first + skip_rows + 2}, {text.iloc[first]!r}) dropped", sensor=0,
                            kind="text_rows_dropped", number=int(wrong.sum())))  # fmt: skip
    return np.asarray(values, dtype=np.float64)
