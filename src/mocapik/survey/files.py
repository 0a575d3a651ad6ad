"""What one raw file is, read from the file alone: kind, rate, labels, duration, gaps, stillness.

Pure readers with a thin shell: :func:`survey_file` opens the file; the rest works on arrays.
Positions are [m] in the file's own lab frame (C3D and TRC carry their unit; a tracker log's
unit is a guess from its numbers, said so).
"""

from __future__ import annotations

import dataclasses
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.errors import MocapikError
from mocapik.ingest.records import RAW_COLUMNS
from mocapik.ingest.tracker_table import SECONDS_PER_TIME_UNIT
from mocapik.ingest.trackers import NDI, TRAKSTAR

FloatArray = NDArray[np.float64]

RECORDING_SUFFIXES = (".c3d", ".trc", ".csv", ".tsv", ".txt", ".log")
STILL_BLOCK_S = 0.5  # stillness is judged block by block
STILL_RANGE_M = 0.015  # in a still block no marker or sensor moves farther than this
MIN_STILL_S = 1.0  # a still stretch shorter than this is no static trial
# Header -> kind: the readers' own layouts (docs/recordings.md), by their first fields.
HEADERS = {
    "flock-of-birds": RAW_COLUMNS,
    "trakstar": TRAKSTAR[:8],
    "ndi": tuple(c.lower() for c in NDI[:9]),
}
TIME_SCALE = {"flock-of-birds": 1.0, "trakstar": 1e-3, "ndi": 1.0, "polhemus-liberty": 1.0}


class SurveyError(MocapikError):
    """A file cannot be surveyed (the message says which and why)."""


@dataclass(frozen=True, eq=False)
class FileFacts:
    """One raw file, as far as the file itself tells.

    Attributes:
        path: relative to the folder surveyed.
        kind: its [tracker].kind, or "" when mocapik reads no such file.
        evidence: why that kind (or why none).
        rate_hz: its sample rate [Hz]; duration_s, frames: its length.
        labels: marker labels, sensor numbers as text, or segment labels.
        missing: the share of marker (or sensor) samples not seen.
        still: (start_s, end_s) stretches of at least :data:`MIN_STILL_S` where nothing moved
            more than :data:`STILL_RANGE_M` within each :data:`STILL_BLOCK_S` block.
        xyz_m: (T, M, 3) positions [m] (markers or sensors), NaN where not seen.
        unit: the length unit of the file's numbers, and how it is known.
        position_only: sensors with no orientation (tracker logs).
        table: a ``tracker-table``'s [table], as its column names gave it (:func:`table_layout`).
        unit_declared: False for a C3D whose POINT:UNITS is empty (read as mm, C3D's default).
    """

    path: Path
    kind: str
    evidence: str
    rate_hz: float = float("nan")
    duration_s: float = 0.0
    frames: int = 0
    labels: tuple[str, ...] = ()
    missing: float = 0.0
    still: tuple[tuple[float, float], ...] = ()
    xyz_m: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    unit: tuple[str, str] = ("m", "")
    position_only: tuple[str, ...] = ()
    table: dict[str, object] | None = None
    unit_declared: bool = True

    @property
    def frame_rate_hz(self) -> float:
        """Frames of ``xyz_m`` per second (a polled log has more rows than samples)."""
        return self.frames / self.duration_s if self.duration_s > 0 else self.rate_hz

    @property
    def still_share(self) -> float:
        """The share of the file's duration that is still."""
        total = sum(b - a for a, b in self.still)
        return total / self.duration_s if self.duration_s > 0 else 0.0


def survey_file(path: Path, root: Path) -> FileFacts:
    """The facts of one file under ``root`` (a file mocapik cannot read gets kind "")."""
    rel = path.relative_to(root)
    suffix = path.suffix.lower()
    try:
        if suffix in (".c3d", ".trc"):
            return _optical(path, rel)
        return _log(path, rel)
    except (OSError, UnicodeDecodeError, ValueError, MocapikError) as exc:
        return FileFacts(rel, "", f"not read: {exc}")


