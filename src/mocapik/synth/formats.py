"""A synthetic dataset's raw files in another recording kind (``mocapik synth --format``).

The generator writes Flock-of-Birds style records; this rewrites each raw file as the log of
one of today's 6-DOF trackers (:mod:`mocapik.ingest.trackers` reads them), with the same
samples, and sets dataset.toml's [tracker].kind. Positions stay in the dataset's length unit;
orientations become what the kind logs (scalar-first quaternions, or trakSTAR's ZYX Euler
angles in degrees). A wide log (``polhemus-liberty``) has one row per time with every sensor:
row k holds each sensor's k-th sample, at the first sensor's time (the others' clocks lag by
the generator's few milliseconds).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from mocapik.ingest.kinds import KINDS
from mocapik.ingest.metadata import read_spec
from mocapik.ingest.reader import read_records
from mocapik.linkage import Linkage
from mocapik.synth.rows import rows_by_sensor, rows_text
from mocapik.synth.sensors import Mounting

if TYPE_CHECKING:
    from mocapik.synth.c3d_format import Occlusion, PlugInGait, SkinMotion

FORMATS = tuple(KINDS)  # a writer for every kind the ingest reads (tests/test_trackers.py)
# The layout `--format tracker-table` writes: the one no preset reads (wide, tab-separated,
# microseconds, rotation matrices), described to the reader by this [table].
TRACKER_TABLE_TOML = """
[table]
layout = "wide"
delimiter = "\\t"
time = "timestamp_us"
time_unit = "us"
position = ["s{n}_x", "s{n}_y", "s{n}_z"]
orientation = "matrix"
orientation_columns = ["s{n}_r11", "s{n}_r12", "s{n}_r13", "s{n}_r21", "s{n}_r22", "s{n}_r23",
                       "s{n}_r31", "s{n}_r32", "s{n}_r33"]
"""


def convert_raw_files(root: Path, kind: str, mountings: dict[str, Mounting] | None = None,
                      linkages: dict[str, Linkage] | None = None, *,
                      skin: SkinMotion | None = None,
                      occlusion: Occlusion | None = None,
                      plug_in_gait: PlugInGait | None = None) -> None:  # fmt: skip
    """Rewrite every raw file of the dataset at ``root`` (being written) as ``kind``.

    ``mountings``, ``linkages``: each subject's truth, which ``c3d-segments`` needs (its
    segment frames are anatomical, not the birds'), and ``c3d-markers`` with ``skin``, its
    markers' soft-tissue artefact, or with ``plug_in_gait`` (Plug-in Gait's markers on the
    subject); ``occlusion``: c3d-markers' samples missing at random.
    """
    if kind == "flock-of-birds":
        return
    if kind == "c3d-markers":
        from mocapik.synth.c3d_format import convert_to_c3d_markers

        if (skin is not None or plug_in_gait is not None) and (mountings is None
                                                               or linkages is None):  # fmt: skip
            raise ValueError("skin motion and Plug-in Gait need the subjects' mountings and "
                             "linkages")  # fmt: skip
        convert_to_c3d_markers(root, skin, mountings or {}, linkages or {}, occlusion,
                               plug_in_gait)  # fmt: skip
        return
    if kind == "c3d-segments":
        from mocapik.synth.c3d_format import convert_to_c3d_segments

        if mountings is None or linkages is None:
            raise ValueError("c3d-segments needs the subjects' mountings and linkages")
        convert_to_c3d_segments(root, mountings, linkages)
        return
    spec = read_spec(root)
    unit = spec.metres_per_unit
    for path in sorted((root / "raw").rglob("*.csv")):
        # A static trial of sensors mounted square holds every angle near 0: read as one.
        rows, _ = read_records(path, spec, still=path.stem == "static")
        path.write_text(_log(rows, kind, unit), encoding="utf-8")
    toml = root / "dataset.toml"
    text = re.sub(r'kind = "flock-of-birds"', f'kind = "{kind}"', toml.read_text("utf-8"), count=1)
    text = text.replace('euler = "zyx"\n', "")
    toml.write_text(text + TRACKER_TABLE_TOML if kind == "tracker-table" else text,
                    encoding="utf-8")  # fmt: skip


def _log(rows: np.ndarray, kind: str, metres_per_unit: float) -> str:
    """One raw file's records (:data:`mocapik.ingest.reader.RECORD_COLUMNS`) as a ``kind`` log."""
    rows = rows[np.all(np.isfinite(rows), axis=1)]
    pos = rows[:, 2:5] / metres_per_unit
    quat_wxyz = rows[:, [8, 5, 6, 7]]
    n = len(rows)
    if kind == "trakstar":
        with warnings.catch_warnings():  # gimbal lock: the angles still give the rotation
            warnings.simplefilter("ignore", UserWarning)
            euler = np.degrees(Rotation.from_quat(rows[:, 5:9]).as_euler("ZYX"))
        columns = {"time": rows[:, 0] * 1000.0, "sensor": rows[:, 1].astype(int),
                   "x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2], "azimuth": euler[:, 0],
                   "elevation": euler[:, 1], "roll": euler[:, 2],
                   "quality": np.zeros(n)}  # fmt: skip
    elif kind == "ndi":
        columns = {"time": rows[:, 0], "tool": rows[:, 1].astype(int), "Q0": quat_wxyz[:, 0],
                   "Qx": quat_wxyz[:, 1], "Qy": quat_wxyz[:, 2], "Qz": quat_wxyz[:, 3],
                   "Tx": pos[:, 0], "Ty": pos[:, 1], "Tz": pos[:, 2],
                   "Error": np.zeros(n)}  # fmt: skip
    elif kind == "polhemus-liberty":
        columns = _wide(rows, pos, quat_wxyz)
    elif kind == "tracker-table":
        return _matrix_table(rows, pos)
    else:
        raise ValueError(f"unknown format {kind!r}; expected one of {', '.join(FORMATS)}")
    return table_text(columns)


