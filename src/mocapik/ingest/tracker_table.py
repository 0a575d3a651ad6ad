"""Any 6-DOF tracker table, described by dataset.toml's ``[table]`` (kind ``tracker-table``).

For logs no preset knows (:mod:`mocapik.ingest.trackers` has the common ones), the ``[table]``
says where everything is:

- ``layout``: ``"long"`` (a row per sensor sample, a ``sensor`` column holds its number) or
  ``"wide"`` (a row per time, each sensor's columns named with ``{n}`` for its number, e.g.
  ``"x{n}"``; the sensors are [birds]'s numbers, or ``sensors``);
- ``time`` and ``time_unit`` (``s``, ``ms``, ``us``; epoch seconds are ``s``);
- ``position``: three column names (x, y, z in the transmitter frame, in [units].length);
- ``orientation``: ``"euler"``, ``"quaternion"`` or ``"matrix"`` and ``orientation_columns``:
  3, 4 or 9 names. Euler angles ([units].angle) turn about ``euler_order``'s axes in the order
  of their columns, ``euler_convention`` ``"intrinsic"`` (each about the turned axes: ZYX is
  ``Rz @ Ry @ Rx``) or ``"extrinsic"`` (about the fixed axes); a quaternion is
  ``quaternion_order`` ``"wxyz"`` or ``"xyzw"``; a matrix is the sensor-to-transmitter
  rotation, ``matrix_order`` ``"row"`` (r11, r12, r13, r21, ...) or ``"column"``;
- optional: ``sensor_labels`` (sensor number -> the name the file gives it, for ``{n}`` in a
  wide table's column names and for a long table's sensor column: ``{1 = "Hand"}``),
  ``quality`` (a column; samples above [tracker].max_quality are dropped),
  ``delimiter`` (default ``","``; ``"whitespace"`` for runs of spaces or tabs), ``skip_rows``
  (lines before the header).
"""

from __future__ import annotations

import io
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.errors import MocapikError
from mocapik.ingest.problems import Repair
from mocapik.ingest.records import (
    TrialError,
    check_angle_unit,
    column_numbers,
    quaternions_of,
    records,
)
from mocapik.ingest.spec import DatasetSpec
from mocapik.ingest.table_fields import separator_hint

FloatArray = NDArray[np.float64]

TABLE_KEYS = ("layout", "time", "time_unit", "sensor", "sensors", "sensor_labels", "position",
              "orientation",
              "orientation_columns", "euler_order", "euler_convention", "quaternion_order",
              "matrix_order", "quality", "delimiter", "skip_rows")  # fmt: skip
SECONDS_PER_TIME_UNIT = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
N_ORIENTATION_COLUMNS = {"euler": 3, "quaternion": 4, "matrix": 9}
UNIT_QUATERNION_TOLERANCE = 0.05  # |q| this far from 1 is no rotation (a blank, a zero)
ROTATION_TOLERANCE = 0.05  # largest |R R^T - I| of a matrix still taken as a rotation


class TableError(MocapikError):
    """The [table] of dataset.toml cannot describe a tracker table."""


@dataclass(frozen=True)
class TableSpec:
    """dataset.toml's [table]: where a tracker table keeps time, sensor, position, orientation.

    Column names of a wide table hold ``{n}``, the sensor number. ``sensors`` (wide only) is
    empty when [birds] gives them.
    """

    layout: str
    time: str
    time_unit: str
    position: tuple[str, str, str]
    orientation: str
    orientation_columns: tuple[str, ...]
    sensor: str = "sensor"
    sensors: tuple[int, ...] = ()
    sensor_labels: tuple[tuple[int, str], ...] = ()  # sensor number -> its name in the file
    euler_order: str = "ZYX"
    euler_convention: str = "intrinsic"
    quaternion_order: str = "wxyz"
    matrix_order: str = "row"
    quality: str | None = None
    delimiter: str = ","
    skip_rows: int = 0