def _optical(path: Path, rel: Path) -> FileFacts:
    from mocapik.ingest.c3d_file import read_c3d
    from mocapik.ingest.markers import c3d_markers, read_marker_file

    if path.suffix.lower() == ".c3d":
        content = read_c3d(path, rotations=True)
        if content.rotations is not None and content.rotation_labels:
            n = content.rotations.shape[-1]
            points = segment_points(content.rotations)
            return FileFacts(rel, "c3d-segments", "a C3D ROTATION group (segment poses): "
                             f"{len(content.rotation_labels)} segments",
                             content.rotation_rate_hz, n / content.rotation_rate_hz, n,
                             content.rotation_labels, _missing(points),
                             still_stretches(points, content.rotation_rate_hz),
                             unit=("m", "POINT:UNITS"),
                             unit_declared=content.unit_declared)  # fmt: skip
        unit_note, declared = "its own POINT:UNITS", content.unit_declared
        rate, rate_note = content.point_rate_hz, "POINT:RATE"
        trial = c3d_markers(content)
    else:
        trial = read_marker_file(path)
        dt = np.diff(trial.time_s)
        rate = float(1.0 / np.median(dt)) if len(dt) else float("nan")
        unit_note, rate_note, declared = "its Units field", "its Time column", True
    xyz = trial.xyz_m
    return FileFacts(rel, "c3d-markers", f"marker positions ({len(trial.labels)} markers, rate "
                     f"from {rate_note})", float(rate), len(trial.time_s) / float(rate),
                     len(trial.time_s), trial.labels, _missing(xyz),
                     still_stretches(xyz, float(rate)), xyz, ("m", unit_note),
                     unit_declared=declared)  # fmt: skip


# A wide table's sensor columns: a prefix, the sensor's number, a separator, the quantity.
SENSOR_COLUMN = re.compile(r"(?P<pre>.*?[^\d])?(?P<n>\d+)(?P<sep>[_ .]?)(?P<what>[A-Za-z]\w*)")
POSITIONS = (("x", "y", "z"), ("tx", "ty", "tz"), ("px", "py", "pz"))
ORIENTATIONS: tuple[tuple[str, tuple[str, ...], dict[str, str]], ...] = (  # [table].orientation,
    # its columns' quantities, and their order's key
    ("matrix", ("r11", "r12", "r13", "r21", "r22", "r23", "r31", "r32", "r33"), {}),
    ("quaternion", ("qw", "qx", "qy", "qz"), {"quaternion_order": "wxyz"}),
    ("quaternion", ("q0", "qx", "qy", "qz"), {"quaternion_order": "wxyz"}),
    ("quaternion", ("q0", "q1", "q2", "q3"), {"quaternion_order": "wxyz"}),
    ("euler", ("azimuth", "elevation", "roll"), {"euler_order": "ZYX"}),
)


