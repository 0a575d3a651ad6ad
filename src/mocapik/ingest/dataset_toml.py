"""dataset.toml parsed and checked: what every dataset has, and each kind's own table.

Every problem is collected in one pass; any makes the dataset unusable (IngestError lists them
all). The kind's own table ([markers], [segments], [table]) goes to the kind
(:mod:`mocapik.ingest.kinds`). Positions are converted to [m] here.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from mocapik.body import SEGMENTS
from mocapik.errors import MocapikError
from mocapik.ingest.kinds import KINDS
from mocapik.ingest.problems import IngestError, Problem
from mocapik.ingest.sensor_tables import birds_table, landmark_tracks
from mocapik.ingest.spec import METRES_PER_UNIT, RADIANS_PER_UNIT, DatasetSpec
from mocapik.ingest.table_fields import need_key

# The keys dataset.toml may have, per table ("" is the top level); [birds] has bird numbers.
KNOWN_KEYS: dict[str, tuple[str, ...]] = {
    "": ("name", "format_version", "units", "tracker", "transmitter", "birds", "seat",
         "markers", "segments", "table", "landmark_tracks"),
    "units": ("length", "angle"),
    "tracker": ("kind", "sampling_hz", "euler", "max_quality"),
    "transmitter": ("rotation", "translation"),
    "seat": ("hip_point",),
}


def _unknown_keys(doc: dict[str, Any], fatal: list[Problem]) -> None:
    """Every key dataset.toml has that no reader takes, with the nearest valid one."""
    import difflib

    tables = [("", doc)] + [(t, doc[t]) for t in KNOWN_KEYS if t and isinstance(doc.get(t), dict)]
    for table, values in tables:
        for key in values:
            if key in KNOWN_KEYS[table]:
                continue
            where = f"[{table}].{key}" if table else key
            near = difflib.get_close_matches(key, KNOWN_KEYS[table], n=1)
            hint = f"did you mean {near[0]!r}? " if near else ""
            fatal.append(Problem("dataset.toml", f"unknown key {where}: {hint}expected one of "
                                 f"{', '.join(KNOWN_KEYS[table])}", fatal=True))  # fmt: skip


def read_spec(root: Path) -> DatasetSpec:
    """Parse and check ``root/dataset.toml``.

    Raises:
        IngestError: the folder or the file is missing, not TOML, or has bad values (every
            one found, together).
    """
    root = Path(root)
    doc = _toml_document(root)
    fatal: list[Problem] = []
    _unknown_keys(doc, fatal)
    name = need_key(doc, "name", str, "", fatal)
    version = need_key(doc, "format_version", int, "", fatal)
    if version is not None and version != 1:
        fatal.append(Problem("dataset.toml", f"format_version {version} is not supported "
                             "(expected 1)", fatal=True))  # fmt: skip
    length, angle = _units(doc, fatal)
    rate, kind, max_quality = _tracker(doc, fatal)
    rot, trans = _transmitter(doc, fatal)
    own = _kind_table(doc, kind, root, fatal)
    per_subject = kind in KINDS and KINDS[kind].per_subject
    markers = own if per_subject else None
    table = None if per_subject else own
    if markers is not None and "birds" not in doc:
        birds = {k + 1: seg for k, seg in enumerate(s for s in SEGMENTS if s in markers.tracked)}
    elif kind in MARKER_KINDS and "birds" not in doc:
        birds = {}  # its [markers] or [segments] is broken, and said so: no second complaint
    else:
        birds = birds_table(doc, fatal)
    tracks = landmark_tracks(doc, birds, kind, fatal)
    seat = doc.get("seat", {})
    hip = _matrix(seat.get("hip_point", [0.0, 0.0, 0.0]), (3,), "[seat].hip_point", fatal)
    if fatal:
        raise IngestError(fatal)
    m = METRES_PER_UNIT[str(length)]
    assert rot is not None and trans is not None and hip is not None and rate is not None
    return DatasetSpec(
        root=root, name=str(name), metres_per_unit=m,
        radians_per_unit=RADIANS_PER_UNIT[str(angle)], length_unit=str(length),
        angle_unit=str(angle), sampling_hz=float(rate), rot_tx_to_L=rot,
        pos_tx_in_L_m=trans * m, birds=birds, hip_point_m=hip * m, kind=str(kind),
        max_quality=max_quality, markers=markers, table=table, tracks=tracks,
    )  # fmt: skip


class IncludeError(ValueError):
    """The file a table names (``file = ...``) cannot be read."""


INCLUDING_TABLES = ("markers", "segments", "table")  # the tables that may name a file


def included_files(root: Path) -> list[Path]:
    """The files dataset.toml's tables name (``file = ...``), for the run cache's hash.

    Tolerant: a dataset.toml that cannot be read names none (read_spec reports it).
    """
    try:
        doc = tomllib.loads((Path(root) / "dataset.toml").read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return []
    files = []
    for name in INCLUDING_TABLES:
        table = doc.get(name)
        if isinstance(table, dict) and isinstance(table.get("file"), str):
            files.append(_named_path(Path(root), table["file"]))
    return [f for f in files if f.is_file()]


def _named_path(root: Path, file: str) -> Path:
    """The file a table names: relative to the dataset folder ``root``, or absolute."""
    return Path(file) if Path(file).is_absolute() else root / file


def _kind_table(doc: dict[str, Any], kind: str, root: Path, fatal: list[Problem]) -> Any:
    """The dataset.toml table of the kind's own, parsed by the kind (None: it has none)."""
    for other in KINDS.values():
        if other.table is not None and other.table in doc and other.name != kind:
            fatal.append(Problem("dataset.toml", f"[{other.table}] is for kind {other.name!r}, "
                                 f"not {kind!r}", fatal=True))  # fmt: skip
    own = KINDS.get(kind)
    if own is None or own.table is None or own.parse_table is None:
        return None
    try:
        return own.parse_table(_included(doc.get(own.table), own.table, root))
    except (MocapikError, IncludeError) as exc:  # the kind's own error, or its file's
        fatal.append(Problem("dataset.toml", str(exc), fatal=True))
        return None