def _choice(table: dict[str, Any], key: str, choices: tuple[str, ...], default: str | None) -> str:
    value = table.get(key, default)
    if value is None:
        raise TableError(f"[table].{key} is needed: one of {', '.join(choices)}")
    if value not in choices:
        raise TableError(f"[table].{key} {value!r}: expected one of {', '.join(choices)}")
    return str(value)


def _names(table: dict[str, Any], key: str, count: int, default: Any = None) -> tuple[str, ...]:
    value = table.get(key, default)
    if not (isinstance(value, list) and len(value) == count
            and all(isinstance(v, str) and v for v in value)):  # fmt: skip
        raise TableError(f"[table].{key} must list {count} column names, got {value!r}")
    return tuple(value)


def _name(table: dict[str, Any], key: str, default: str | None) -> str:
    value = table.get(key, default)
    if not (isinstance(value, str) and value):
        raise TableError(f"[table].{key} must be a column name, got {value!r}")
    return value


def table_spec(table: Any) -> TableSpec:
    """dataset.toml's [table] (see the module docstring), every key checked.

    Raises:
        TableError: no table, an unknown key, or a value of the wrong kind.
    """
    if not isinstance(table, dict):
        raise TableError("kind tracker-table needs a [table] saying where the time, sensor, "
                         "position and orientation columns are (docs/recordings.md)")  # fmt: skip
    unknown = sorted(set(table) - set(TABLE_KEYS))
    if unknown:
        raise TableError(f"unknown key(s) {', '.join(unknown)} in [table]; expected "
                         f"{', '.join(TABLE_KEYS)}")  # fmt: skip
    layout = _choice(table, "layout", ("long", "wide"), None)
    orientation = _choice(table, "orientation", tuple(N_ORIENTATION_COLUMNS), None)
    order, labels, sensors = _euler_order(table), _sensor_labels(table), _sensors(table)
    skip, delimiter = _skip_rows(table), _delimiter(table)
    quality = table.get("quality")
    time = _name(table, "time", None)
    position = _names(table, "position", 3)
    columns = _names(table, "orientation_columns", N_ORIENTATION_COLUMNS[orientation])
    convention = _choice(table, "euler_convention", ("intrinsic", "extrinsic"), "intrinsic")
    spec = TableSpec(
        layout=layout, time=time,
        time_unit=_choice(table, "time_unit", tuple(SECONDS_PER_TIME_UNIT), "s"),
        position=position,  # type: ignore[arg-type]
        orientation=orientation, orientation_columns=columns,
        sensor=_name(table, "sensor", "sensor"), sensors=sensors, sensor_labels=labels,
        euler_order=order, euler_convention=convention,
        quaternion_order=_choice(table, "quaternion_order", ("wxyz", "xyzw"), "wxyz"),
        matrix_order=_choice(table, "matrix_order", ("row", "column"), "row"),
        quality=None if quality is None else _name(table, "quality", None),
        delimiter=delimiter, skip_rows=skip,
    )
    if layout == "wide":
        for name in (*spec.position, *spec.orientation_columns):
            if "{n}" not in name:
                raise TableError(f"[table]: in a wide table every sensor column name holds "
                                 f"{{n}}, the sensor number; {name!r} does not")  # fmt: skip
    return spec


def _euler_order(table: dict[str, Any]) -> str:
    order = table.get("euler_order", "ZYX")
    if not (isinstance(order, str) and len(order) == 3 and set(order.upper()) <= set("XYZ")
            and order[0].upper() != order[1].upper() != order[2].upper()):  # fmt: skip
        raise TableError(f"[table].euler_order {order!r}: three axes of X, Y, Z, no axis twice "
                         "in a row (e.g. ZYX, XYZ, ZXZ)")  # fmt: skip
    return order.upper()