def table_layout(names: tuple[str, ...], sep: str) -> dict[str, object] | None:
    """A ``[table]`` for a wide tracker table whose column names say what they hold, or None.

    ``names``: its header as written. Wanted: a time column (``time`` in its name; ``us`` or
    ``ms`` at its end, or ``micro``/``milli`` in it, give the unit, else seconds) and, for the
    same sensor numbers, x, y, z position columns and an orientation's: a rotation matrix
    (``r11`` ... ``r33``), a quaternion (``qw qx qy qz`` and the like) or the Flock of Birds'
    Euler angles (``azimuth elevation roll``), each named prefix, number, separator, quantity
    (``s1_x``, ``s1_r11``). Only what the names show is taken: the file's numbers are judged by
    the reading, and by `mocapik check`.
    """
    time = next((c for c in names if "time" in c.lower()), None)
    if time is None:
        return None
    low = time.lower()
    unit = ("us" if re.search(r"(^|[^a-z])us\W*$|micro", low) else
            "ms" if re.search(r"(^|[^a-z])ms\W*$|milli", low) else "s")  # fmt: skip
    found: dict[tuple[str, str], dict[str, set[int]]] = {}
    spelt: dict[tuple[str, str, str], str] = {}  # as the file writes each quantity
    for c in names:
        m = SENSOR_COLUMN.fullmatch(c)
        if m:
            key, what = (m.group("pre") or "", m.group("sep")), m.group("what")
            found.setdefault(key, {}).setdefault(what.lower(), set()).add(int(m.group("n")))
            spelt[(*key, what.lower())] = what
    for (pre, between), quantities in found.items():
        def column(what: str, pre: str = pre, between: str = between) -> str:
            return f"{pre}{{n}}{between}{spelt[(pre, between, what)]}"

        for axes in POSITIONS:
            if not all(a in quantities for a in axes):
                continue
            sensors = set.intersection(*(quantities[a] for a in axes))
            for orientation, parts, order in ORIENTATIONS:
                if parts[0] in quantities and all(
                        sensors <= quantities.get(q, set()) for q in parts):  # fmt: skip
                    return {"layout": "wide", "delimiter": sep, "time": time,
                            "time_unit": unit, "position": [column(a) for a in axes],
                            "orientation": orientation,
                            "orientation_columns": [column(q) for q in parts], **order,
                            "sensors": sorted(sensors)}  # fmt: skip
    return None


def header_kind(first: str) -> tuple[str, tuple[str, ...], str]:
    """A log's kind from its first line ("" if none), its header (lower case), its separator."""
    sep = "\t" if first.count("\t") > first.count(",") else ","
    header = tuple(h.strip().lower() for h in first.split(sep))
    kind = next((k for k, cols in HEADERS.items() if header[:len(cols)] == cols), "")
    if not kind and header and header[0] == "time" and "w1" in header:
        kind = "polhemus-liberty"
    return kind, header, sep


# (positions (T, S, 3) in the log's unit, sensors, oriented sensors, frame times [s], rate [Hz])
Sensors = tuple[FloatArray, list[int], set[int], FloatArray, float]


def _wide(frame: pd.DataFrame, time: FloatArray) -> Sensors:
    """A row per time, the sensors side by side (Polhemus)."""
    sensors = sorted({int(m.group(1)) for c in frame.columns
                      if (m := re.fullmatch(r"loc(\d+)_x", c))})  # fmt: skip
    numbers, col = _as_numbers(frame)
    xyz = np.stack([numbers[:, [col[f"loc{s}_{a}"] for a in "xyz"]] for s in sensors], axis=1)
    oriented = {s for s in sensors if f"w{s}" in frame.columns}
    rates = [sample_rate_hz(time, numbers[:, [col[c] for c in (
        f"w{s}", f"x{s}", f"y{s}", f"z{s}", f"loc{s}_x", f"loc{s}_y", f"loc{s}_z") if c in col]])
        for s in sensors]  # fmt: skip
    return xyz, sensors, oriented, time, float(np.nanmedian(rates)) if rates else np.nan


def _as_numbers(frame: pd.DataFrame) -> tuple[FloatArray, dict[str, int]]:
    """(rows, columns) of ``frame`` as numbers, a field that is not one NaN; each column's index.

    Column by column: one already read as numbers is taken as it is (converting every column
    of every sensor's rows took 80 % of init's time on tracker logs).
    """
    numbers = np.column_stack([
        frame[c].to_numpy(np.float64) if pd.api.types.is_numeric_dtype(frame[c])
        else pd.to_numeric(frame[c], errors="coerce").to_numpy(np.float64)
        for c in frame.columns]).reshape(len(frame), len(frame.columns))  # fmt: skip
    return numbers, {str(c): k for k, c in enumerate(frame.columns)}