def _included(table: Any, name: str, root: Path) -> Any:
    """A dataset.toml table with the file it names (``file = "lab.toml"``) under it.

    The file (relative to the dataset folder, or absolute: one lab's definitions shared by its
    datasets) holds the table's keys, at its top level or in a ``[name]`` table of its own; the
    keys dataset.toml gives beside ``file`` replace the file's, and within a sub-table
    (``clusters``, ``landmarks``, ...) entry by entry.

    Raises:
        IncludeError: ``file`` is not a string, or the file is missing or not TOML.
    """
    if not (isinstance(table, dict) and "file" in table):
        return table
    file = table["file"]
    if not isinstance(file, str) or not file.strip():
        raise IncludeError(f"[{name}].file must be the path of a TOML file, got {file!r}")
    path = _named_path(root, file)
    try:
        base = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise IncludeError(f"[{name}].file = {file!r}: cannot read {path} "
                           f"({exc.strerror or exc})") from None  # fmt: skip
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise IncludeError(f"[{name}].file = {file!r}: {path} is not valid TOML: {exc}") from None
    if isinstance(base.get(name), dict) and len(base) == 1:
        base = base[name]
    if "file" in base:
        raise IncludeError(f"[{name}].file = {file!r}: {path} names a file of its own; one "
                           "level only")  # fmt: skip
    merged = dict(base)
    for key, value in table.items():
        if key == "file":
            continue
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def _toml_document(root: Path) -> dict[str, Any]:
    path = root / "dataset.toml"
    if not root.is_dir():
        raise IngestError([Problem(str(root), "no such dataset directory", fatal=True)])
    if not path.is_file():
        raise IngestError([Problem("dataset.toml", f"missing in {root}: every dataset needs one "
                                   "(see data_schema/contract.json)", fatal=True)])  # fmt: skip
    try:
        return tomllib.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise IngestError([Problem("dataset.toml", f"not UTF-8 text ({exc.reason} at byte "
                                   f"{exc.start})", fatal=True)]) from None  # fmt: skip
    except tomllib.TOMLDecodeError as exc:
        raise IngestError([Problem("dataset.toml", f"not valid TOML: {exc}", fatal=True)]) from None


def _units(doc: dict[str, Any], fatal: list[Problem]) -> tuple[Any, Any]:
    units = need_key(doc, "units", dict, "", fatal) or {}
    length = need_key(units, "length", str, "[units].", fatal) if units else None
    angle = need_key(units, "angle", str, "[units].", fatal) if units else None
    if length is not None and length not in METRES_PER_UNIT:
        fatal.append(Problem("dataset.toml", f"unknown length unit {length!r} in [units]; "
                             f"expected one of {', '.join(METRES_PER_UNIT)}",
                             fatal=True))  # fmt: skip
    if angle is not None and angle not in RADIANS_PER_UNIT:
        fatal.append(Problem("dataset.toml", f"unknown angle unit {angle!r} in [units]; "
                             "expected deg or rad", fatal=True))  # fmt: skip
    return length, angle


