"""Today's 6-DOF tracker logs as records (:data:`mocapik.ingest.reader.RECORD_COLUMNS`).

One preset per common log ([tracker].kind; docs/recordings.md shows each with an example):

- ``polhemus-liberty``: one row per time, the sensors side by side (a wide table), as the
  Polhemus PDI / Liberty tools export it: ``Time,w1,x1,y1,z1,...,loc1_x,loc1_y,loc1_z,...``;
  time in seconds (epoch seconds work as they are), quaternions scalar first, positions in
  [units].length.
- ``trakstar``: one row per sensor sample (a long table), as NDI / Ascension trakSTAR and
  driveBAY logs: ``time,sensor,x,y,z,azimuth,elevation,roll,quality``; time in
  milliseconds, angles ZYX (as the Flock of Birds) in [units].angle, positions in
  [units].length (mm, usually).
- ``ndi``: one row per tool sample, as NDI Aurora / Polaris logs: ``time,tool,Q0,Qx,Qy,Qz,
  Tx,Ty,Tz,Error``; time in seconds, quaternions scalar first, positions in [units].length
  (mm, usually), the RMS error of the fit.

The sensor (tool) number is the bird number of [birds]. A quality or error column drops the
samples above [tracker].max_quality, if that is set. Samples repeated because the log polls
faster than the tracker updates are collapsed by the cleaning (they are neither dropouts nor
information).
"""

from __future__ import annotations

import re

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.records import (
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
from mocapik.ingest.tracker_table import unit_quaternions, with_quality_threshold

FloatArray = NDArray[np.float64]

TRAKSTAR = ("time", "sensor", "x", "y", "z", "azimuth", "elevation", "roll", "quality")
NDI = ("time", "tool", "Q0", "Qx", "Qy", "Qz", "Tx", "Ty", "Tz", "Error")


def read_polhemus(text: str, spec: DatasetSpec,
                  still: bool = False) -> tuple[FloatArray, list[str]]:  # fmt: skip
    """Kind ``polhemus-liberty``: a wide log's rows as records (see the module docstring).

    Raises:
        TrialError: the header is not the preset's, or the table cannot be read.
    """
    notes: list[str] = []
    return _polhemus(text, csv_header(text), spec, notes), notes


def read_long_log(text: str, spec: DatasetSpec,
                  still: bool = False) -> tuple[FloatArray, list[str]]:  # fmt: skip
    """Kinds ``trakstar`` and ``ndi``: a long log's rows as records (the module docstring).

    ``still``: a static trial (no angle-unit check from small angles).

    Raises:
        TrialError: the header is not the preset's, or the table cannot be read.
    """
    notes: list[str] = []
    return _long(text, csv_header(text), spec, notes, still), notes


def _polhemus(text: str, header: tuple[str, ...], spec: DatasetSpec,
              notes: list[str]) -> FloatArray:  # fmt: skip
    sensors = sorted(int(m.group(1)) for h in header if (m := re.fullmatch(r"w(\d+)", h)))
    if not sensors:
        refuse_position_only(header, ("w1", "x1", "y1", "z1"), spec.kind)
    tracks = sorted(k for k in spec.tracks if k not in sensors)  # position only: loc columns
    expected = ["Time"] + [f"{c}{k}" for k in sensors for c in "wxyz"] + [
        f"loc{k}_{a}" for k in (*sensors, *tracks) for a in "xyz"]  # fmt: skip
    if not sensors or sorted(header) != sorted(expected):
        raise TrialError("line 1: a polhemus-liberty log has the header Time,w1,x1,y1,z1,..., "
                         "loc1_x,loc1_y,loc1_z,... (one w, x, y, z and loc_x, loc_y, loc_z per "
                         f"sensor); got {','.join(header)}{header_hint(header, expected)}")
    table = float_table(text, header, notes)
    col = {h: k for k, h in enumerate(header)}
    parts = []
    for k in (*sensors, *tracks):
        time_bird_pos = np.column_stack([
            table[:, col["Time"]], np.full(len(table), float(k)),
            table[:, [col[f"loc{k}_{a}"] for a in "xyz"]] * spec.metres_per_unit,
        ])  # fmt: skip
        quat = np.full((len(table), 4), np.nan) if k in tracks else unit_quaternions(
            table[:, [col[f"{c}{k}"] for c in "wxyz"]], notes)  # fmt: skip
        parts.append(records(time_bird_pos, quat))
    # In file order: row k of the file gives records k * n ... k * n + n - 1, one per sensor.
    return np.stack(parts, axis=1).reshape(-1, parts[0].shape[1])


def _long(text: str, header: tuple[str, ...], spec: DatasetSpec,
          notes: list[str], still: bool = False) -> FloatArray:  # fmt: skip
    columns = TRAKSTAR if spec.kind == "trakstar" else NDI
    refuse_position_only(header, ("azimuth", "elevation", "roll") if spec.kind == "trakstar"
                         else ("Q0", "Qx", "Qy", "Qz"), spec.kind)  # fmt: skip
    if header != columns:
        raise TrialError(f"line 1: a {spec.kind} log has the header {','.join(columns)}; got "
                         f"{','.join(header)}{header_hint(header, columns)}")  # fmt: skip
    table = float_table(text, columns, notes)
    if spec.kind == "trakstar":
        time_s = table[:, 0] / 1000.0  # milliseconds
        check_angle_unit(table[:, 5:8], spec, still=still)
        angles = table[:, 5:8] * spec.radians_per_unit
        quat = euler_zyx_quaternions(*angles.T)
        position = table[:, 2:5]
    else:
        time_s = table[:, 0]
        quat = unit_quaternions(table[:, 2:6], notes)
        position = table[:, 6:9]
    rows = records(np.column_stack([time_s, table[:, 1], position * spec.metres_per_unit]), quat)
    return with_quality_threshold(rows, table[:, -1], spec.max_quality, notes)