def _long(frame: pd.DataFrame, time: FloatArray, sensor_col: str, kind: str) -> Sensors:
    """A row per sensor sample.

    The sensors are sampled a little apart in time: frame k of every sensor is its k-th sample.
    """
    numbers, col = _as_numbers(frame)
    ids = numbers[:, col[sensor_col]]
    sensors = sorted(int(s) for s in np.unique(ids[np.isfinite(ids)]))
    pos_cols = ["x", "y", "z"] if kind != "ndi" else ["tx", "ty", "tz"]
    counts = [int(np.sum(ids == s)) for s in sensors]
    xyz = np.full((max(counts, default=0), len(sensors), 3), np.nan)
    values, position = numbers[:, 1:], numbers[:, [col[c] for c in pos_cols]]
    angle = numbers[:, col["azimuth" if kind != "ndi" else "q0"]]
    rates = []
    oriented = set()
    for k, s in enumerate(sensors):
        rows = ids == s
        xyz[:counts[k], k] = position[rows]
        rates.append(sample_rate_hz(time[rows], values[rows]))
        if np.isfinite(angle[rows]).any():
            oriented.add(s)
    t = time[ids == sensors[0]] if sensors else time
    return xyz, sensors, oriented, t, float(np.nanmedian(rates)) if rates else np.nan


def _log(path: Path, rel: Path) -> FileFacts:
    first = path.read_text(encoding="utf-8-sig").split("\n", 1)[0]
    kind, header, sep = header_kind(first)
    if not kind:
        table = table_layout(tuple(h.strip() for h in first.split(sep)), sep)
        if table is not None:
            return _table_log(path, rel, table)
        return FileFacts(rel, "", f"header {first[:60]!r} is no layout mocapik knows: describe "
                         "its columns in a [table] (kind tracker-table, docs/recordings.md)")
    frame = pd.read_csv(path, sep=sep, encoding="utf-8-sig")
    frame.columns = [str(c).strip().lower() for c in frame.columns]
    time = pd.to_numeric(frame[header[0]], errors="coerce").to_numpy(np.float64)
    time = time * TIME_SCALE[kind]
    xyz, sensors, oriented, t, rate = (_wide(frame, time) if kind == "polhemus-liberty"
                                       else _long(frame, time, header[1], kind))  # fmt: skip
    return FileFacts(rel, kind, f"its header: {', '.join(header[:4])}, ...", rate,
                     float(t[-1] - t[0]) if len(t) else 0.0, len(t),
                     tuple(str(s) for s in sensors), _missing(xyz), (), xyz, ("", ""),
                     tuple(str(s) for s in sensors if s not in oriented))  # fmt: skip


def _table_log(path: Path, rel: Path, table: dict[str, object]) -> FileFacts:
    """A wide tracker table read by the ``[table]`` its column names gave."""
    frame = pd.read_csv(path, sep=str(table["delimiter"]), encoding="utf-8-sig")
    frame.columns = [str(c).strip() for c in frame.columns]
    scale = SECONDS_PER_TIME_UNIT[str(table["time_unit"])]
    time = pd.to_numeric(frame[str(table["time"])], errors="coerce").to_numpy(np.float64) * scale
    sensors = list(table["sensors"])  # type: ignore[call-overload]
    position = [str(c) for c in table["position"]]  # type: ignore[attr-defined]
    turns = [str(c) for c in table["orientation_columns"]]  # type: ignore[attr-defined]
    numbers, col = _as_numbers(frame)
    xyz = np.stack([numbers[:, [col[c.format(n=s)] for c in position]] for s in sensors], axis=1)
    rates = [sample_rate_hz(time, numbers[:, [col[c.format(n=s)] for c in (*position, *turns)]])
             for s in sensors]  # fmt: skip
    shown = ", ".join([str(table["time"]), *(c.format(n=sensors[0]) for c in position[:1]),
                       turns[0].format(n=sensors[0])])  # fmt: skip
    return FileFacts(rel, "tracker-table", f"a wide table whose column names say what they "
                     f"hold ({shown}, ...: {table['orientation']} orientations, time in "
                     f"{table['time_unit']})", float(np.nanmedian(rates)),
                     float(time[-1] - time[0]) if len(time) else 0.0, len(time),
                     tuple(str(s) for s in sensors), _missing(xyz), (), xyz, ("", ""),
                     table=table)  # fmt: skip