def _sensor_labels(table: dict[str, Any]) -> tuple[tuple[int, str], ...]:
    labels = table.get("sensor_labels", {})
    if not (isinstance(labels, dict) and all(str(k).isdigit() and isinstance(v, str) and v
                                             for k, v in labels.items())):  # fmt: skip
        raise TableError(f"[table].sensor_labels must map sensor numbers to the names the file "
                         f"uses, e.g. {{1 = \"Hand\", 2 = \"Head\"}}; got {labels!r}")  # fmt: skip
    if len(set(labels.values())) != len(labels):
        raise TableError("[table].sensor_labels gives two sensors the same name")
    return tuple(sorted((int(k), str(v)) for k, v in labels.items()))


def _sensors(table: dict[str, Any]) -> tuple[int, ...]:
    sensors = table.get("sensors", [])
    if not (isinstance(sensors, list) and all(isinstance(s, int) and not isinstance(s, bool)
                                              and s > 0 for s in sensors)):  # fmt: skip
        raise TableError(f"[table].sensors must list sensor numbers (1, 2, ...), got {sensors!r}")
    return tuple(sensors)


def _skip_rows(table: dict[str, Any]) -> int:
    skip = table.get("skip_rows", 0)
    if not (isinstance(skip, int) and not isinstance(skip, bool) and skip >= 0):
        raise TableError(f"[table].skip_rows must be a count of lines (0 or more), got {skip!r}")
    return skip


def _delimiter(table: dict[str, Any]) -> str:
    delimiter = table.get("delimiter", ",")
    if not (isinstance(delimiter, str) and (len(delimiter) == 1 or delimiter == "whitespace")):
        raise TableError(f"[table].delimiter must be one character or \"whitespace\", got "
                         f"{delimiter!r}")  # fmt: skip
    return delimiter


def read_table(text: str, spec: DatasetSpec,
               still: bool = False) -> tuple[FloatArray, list[str]]:  # fmt: skip
    """A tracker table's rows as records (:data:`mocapik.ingest.reader.RECORD_COLUMNS`).

    ``spec.table`` says where the columns are; a wide table's sensors are [table].sensors, else
    [birds]'s numbers, and the landmark tracks ([landmark_tracks]: position columns only).
    Rows keep the file's order (a wide row gives one record per sensor, in sensor order). A
    sample whose quality exceeds [tracker].max_quality is a dropout.

    Raises:
        TrialError: a named column is missing, or the table cannot be read.
    """
    table = spec.table
    assert table is not None  # kind tracker-table: dataset.toml's check made it
    notes: list[str] = []
    frame = _frame(text, table)
    groups = _column_groups(table, spec)
    values = _values(frame, table, groups, notes)
    time_s = values[table.time] * SECONDS_PER_TIME_UNIT[table.time_unit]
    parts = [_sensor_records(values, time_s, k, cols, spec, notes, still)
             for k, cols in groups]  # fmt: skip
    if table.layout == "long":
        return parts[0], notes
    return np.stack(parts, axis=1).reshape(-1, parts[0].shape[1]), notes


def _column_groups(table: TableSpec, spec: DatasetSpec) -> list[tuple[int | None, list[str]]]:
    """Per sensor (None: a long table's one group), its position, orientation, quality columns."""
    if table.layout == "long":
        return [(None, _sensor_columns(table, None))]
    listed = table.sensors or tuple(sorted(spec.birds))
    wide = (*listed, *(k for k in sorted(spec.tracks) if k not in listed))
    return [(k, _sensor_columns(table, k, k in spec.tracks)) for k in wide]


def _values(frame: pd.DataFrame, table: TableSpec, groups: list[tuple[int | None, list[str]]],
            notes: list[str]) -> dict[str, FloatArray]:  # fmt: skip
    """Every column the table names, as numbers (a sensor column of names mapped to numbers)."""
    wanted = [table.time] + ([table.sensor] if table.layout == "long" else []) + [
        c for _, cols in groups for c in cols]  # fmt: skip
    missing = [c for c in dict.fromkeys(wanted) if c not in frame.columns]
    if missing:
        hint = separator_hint([str(c) for c in frame.columns], "set [table].delimiter to {sep}",
                              table.delimiter)  # fmt: skip
        raise TrialError(f"line {table.skip_rows + 1}: no column {', '.join(map(repr, missing))}"
                         f" as [table] names; the header has {', '.join(map(str, frame.columns))}"
                         f"{hint}")  # fmt: skip
    named = table.layout == "long" and bool(table.sensor_labels)
    values = {c: _numbers(frame[c], c, table.skip_rows, notes) for c in dict.fromkeys(wanted)
              if not (named and c == table.sensor)}
    if named:
        values[table.sensor] = _sensor_numbers(frame[table.sensor], table, notes)
    return values