def _tracker(doc: dict[str, Any], fatal: list[Problem]) -> tuple[Any, str, float | None]:
    """[tracker]: the rate [Hz], the recording kind and the quality threshold (or None)."""
    tracker = need_key(doc, "tracker", dict, "", fatal) or {}
    rate = need_key(tracker, "sampling_hz", (int, float), "[tracker].", fatal) if tracker else None
    if rate is not None and not (np.isfinite(rate) and 1.0 <= rate <= 10000.0):
        fatal.append(Problem("dataset.toml", f"[tracker].sampling_hz must be within 1..10000 Hz, "
                             f"got {rate}", fatal=True))  # fmt: skip
    kind = tracker.get("kind", "flock-of-birds")
    if kind not in TRACKER_KINDS:
        fatal.append(Problem("dataset.toml", f"[tracker].kind {kind!r} is not a recording kind "
                             f"mocapik reads; expected one of {', '.join(TRACKER_KINDS)}",
                             fatal=True))  # fmt: skip
    max_quality = tracker.get("max_quality")
    if max_quality is not None and (isinstance(max_quality, bool)
                                    or not isinstance(max_quality, (int, float))):  # fmt: skip
        fatal.append(Problem("dataset.toml", f"[tracker].max_quality must be a number, got "
                             f"{max_quality!r}", fatal=True))  # fmt: skip
        max_quality = None
    euler = tracker.get("euler", "zyx")
    if euler != "zyx":
        fatal.append(Problem("dataset.toml", f"[tracker].euler {euler!r} is not supported "
                             "(expected \"zyx\")", fatal=True))  # fmt: skip
    return rate, str(kind), None if max_quality is None else float(max_quality)


def _transmitter(doc: dict[str, Any], fatal: list[Problem]) -> tuple[Any, Any]:
    tx = need_key(doc, "transmitter", dict, "", fatal) or {}
    rot = _matrix(tx.get("rotation"), (3, 3), "[transmitter].rotation", fatal)
    if rot is None:
        return None, _matrix(tx.get("translation"), (3,), "[transmitter].translation", fatal)
    off = float(np.abs(rot @ rot.T - np.eye(3)).max())
    u, _, vt = np.linalg.svd(rot)
    if off > ROUNDED_ROTATION:
        rows = ", ".join("[" + ", ".join(f"{v:.6f}" for v in row) + "]" for row in u @ vt)
        nearest = f"; the nearest rotation is [{rows}]" if off < 0.5 else ""  # else: no slip
        fatal.append(Problem("dataset.toml", f"[transmitter].rotation is not a rotation matrix "
                             f"(R R^T departs from I by up to {off:.3g}, more than rounding to 3 "
                             f"decimals explains){nearest}", fatal=True))  # fmt: skip
    elif np.linalg.det(rot) < 0:
        fatal.append(Problem("dataset.toml", "[transmitter].rotation is a reflection "
                             "(determinant -1), not a rotation: flip the sign of one row to "
                             "keep the frame right-handed", fatal=True))  # fmt: skip
    elif off > 1e-6:  # written with few decimals: the nearest rotation (as before within 1e-6)
        rot = u @ vt
    return rot, _matrix(tx.get("translation"), (3,), "[transmitter].translation", fatal)


# R R^T - I of a rotation rounded to 3 decimals is within 1.7e-3 (6: 1.7e-6, which init's
# 6 decimals can exceed 1e-6 by): a matrix within this is taken as the nearest rotation.
ROUNDED_ROTATION = 2e-3


def _matrix(value: Any, shape: tuple[int, ...], where: str, fatal: list[Problem]) -> Any:
    try:
        if _has_bool(value):  # true is not 1.0
            raise TypeError(where)
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        arr = np.empty(0)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        fatal.append(Problem("dataset.toml", f"{where} must be {len(shape)}-D numbers of shape "
                             f"{shape}, got {value!r}", fatal=True))  # fmt: skip
        return None
    return arr


def _has_bool(value: Any) -> bool:
    if isinstance(value, list):
        return any(_has_bool(v) for v in value)
    return isinstance(value, bool)


# The recording kinds mocapik reads (mocapik.ingest.kinds; docs/recordings.md has each layout).
TRACKER_KINDS = tuple(KINDS)


# Kinds whose birds are marker clusters ([markers]) or segment poses ([segments]): no [birds]
# table, no landmarks.csv needed. Their table's name per kind:
MARKER_KINDS = {k.name: str(k.table) for k in KINDS.values() if k.per_subject}