BODY_SPAN_M = (0.15, 4.0)  # a seated upper body's markers: the diagonal of their bounding box


def body_span_m(xyz_m: FloatArray) -> float:
    """The median over frames of the diagonal of the markers' bounding box [m] (NaN if none).

    ``xyz_m``: (T, M, 3); a frame that sees fewer than two markers does not count.
    """
    seen = np.sum(np.all(np.isfinite(xyz_m), axis=2), axis=1) >= 2
    if not seen.any():
        return float("nan")
    box = np.nanmax(xyz_m[seen], axis=1) - np.nanmin(xyz_m[seen], axis=1)
    return float(np.median(np.linalg.norm(box, axis=1)))


def unit_of_empty(spans_mm_m: list[float]) -> tuple[str, str] | None:
    """The length unit of C3D files whose POINT:UNITS is empty, from their markers' spans.

    ``spans_mm_m``: each file's :func:`body_span_m` with its numbers read as mm (C3D's
    default). mm where that puts the median in :data:`BODY_SPAN_M`; else the first of m, cm,
    in that does, with the evidence; None where none does (the files are not a body's).
    """
    from mocapik.ingest.spec import METRES_PER_UNIT

    span = float(np.nanmedian(spans_mm_m)) if spans_mm_m else float("nan")
    if not np.isfinite(span):
        return None
    for unit in ("mm", "m", "cm", "in"):
        scaled = span * METRES_PER_UNIT[unit] / METRES_PER_UNIT["mm"]
        if BODY_SPAN_M[0] <= scaled <= BODY_SPAN_M[1]:
            return unit, (f"POINT:UNITS empty in {len(spans_mm_m)} file(s): their markers span "
                          f"{scaled:.2f} m read as {unit} (median; {span:.3g} m as mm, C3D's "
                          f"default; a seated body spans {BODY_SPAN_M[0]:g}-{BODY_SPAN_M[1]:g} "
                          "m)")  # fmt: skip
    return None


def rescaled(f: FileFacts, factor: float, unit: tuple[str, str]) -> FileFacts:
    """A file's facts with its positions times ``factor`` and ``unit``, its stillness judged."""
    xyz = f.xyz_m * factor
    return dataclasses.replace(f, xyz_m=xyz, unit=unit,
                               still=still_stretches(xyz, f.frame_rate_hz))  # fmt: skip


def in_unit(f: FileFacts, unit: tuple[str, str]) -> FileFacts:
    """A tracker log's facts with its positions in [m] by ``unit`` and its stillness judged."""
    from mocapik.ingest.spec import METRES_PER_UNIT

    return rescaled(f, METRES_PER_UNIT[unit[0]], unit)


def guess_unit(distances: list[float]) -> tuple[str, str]:
    """Tracker logs' length unit from how far their sensors are from the transmitter.

    ``distances``: per file, the median distance of its positions from the origin, in the
    log's numbers. Sensors work 0.05-3 m from a transmitter: the unit that puts the median of
    the files' in that range is taken (inches and cm overlap: cm, said so).
    """
    from mocapik.ingest.spec import METRES_PER_UNIT

    finite = [d for d in distances if np.isfinite(d)]
    typical = float(np.median(finite)) if finite else float("nan")
    for unit in ("m", "cm", "mm"):
        if 0.05 <= typical * METRES_PER_UNIT[unit] <= 3.0:
            return unit, (f"a guess: the sensors are {typical:.3g} {unit} from the transmitter "
                          "(median)" + (" (or inches: CHECK)" if unit == "cm" else ""))
    return "m", f"unknown: the sensors are {typical:.3g} from the transmitter: CHECK"