def _numbers(column: pd.Series, name: str, skip_rows: int, notes: list[str]) -> FloatArray:
    """A column as numbers: as the parser read it, or by :func:`column_numbers` if it holds text."""
    if column.dtype.kind in "fiu":  # every field a number or blank (NaN)
        return np.asarray(column.to_numpy(np.float64), dtype=np.float64)
    return column_numbers(_text(column), name, skip_rows, notes)


def _text(column: pd.Series) -> pd.Series:
    """A column the parser kept as text (a blank field is NaN there) as strings."""
    return column.fillna("").astype(str)


def _sensor_records(values: dict[str, FloatArray], time_s: FloatArray, sensor: int | None,
                    cols: list[str], spec: DatasetSpec, notes: list[str],
                    still: bool = False) -> FloatArray:  # fmt: skip
    """The records of one sensor's columns (a long table's: every sensor's); ``still``: static."""
    table = spec.table
    assert table is not None
    number = values[table.sensor] if sensor is None else np.full(len(time_s), float(sensor))
    position = np.column_stack([values[c] for c in cols[:3]]) * spec.metres_per_unit
    if sensor in spec.tracks:  # a landmark track: its position only
        quat = np.full((len(time_s), 4), np.nan)
    else:
        turn = np.column_stack([values[c] for c in cols[3:3 + len(table.orientation_columns)]])
        quat = _orientation(turn, table, spec, notes, still)
    rows = records(np.column_stack([time_s, number, position]), quat)
    if table.quality is not None:
        rows = with_quality_threshold(rows, values[cols[-1]], spec.max_quality, notes)
    return rows


def with_quality_threshold(rows: FloatArray, quality: FloatArray, threshold: float | None,
                           notes: list[str]) -> FloatArray:  # fmt: skip
    """Rows whose quality exceeds ``threshold`` made dropouts (all but time and sensor NaN)."""
    if threshold is None:
        return rows
    worse = quality > threshold
    if worse.any():
        notes.append(Repair(f"{int(worse.sum())} sample(s) with quality above "
                            f"[tracker].max_quality = {threshold:g} dropped", sensor=0,
                            kind="quality_dropped", number=int(worse.sum())))  # fmt: skip
        rows = rows.copy()
        rows[worse, 2:] = np.nan
    return rows


def _sensor_columns(table: TableSpec, sensor: int | None, track: bool = False) -> list[str]:
    names = [*table.position, *([] if track else table.orientation_columns)]
    if table.quality is not None:
        names.append(table.quality)
    if sensor is None:
        return names
    label = dict(table.sensor_labels).get(sensor, str(sensor))
    return [n.replace("{n}", label) for n in names]


def _sensor_numbers(column: pd.Series, table: TableSpec, notes: list[str]) -> FloatArray:
    """A long table's sensor column of names ([table].sensor_labels) or numbers, as numbers."""
    if column.dtype.kind in "fiu":  # numbers only, no label
        return np.asarray(column.to_numpy(np.float64), dtype=np.float64)
    number = {label: float(k) for k, label in table.sensor_labels}
    text = _text(column).str.strip()
    named = text.map(number)
    values = named.fillna(pd.to_numeric(text, errors="coerce")).to_numpy(np.float64)
    unknown = np.isnan(values) & text.ne("").to_numpy()
    if unknown.any():
        first = int(np.flatnonzero(unknown)[0])
        notes.append(Repair(f"{int(unknown.sum())} row(s) with a sensor that is neither a number "
                            f"nor one of [table].sensor_labels (first: line "
                            f"{first + table.skip_rows + 2}, {text.iloc[first]!r}) dropped",
                            sensor=0, kind="text_rows_dropped",
                            number=int(unknown.sum())))  # fmt: skip
    return np.asarray(values, dtype=np.float64)