def table_text(columns: dict[str, np.ndarray], sep: str = ",") -> str:
    """Columns (equal lengths) as a CSV table, a header line first.

    Integers as they are, floats to 10 significant digits, NaN blank: what pandas'
    ``to_csv(float_format="%.10g")`` writes.
    """
    values = [np.asarray(v) for v in columns.values()]
    formats = tuple("%d" if v.dtype.kind in "iu" else "%.10g" for v in values)
    return sep.join(columns) + "\n" + rows_text(np.column_stack(values), formats, sep)


def _wide(rows: np.ndarray, pos: np.ndarray, quat_wxyz: np.ndarray) -> dict[str, np.ndarray]:
    sensors, mine, n = rows_by_sensor(rows)
    columns: dict[str, np.ndarray] = {"Time": rows[mine[sensors[0]][:n], 0]}
    for k in sensors:
        for c, name in enumerate("wxyz"):
            columns[f"{name}{k}"] = quat_wxyz[mine[k][:n], c]
    for k in sensors:
        for c, axis in enumerate("xyz"):
            columns[f"loc{k}_{axis}"] = pos[mine[k][:n], c]
    return columns


def _matrix_table(rows: np.ndarray, pos: np.ndarray) -> str:
    """The wide, tab-separated table of rotation matrices that TRACKER_TABLE_TOML describes."""
    matrices = Rotation.from_quat(rows[:, 5:9]).as_matrix().reshape(-1, 9)
    sensors, mine, n = rows_by_sensor(rows)
    columns = {"timestamp_us": np.round(rows[mine[sensors[0]][:n], 0] * 1e6)}
    for k in sensors:
        for c, axis in enumerate("xyz"):
            columns[f"s{k}_{axis}"] = pos[mine[k][:n], c]
        for c in range(9):
            columns[f"s{k}_r{c // 3 + 1}{c % 3 + 1}"] = matrices[mine[k][:n], c]
    return table_text(columns, sep="\t")