def transmitter_distance(f: FileFacts) -> float:
    """The median distance of a log's positions from its origin (the transmitter), raw units."""
    d = np.linalg.norm(f.xyz_m, axis=-1)
    return float(np.nanmedian(d)) if np.isfinite(d).any() else float("nan")


def sample_rate_hz(time_s: FloatArray, poses: FloatArray) -> float:
    """Samples per second of one sensor, as the cleaning counts them.

    ``poses`` (T, k): a run of exactly repeated poses (a log polled faster than the tracker
    updates) counts its first and last row only, so the rate is that of the tracker's samples.
    """
    if len(time_s) < 2 or not time_s[-1] > time_s[0]:
        return float("nan")
    same = np.all(np.diff(poses, axis=0) == 0, axis=1)
    inner = np.concatenate([[False], same[:-1] & same[1:], [False]])  # inside a run
    return float((len(time_s) - inner.sum() - 1) / (time_s[-1] - time_s[0]))


SEGMENT_AXIS_M = 0.1  # a segment's stillness: its origin and points this far along its axes


def segment_points(poses: FloatArray) -> FloatArray:
    """(T, 4 S, 3) [m]: each segment's origin and points along its axes, from poses (4, 4, S, T).

    C3D ROTATION poses; the points lie :data:`SEGMENT_AXIS_M` along each axis, so that a
    segment turning on the spot moves them (8.6 degrees: the 15 mm a still block allows).
    """
    rot, origin = poses[:3, :3], poses[:3, 3]  # (3, 3, S, T), (3, S, T)
    ends = origin[:, None] + SEGMENT_AXIS_M * rot  # (3, 3 axes, S, T)
    points = np.concatenate([origin[:, None], ends], axis=1)  # (3, 4, S, T)
    return np.ascontiguousarray(np.transpose(points, (3, 2, 1, 0)).reshape(poses.shape[-1], -1, 3))


def _missing(xyz: FloatArray) -> float:
    return float(np.mean(~np.isfinite(xyz[..., 0]))) if xyz.size else 0.0


def still_stretches(xyz: FloatArray, rate_hz: float) -> tuple[tuple[float, float], ...]:
    """(start_s, end_s) of every still stretch of at least :data:`MIN_STILL_S`.

    ``xyz``: (T, M, 3) [m]. A block of :data:`STILL_BLOCK_S` is still when no point seen in it
    spans more than :data:`STILL_RANGE_M`, and at least half the points are seen. The file's
    last samples, fewer than a block, are a block of their own where they are 2 or more (a
    static file is any length: its tail had been left out, and a 1.3 s file was 77 % still).
    """
    if not (np.isfinite(rate_hz) and rate_hz > 0) or xyz.shape[0] == 0:
        return ()
    block = max(2, round(STILL_BLOCK_S * rate_hz))
    n_blocks = xyz.shape[0] // block + (xyz.shape[0] % block >= 2)
    out: list[tuple[float, float]] = []
    run_start = None
    for b in range(n_blocks + 1):
        still = False
        if b < n_blocks:
            part = xyz[b * block:(b + 1) * block]
            seen = np.isfinite(part[..., 0]).any(axis=0)
            if seen.mean() >= 0.5:
                with warnings.catch_warnings():  # a point unseen in the block: all-NaN
                    warnings.simplefilter("ignore", RuntimeWarning)
                    span = np.linalg.norm(np.nanmax(part[:, seen], axis=0)
                                          - np.nanmin(part[:, seen], axis=0), axis=-1)
                still = bool(np.all(span <= STILL_RANGE_M))
        if still and run_start is None:
            run_start = b
        elif not still and run_start is not None:
            start_s, end_s = run_start * block / rate_hz, min(b * block, len(xyz)) / rate_hz
            if end_s - start_s >= MIN_STILL_S - 1e-9:
                out.append((round(start_s, 3), round(end_s, 3)))
            run_start = None
    return tuple(out)