def _frame(text: str, table: TableSpec) -> pd.DataFrame:
    sep = r"\s+" if table.delimiter == "whitespace" else table.delimiter
    try:
        # Numbers parsed as the file is read (a column with any text is kept as text, for
        # column_numbers to name it): only a blank field is missing, "nan" is text.
        frame = pd.read_csv(io.StringIO(text), sep=sep, skiprows=table.skip_rows,
                            keep_default_na=False, na_values=[""], on_bad_lines="error",
                            engine="python" if sep == r"\s+" else "c")  # fmt: skip
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise TrialError(f"not a table separated by {table.delimiter!r}: {exc}") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    if len(frame) == 0:
        raise TrialError("no records after the header")
    return frame


def _orientation(turn: FloatArray, table: TableSpec, spec: DatasetSpec,
                 notes: list[str], still: bool = False) -> FloatArray:  # fmt: skip
    """(N, 3 | 4 | 9) orientation columns as unit quaternions (x, y, z, w); NaN: no rotation."""
    from scipy.spatial.transform import Rotation

    if table.orientation == "quaternion":
        q_wxyz = turn if table.quaternion_order == "wxyz" else turn[:, [3, 0, 1, 2]]
        return unit_quaternions(q_wxyz, notes)
    if table.orientation == "euler":
        check_angle_unit(turn, spec, still=still)
        order = table.euler_order if table.euler_convention == "intrinsic" else (
            table.euler_order.lower())  # fmt: skip
        out = np.full((len(turn), 4), np.nan)
        finite = np.all(np.isfinite(turn), axis=1)
        if finite.any():
            with warnings.catch_warnings():  # gimbal lock: the angles still give the rotation
                warnings.simplefilter("ignore", UserWarning)
                radians = turn[finite] * spec.radians_per_unit
                out[finite] = Rotation.from_euler(order, radians).as_quat()
        return out
    matrices = turn.reshape(-1, 3, 3)
    if table.matrix_order == "column":
        matrices = np.swapaxes(matrices, 1, 2)
    gram = np.einsum("nij,nkj->nik", matrices, matrices) - np.eye(3)
    bad = ~(np.abs(gram).reshape(len(turn), -1).max(axis=1) <= ROTATION_TOLERANCE)
    bad |= ~(np.linalg.det(np.where(np.isfinite(matrices), matrices, 0.0)) > 0.0)
    blank = ~np.all(np.isfinite(turn), axis=1)
    _note_no_rotation(bad & ~blank, "rotation matrix (not orthonormal)", notes)
    return quaternions_of(np.where(bad[:, None, None], np.nan, matrices))


def unit_quaternions(q_wxyz: FloatArray, notes: list[str]) -> FloatArray:
    """(N, 4) scalar-first quaternions as unit (x, y, z, w); NaN where no rotation (noted)."""
    norm = np.linalg.norm(q_wxyz, axis=1)
    bad = ~(np.abs(norm - 1.0) <= UNIT_QUATERNION_TOLERANCE)
    # Blank fields are counted with the other blanks by the cleaning (a landmark track has no
    # orientation at all); a zero or scaled quaternion is noted here.
    _note_no_rotation(bad & np.isfinite(norm), "unit quaternion (a zero or scaled orientation)",
                      notes)  # fmt: skip
    return np.asarray(q_wxyz[:, [1, 2, 3, 0]] / np.where(bad, np.nan, norm)[:, None],
                      dtype=np.float64)  # fmt: skip


def _note_no_rotation(bad: NDArray[np.bool_], what: str, notes: list[str]) -> None:
    if bad.any():
        notes.append(Repair(f"{int(bad.sum())} sample(s) with no {what} dropped", sensor=0,
                            kind="no_rotation_dropped", number=int(bad.sum())))  # fmt: skip
