"""Read and validate a dataset directory's metadata: dataset.toml and the tables.

Every problem is collected in one pass. Problems that make the dataset unusable (no or broken
dataset.toml, an unknown unit, a missing or malformed table) are fatal; problems of one trial or
one subject set those trials aside. Positions are converted to [m] here; nothing else is.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.body import LANDMARK_SEGMENTS, SEGMENTS
from mocapik.errors import MocapikError
from mocapik.ingest.kinds import KINDS
from mocapik.ingest.problems import UNLISTED, IngestError, Problem
from mocapik.ingest.spec import METRES_PER_UNIT, RADIANS_PER_UNIT, DatasetSpec
from mocapik.joints import JOINT_NAMES, LANDMARKS

FloatArray = NDArray[np.float64]

SUBJECT_COLUMNS = ("subject_id", "sex", "age_years", "stature_cm")
LANDMARK_COLUMNS = ("subject_id", "landmark", "bird", "x", "y", "z")
TRIAL_COLUMNS = (
    "subject_id", "trial_id", "file", "target_azimuth_deg", "target_height",
    "target_distance_cm", "target_x", "target_y", "target_z", "repetition",
)  # fmt: skip
HEIGHTS = ("eye", "low")
POSTURES = ("zero", "held")  # what a static trial holds (mocapik.ingest.held_posture)
ID_COLUMNS = frozenset({"subject_id", "trial_id", "landmark"})
RAW_SUFFIXES = frozenset({".csv", ".c3d", ".trc"})  # the raw files an unlisted one may be
HEAD_LANDMARKS = ("HNJ", "EYE", "TRL", "TRR")


@dataclass(frozen=True, eq=False)
class Dataset:
    """A validated dataset's metadata; positions in [m] in ``L`` (targets) or bird frames.

    Attributes:
        spec: dataset.toml.
        subjects: subjects.csv (``stature_m`` added).
        landmarks: landmarks.csv with ``x_m, y_m, z_m`` (bird frame) and ``bird`` as Int64.
        trials: trials.csv with ``target_x_m, target_y_m, target_z_m`` and ``onset_s,
            offset_s`` (NaN when not given), only the usable reach trials.
        static_trials: the usable static trials (``kind = static``), the same columns.
        pointer_trials: the usable pointer trials (``kind = pointer``), with ``landmark``.
        problems: every non-fatal problem found (their trials are not in ``trials``).
    """

    spec: DatasetSpec
    subjects: pd.DataFrame
    landmarks: pd.DataFrame
    trials: pd.DataFrame
    problems: list[Problem] = field(default_factory=list)
    n_trials_listed: int = 0  # reach trials listed in trials.csv
    static_trials: pd.DataFrame = field(default_factory=pd.DataFrame)
    n_static_listed: int = 0  # static trials listed in trials.csv
    pointer_trials: pd.DataFrame = field(default_factory=pd.DataFrame)
    n_pointer_listed: int = 0  # pointer trials listed in trials.csv
    reach_keys: frozenset[tuple[str, str]] = frozenset()  # (subject, trial) of every reach listed

    def subject_rows(self) -> dict[str, NDArray[np.intp]]:
        """Each subject's rows of ``trials`` (positions, in trials.csv order), by subject id.

        The order in which ingest hands the subjects out, and the raw files are read ahead.
        """
        groups = self.trials.groupby("subject_id", sort=True).indices.items()
        return {str(sid): np.sort(idx) for sid, idx in sorted(groups)}


# The keys dataset.toml may have, per table ("" is the top level); [birds] has bird numbers.
KNOWN_KEYS: dict[str, tuple[str, ...]] = {
    "": ("name", "format_version", "units", "tracker", "transmitter", "birds", "seat",
         "markers", "segments", "table", "landmark_tracks"),
    "units": ("length", "angle"),
    "tracker": ("kind", "sampling_hz", "euler", "max_quality"),
    "transmitter": ("rotation", "translation"),
    "seat": ("hip_point",),
}
# The recording kinds mocapik reads (mocapik.ingest.kinds; docs/recordings.md has each layout).
TRACKER_KINDS = tuple(KINDS)
# Kinds whose birds are marker clusters ([markers]) or segment poses ([segments]): no [birds]
# table, no landmarks.csv needed. Their table's name per kind:
MARKER_KINDS = {k.name: str(k.table) for k in KINDS.values() if k.per_subject}
# trials.csv's kind column: a reach is analysed, a static trial only calibrates its subject, a
# pointer trial gives the landmark its `landmark` column names (kind c3d-markers).
TRIAL_KINDS = ("reach", "static", "pointer")
# A target farther than this from its azimuth label (in trials.csv) contradicts it [deg].
MAX_AZIMUTH_LABEL_ERROR_DEG = 20.0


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


def _need(table: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str,
          fatal: list[Problem]) -> Any:  # fmt: skip
    if key not in table:
        fatal.append(Problem("dataset.toml", f"missing key {where}{key}", fatal=True))
        return None
    value = table[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kind) or (isinstance(value, bool) and bool not in kinds):
        fatal.append(Problem("dataset.toml", f"{where}{key} has the wrong type "
                             f"({type(value).__name__}: {value!r})", fatal=True))  # fmt: skip
        return None
    return value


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
    name = _need(doc, "name", str, "", fatal)
    version = _need(doc, "format_version", int, "", fatal)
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
        birds = _birds(doc, fatal)
    tracks = _landmark_tracks(doc, birds, kind, fatal)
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


def _landmark_tracks(doc: dict[str, Any], birds: dict[int, str], kind: str,
                     fatal: list[Problem]) -> dict[int, str]:  # fmt: skip
    """[landmark_tracks]: position-only sensors, each the path of one landmark."""
    table = doc.get("landmark_tracks")
    if table is None:
        return {}
    if kind in MARKER_KINDS:
        fatal.append(Problem("dataset.toml", f"[landmark_tracks] is for tracker logs; with kind "
                             f"{kind!r} a landmark is defined in [{MARKER_KINDS[kind]}]",
                             fatal=True))  # fmt: skip
        return {}
    if not isinstance(table, dict) or not table:
        fatal.append(Problem("dataset.toml", "[landmark_tracks] must be a table of sensor "
                             "number = landmark, e.g. 6 = \"FT\"", fatal=True))  # fmt: skip
        return {}
    tracks: dict[int, str] = {}
    for key, name in table.items():
        where = f"[landmark_tracks].{key}"
        if not str(key).isdigit():
            fatal.append(Problem("dataset.toml", f"{where}: {key!r} is not a sensor number",
                                 fatal=True))  # fmt: skip
        elif name not in LANDMARKS or name == "HPT":
            fatal.append(Problem("dataset.toml", f"{where} = {name!r} is not a landmark a sensor "
                                 f"can track; expected one of "
                                 f"{', '.join(n for n in LANDMARKS if n != 'HPT')}",
                                 fatal=True))  # fmt: skip
        elif int(key) in birds:
            fatal.append(Problem("dataset.toml", f"{where}: sensor {key} is a bird in [birds] "
                                 "too; a sensor is a bird (6 DOF, on a segment) or a landmark "
                                 "track (its position only), not both", fatal=True))  # fmt: skip
        elif name in tracks.values():
            fatal.append(Problem("dataset.toml", f"{where}: {name} is tracked by two sensors",
                                 fatal=True))  # fmt: skip
        else:
            tracks[int(key)] = str(name)
    return tracks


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
    units = _need(doc, "units", dict, "", fatal) or {}
    length = _need(units, "length", str, "[units].", fatal) if units else None
    angle = _need(units, "angle", str, "[units].", fatal) if units else None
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
    tracker = _need(doc, "tracker", dict, "", fatal) or {}
    rate = _need(tracker, "sampling_hz", (int, float), "[tracker].", fatal) if tracker else None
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
    tx = _need(doc, "transmitter", dict, "", fatal) or {}
    rot = _matrix(tx.get("rotation"), (3, 3), "[transmitter].rotation", fatal)
    if rot is not None and not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6):
        fatal.append(Problem("dataset.toml", "[transmitter].rotation is not a rotation matrix "
                             "(R R^T != I)", fatal=True))  # fmt: skip
    elif rot is not None and np.linalg.det(rot) < 0:
        fatal.append(Problem("dataset.toml", "[transmitter].rotation is a reflection "
                             "(determinant -1), not a rotation: flip the sign of one row to "
                             "keep the frame right-handed", fatal=True))  # fmt: skip
    return rot, _matrix(tx.get("translation"), (3,), "[transmitter].translation", fatal)


def _birds(doc: dict[str, Any], fatal: list[Problem]) -> dict[int, str]:
    birds_table = _need(doc, "birds", dict, "", fatal) or {}
    birds: dict[int, str] = {}
    for key, segment in birds_table.items():
        if not str(key).isdigit():
            fatal.append(Problem("dataset.toml", f"[birds] key {key!r} is not a bird number",
                                 fatal=True))  # fmt: skip
        elif segment not in SEGMENTS:
            fatal.append(Problem("dataset.toml", f"[birds].{key} = {segment!r} is not a segment; "
                                 f"expected one of {', '.join(SEGMENTS)}", fatal=True))  # fmt: skip
        else:
            birds[int(key)] = str(segment)
    if "birds" in doc and not birds_table:
        fatal.append(Problem("dataset.toml", "[birds] is empty: name the segment each bird is "
                             "strapped to, e.g. 1 = \"torso\"", fatal=True))  # fmt: skip
    return birds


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


def _read_table(root: Path, name: str, required: tuple[str, ...],
                fatal: list[Problem]) -> pd.DataFrame | None:  # fmt: skip
    path = root / name
    if not path.is_file():
        fatal.append(Problem(name, "missing: every dataset needs it (see "
                             "data_schema/contract.json)", fatal=True))  # fmt: skip
        return None
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False, encoding="utf-8")
    except UnicodeDecodeError as exc:
        fatal.append(Problem(name, f"not UTF-8 text ({exc.reason} at byte {exc.start})",
                             fatal=True))  # fmt: skip
        return None
    except (pd.errors.EmptyDataError, pd.errors.ParserError) as exc:
        fatal.append(Problem(name, f"not a CSV table: {str(exc).strip()}", fatal=True))
        return None
    missing = [c for c in required if c not in frame.columns]
    if missing:
        fatal.append(Problem(name, f"missing column(s) {', '.join(missing)}; expected at least "
                             f"{', '.join(required)}", row=1, fatal=True))  # fmt: skip
        return None
    for col in ID_COLUMNS & set(frame.columns):  # "S01 " is S01: ids are compared as written
        frame[col] = frame[col].str.strip()
    return frame


def _numbers(frame: pd.DataFrame, name: str, columns: tuple[str, ...], bad: list[Problem], *,
             optional: bool | NDArray[np.bool_] = False) -> NDArray[np.bool_]:  # fmt: skip
    """Convert ``columns`` in place to float; rows with text or non-finite values come back True.

    ``optional``: an empty field is NaN, not an error (for every row, or the rows where True).
    """
    wrong = np.zeros(len(frame), dtype=bool)
    for col in columns:
        text = frame[col].astype(str).str.strip()
        values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=np.float64)
        empty = text.eq("").to_numpy()
        not_ok = ~np.isfinite(values) & ~(optional & empty)
        for i in np.flatnonzero(not_ok):
            sid = str(frame["subject_id"].iloc[i]) if "subject_id" in frame else ""
            tid = str(frame["trial_id"].iloc[i]) if "trial_id" in frame else ""
            bad.append(
                Problem(
                    name,
                    f"expected a finite number, got {text.iloc[i]!r}",
                    row=int(i) + 2,
                    column=col,
                    subject_id=sid,
                    trial_id=tid,
                )
            )
        frame[col] = values
        wrong |= not_ok
    return wrong


def read_dataset(root: Path) -> Dataset:
    """Read and validate every metadata file of the dataset at ``root``.

    Raises:
        IngestError: a fatal problem (listed in full).
    """
    spec = read_spec(root)
    root = spec.root
    fatal: list[Problem] = []
    subjects = _read_table(root, "subjects.csv", SUBJECT_COLUMNS, fatal)
    if spec.kind in MARKER_KINDS and not (root / "landmarks.csv").is_file():
        landmarks: pd.DataFrame | None = pd.DataFrame(columns=list(LANDMARK_COLUMNS))
    else:
        landmarks = _read_table(root, "landmarks.csv", LANDMARK_COLUMNS, fatal)
    trials = _read_table(root, "trials.csv", TRIAL_COLUMNS, fatal)
    if fatal:
        raise IngestError(fatal)
    assert subjects is not None and landmarks is not None and trials is not None
    problems: list[Problem] = []
    bad_subjects = _check_subjects(subjects, problems, fatal)
    if spec.markers is None:  # the marker kinds define landmarks in [markers]
        bad_subjects |= _check_landmarks(spec, subjects, landmarks, problems)
    listed = [str(f) for f in trials["file"]]
    kinds = trials["kind"].str.strip() if "kind" in trials else pd.Series(dtype=str)
    n_static, n_pointer = int(kinds.eq("static").sum()), int(kinds.eq("pointer").sum())
    reach = ~kinds.isin(["static", "pointer"]) if len(kinds) else pd.Series(True, trials.index)
    reach_keys = frozenset(zip(trials["subject_id"][reach].astype(str),
                               trials["trial_id"][reach].astype(str), strict=True))  # fmt: skip
    trials = _check_trials(spec, subjects, trials, bad_subjects, problems, fatal)
    if fatal:
        raise IngestError(fatal)
    _unlisted_raw_files(spec.root, listed, problems)
    static = (trials["kind"] == "static").to_numpy()
    pointer = (trials["kind"] == "pointer").to_numpy()
    return Dataset(spec, subjects, landmarks,
                   trials[~static & ~pointer].reset_index(drop=True), problems,
                   len(listed) - n_static - n_pointer, trials[static].reset_index(drop=True),
                   n_static, trials[pointer].reset_index(drop=True), n_pointer,
                   reach_keys)  # fmt: skip


def unsafe_id(value: str) -> str | None:
    """Why ``value`` cannot be a subject or trial id (it names output files), or None.

    Ids become file and folder names (``mocapik export``): a path separator, a leading dot
    (``..``) or a control character could put a file outside the output folder.
    """
    if not value:
        return "it is empty"
    if "/" in value or "\\" in value:
        return "it has a path separator"
    if value.startswith("."):
        return "it starts with a dot"
    if any(ord(c) < 32 for c in value):
        return "it has a control character"
    return None


def _check_subjects(subjects: pd.DataFrame, problems: list[Problem],
                    fatal: list[Problem]) -> set[str]:  # fmt: skip
    bad_ids: set[str] = set()
    for line, sid in enumerate(subjects["subject_id"].astype(str), start=2):
        why = unsafe_id(sid)
        if why is not None:
            problems.append(Problem("subjects.csv", f"subject_id {sid!r} cannot name files "
                                    f"({why}): expected letters, digits, '-', '_' or '.' not "
                                    "first; its trials are set aside", row=line,
                                    column="subject_id", subject_id=sid))  # fmt: skip
            bad_ids.add(sid)
    dup = subjects["subject_id"][subjects["subject_id"].duplicated()]
    for i, sid in dup.items():
        fatal.append(Problem("subjects.csv", f"subject_id {sid!r} appears more than once",
                             row=int(str(i)) + 2, column="subject_id", fatal=True))  # fmt: skip
    if subjects.empty:
        fatal.append(Problem("subjects.csv", "no subjects", fatal=True))
    wrong = _numbers(subjects, "subjects.csv", ("stature_cm",), problems)
    bad = set(subjects["subject_id"][wrong])
    stature = subjects["stature_cm"].to_numpy()
    for i in np.flatnonzero(~wrong & ((stature < 100.0) | (stature > 250.0))):
        sid = str(subjects["subject_id"].iloc[i])
        problems.append(Problem("subjects.csv", f"stature_cm {stature[i]} is outside 100..250 cm",
                                row=int(i) + 2, column="stature_cm", subject_id=sid))  # fmt: skip
        bad.add(sid)
    subjects["stature_m"] = stature / 100.0
    return bad | bad_ids


def _check_landmarks(spec: DatasetSpec, subjects: pd.DataFrame, landmarks: pd.DataFrame,
                     problems: list[Problem]) -> set[str]:  # fmt: skip
    bad: set[str] = set()
    seat_hpt = (landmarks["landmark"].astype(str).eq("HPT")
                & landmarks["bird"].astype(str).str.strip().eq(""))  # fmt: skip
    for axis in "xyz":  # the seat gives HPT: its numbers, if any, are not used
        landmarks.loc[seat_hpt, axis] = "0"
    wrong = _numbers(landmarks, "landmarks.csv", ("x", "y", "z"), problems)
    bad |= set(landmarks["subject_id"][wrong])
    bird_text = landmarks["bird"].astype(str).str.strip()
    bird = pd.to_numeric(bird_text, errors="coerce")
    bird[(bird % 1 != 0) | ~np.isfinite(bird)] = np.nan  # 1.5 or inf is no bird number
    for i in np.flatnonzero(bird.isna().to_numpy() & bird_text.ne("").to_numpy()):
        sid = str(landmarks["subject_id"].iloc[i])
        problems.append(Problem("landmarks.csv", f"bird must be a bird number or empty, got "
                                f"{bird_text.iloc[i]!r}", row=int(i) + 2, column="bird",
                                subject_id=sid))  # fmt: skip
        bad.add(sid)
    landmarks["bird"] = bird.astype("Int64")
    m = spec.metres_per_unit
    for axis in "xyz":
        landmarks[f"{axis}_m"] = landmarks[axis] * m
    for k, row in enumerate(landmarks.itertuples(index=False)):
        line = k + 2
        sid, name, b = str(row.subject_id), str(row.landmark), row.bird
        if name not in LANDMARK_SEGMENTS:
            problems.append(Problem("landmarks.csv", f"unknown landmark {name!r}; expected one of "
                                    f"{', '.join(LANDMARKS)}", row=line, column="landmark",
                                    subject_id=sid))  # fmt: skip
            continue
        if pd.isna(b):
            if name != "HPT":
                problems.append(Problem("landmarks.csv", f"{name} has no bird (only HPT may be "
                                        "given by the seat)", row=line, column="bird",
                                        subject_id=sid))  # fmt: skip
                bad.add(sid)
            continue
        if int(b) not in spec.birds:
            problems.append(Problem("landmarks.csv", f"bird {int(b)} is not in dataset.toml "
                                    f"[birds] ({', '.join(map(str, spec.birds))})", row=line,
                                    column="bird", subject_id=sid))  # fmt: skip
            bad.add(sid)
        elif spec.birds[int(b)] not in LANDMARK_SEGMENTS[name]:
            problems.append(Problem("landmarks.csv", f"{name} is digitised on bird {int(b)} "
                                    f"({spec.birds[int(b)]}); expected a bird on "
                                    f"{' or '.join(LANDMARK_SEGMENTS[name])}", row=line,
                                    column="bird", subject_id=sid))  # fmt: skip
            bad.add(sid)
        elif np.isfinite(row.x_m) and np.linalg.norm([row.x_m, row.y_m, row.z_m]) > 0.6:
            problems.append(Problem("landmarks.csv", f"{name} lies {np.linalg.norm([row.x_m, row.y_m, row.z_m]):.2f} m "  # noqa: E501
                                    f"from its bird: more than a segment's length (0.6 m); is "
                                    f"[units].length = {spec.length_unit!r} right?", row=line,
                                    subject_id=sid))  # fmt: skip
            bad.add(sid)
    for sid in subjects["subject_id"]:
        mine = landmarks[landmarks["subject_id"] == sid]
        dups = mine["landmark"][mine["landmark"].duplicated()]
        for name in dups:
            problems.append(Problem("landmarks.csv", f"landmark {name} given twice",
                                    subject_id=str(sid)))  # fmt: skip
            bad.add(str(sid))
        # Without a head sensor the head's landmarks cannot move with it: not needed.
        optional = {"HPT"} | set(spec.tracks.values()) | (
            set() if "head" in spec.birds.values() else set(HEAD_LANDMARKS))  # fmt: skip
        missing = [n for n in LANDMARKS if n not in optional and n not in set(mine["landmark"])]
        if missing:
            problems.append(Problem("landmarks.csv", f"subject {sid} has no {', '.join(missing)}; "
                                    "its trials are set aside", subject_id=str(sid)))  # fmt: skip
            bad.add(str(sid))
    return bad


def _check_trials(spec: DatasetSpec, subjects: pd.DataFrame, trials: pd.DataFrame,
                  bad_subjects: set[str], problems: list[Problem],
                  fatal: list[Problem]) -> pd.DataFrame:  # fmt: skip
    trials = trials.copy()
    trials["_line"] = np.arange(len(trials)) + 2
    kind = (trials["kind"].astype(str).str.strip() if "kind" in trials
            else pd.Series("", index=trials.index))  # fmt: skip
    trials["kind"] = kind.where(kind != "", "reach")
    no_target = trials["kind"].isin(["static", "pointer"]).to_numpy()
    numeric = ("target_azimuth_deg", "target_distance_cm", "target_x", "target_y", "target_z",
               "repetition")  # fmt: skip
    # A static or pointer trial has no target: its target columns may be empty.
    wrong = _numbers(trials, "trials.csv", numeric, problems, optional=no_target)
    if "landmark" in trials:  # the landmark a pointer trial probes
        trials["landmark"] = trials["landmark"].fillna("").astype(str).str.strip()
    for col in ("onset_s", "offset_s"):
        if col in trials:
            wrong |= _numbers(trials, "trials.csv", (col,), problems, optional=True)
        else:
            trials[col] = np.nan
    # A static trial's held angles, where the lab knows them (mocapik.ingest.held_posture).
    declared = tuple(f"{name}_deg" for name in JOINT_NAMES if f"{name}_deg" in trials)
    wrong |= _numbers(trials, "trials.csv", declared, problems, optional=True)
    if "posture" in trials:
        trials["posture"] = trials["posture"].fillna("").astype(str).str.strip()
    key = trials["subject_id"] + "/" + trials["trial_id"]
    for i in np.flatnonzero(key.duplicated().to_numpy()):
        fatal.append(Problem("trials.csv", f"trial {key.iloc[i]} appears more than once",
                             row=int(i) + 2, column="trial_id", fatal=True))  # fmt: skip
    known = set(subjects["subject_id"])
    keep = ~wrong
    first_listing: dict[Path, tuple[str, str, int]] = {}
    root = spec.root.resolve()
    contradicted = judged = 0
    for k, row in enumerate(trials.itertuples(index=False)):
        sid, tid, line = str(row.subject_id), str(row.trial_id), k + 2

        def reject(message: str, column: str | None = None) -> None:
            problems.append(Problem("trials.csv", message, row=line, column=column,  # noqa: B023
                                    subject_id=sid, trial_id=tid))  # noqa: B023  # fmt: skip
            keep[k] = False  # noqa: B023

        why = unsafe_id(tid)
        if why is not None:
            reject(f"trial_id {tid!r} cannot name files ({why}): expected letters, digits, "
                   "'-', '_' or '.' not first", "trial_id")
        if sid not in known:
            reject(f"subject {sid!r} is not in subjects.csv", "subject_id")
        elif sid in bad_subjects:
            keep[k] = False
            problems.append(Problem(str(row.file), f"set aside: subject {sid} has bad "
                                    "metadata (see its other rows)", subject_id=sid,
                                    trial_id=tid))  # fmt: skip
        for message, column in _row_problems(spec, row):
            reject(message, column)
        why = _azimuth_problem(spec, row)
        if why is not None:
            reject(why, "target_azimuth_deg")
            contradicted += 1
        judged += row.kind == "reach" and np.isfinite(row.target_azimuth_deg)
        why = _file_problem(spec.root, str(row.file), root, first_listing, (sid, tid, line),
                            row.kind != "reach", bool(keep[k]))  # fmt: skip
        if why is not None:
            reject(why, "file")
    if judged >= 3 and contradicted > judged / 2:
        hip = ", ".join(f"{v / spec.metres_per_unit:g}" for v in spec.hip_point_m)
        fatal.append(Problem("dataset.toml", f"[seat].hip_point = [{hip}] ({spec.length_unit}): "
                             f"seen from it, the targets of {contradicted} of {judged} reach "
                             "trials lie at other azimuths than trials.csv labels them: the hip "
                             "point is not where the subjects sit, or the targets' coordinates "
                             "are not in the lab frame L", fatal=True))  # fmt: skip
    trials = trials[keep].copy()
    m = spec.metres_per_unit
    for axis in "xyz":
        trials[f"target_{axis}_m"] = trials[f"target_{axis}"] * m
    far = np.linalg.norm(trials[["target_x_m", "target_y_m", "target_z_m"]].to_numpy(), axis=1)
    for i in np.flatnonzero(far > 3.0):
        r = trials.iloc[i]
        problems.append(
            Problem(
                "trials.csv",
                f"target {far[i]:.1f} m from the hip point is not "
                f"a seated reach; is [units].length = {spec.length_unit!r} "
                "right?",
                row=int(r["_line"]),
                column="target_x",
                subject_id=str(r["subject_id"]),
                trial_id=str(r["trial_id"]),
            )
        )
    trials = trials[~(far > 3.0)]
    trials["repetition"] = trials["repetition"].fillna(0).astype(np.int64)
    return trials.reset_index(drop=True)


def _row_problems(spec: DatasetSpec, row: Any) -> list[tuple[str, str]]:
    """(message, column) for what is wrong with a row's kind, target height and repetition."""
    out: list[tuple[str, str]] = []
    if row.kind not in TRIAL_KINDS:
        out.append((f"kind must be {' or '.join(TRIAL_KINDS)} (or empty for reach), got "
                    f"{row.kind!r}", "kind"))  # fmt: skip
    if row.kind == "pointer":
        why = _pointer_problem(spec, str(getattr(row, "landmark", "")))
        if why is not None:
            out.append((why, "landmark" if "landmark" in why else "kind"))
    elif row.kind == "reach" and str(row.target_height) not in HEIGHTS:
        out.append((f"target_height must be eye or low, got {row.target_height!r}",
                    "target_height"))  # fmt: skip
    posture = str(getattr(row, "posture", ""))
    if row.kind == "static" and posture not in ("", *POSTURES):
        out.append((f"posture must be {' or '.join(POSTURES)} (or empty for zero), got "
                    f"{posture!r}", "posture"))  # fmt: skip
    elif row.kind != "static" and posture:
        out.append(("posture is for a static trial (kind = static): what it held", "posture"))
    if np.isfinite(row.repetition) and row.repetition % 1 != 0:
        out.append((f"repetition must be a whole number, got {float(row.repetition):g}",
                    "repetition"))  # fmt: skip
    return out


def _azimuth_problem(spec: DatasetSpec, row: Any) -> str | None:
    """A target whose position contradicts its azimuth label, or None."""
    hip, unit = spec.hip_point_m, spec.metres_per_unit
    azimuth = float(np.degrees(np.arctan2(-(row.target_y * unit - hip[1]),
                                          row.target_x * unit - hip[0])))  # fmt: skip
    if (np.isfinite(azimuth) and np.isfinite(row.target_azimuth_deg)
            and abs(azimuth - row.target_azimuth_deg) > MAX_AZIMUTH_LABEL_ERROR_DEG):
        return (f"target_azimuth_deg is {row.target_azimuth_deg:g} but the target's position "
                f"(target_x, target_y) lies at {azimuth:.0f} degrees azimuth from the hip point "
                "(0 = straight ahead, + to the right): the label or the coordinates are wrong")
    return None


def _pointer_problem(spec: DatasetSpec, landmark: str) -> str | None:
    """Why a pointer trial's row cannot be used, or None."""
    probed = getattr(spec.markers, "probed", ())
    if spec.kind != "c3d-markers":
        return (f"a pointer trial is for kind c3d-markers (a wand's markers); with kind "
                f"{spec.kind!r} landmarks are digitised in landmarks.csv")  # fmt: skip
    if landmark not in probed:
        marked = f"the probed ones are {', '.join(probed)}" if probed else "none is"
        return (f"landmark {landmark!r} of a pointer trial must be one [markers.landmarks] "
                f"marks {{pointer = true}}; {marked}")  # fmt: skip
    return None


def _file_problem(dataset: Path, file: str, root: Path,
                  first_listing: dict[Path, tuple[str, str, int]], listing: tuple[str, str, int],
                  static: bool, usable: bool) -> str | None:  # fmt: skip
    """Why trials.csv's ``file`` cannot be read as this trial's, or None.

    A reach's file is noted in ``first_listing`` when its row is otherwise ``usable``, so that
    a second reach of it is refused (a listing set aside for its row analyses nothing).
    """
    resolved = _resolved(dataset / file)
    if resolved is None:
        return f"raw file {file} is a symbolic link that loops"
    if not resolved.is_relative_to(root):
        return f"file {file!r} points outside the dataset directory"
    if not resolved.is_file():
        if resolved.exists():
            what = "a folder" if resolved.is_dir() else "no regular file (a FIFO, socket, device)"
            return f"raw file {file} is listed but is {what}: a trial's file is a regular file"
        return f"raw file {file} is listed but does not exist"
    if static:  # a static trial may be a still stretch of a reach's file (onset_s..offset_s)
        return None
    if resolved in first_listing:
        first_sid, first_tid, first_line = first_listing[resolved]
        return (f"raw file {file} is already listed as trial {first_sid}/{first_tid} (line "
                f"{first_line}): a recording is analysed once")  # fmt: skip
    if usable:
        first_listing[resolved] = listing
    return None


def _resolved(path: Path) -> Path | None:
    """``path`` with every link followed; None for a link that loops."""
    try:
        resolved = path.resolve()
        resolved.is_file()  # a loop shows here on some Pythons
    except (RuntimeError, OSError):
        return None
    return resolved


def _unlisted_raw_files(root: Path, files: list[str], problems: list[Problem]) -> None:
    listed = {_resolved(root / f) for f in files}
    raw = root / "raw"
    if not raw.is_dir():
        return
    for path in sorted(raw.rglob("*")):
        if path.suffix.lower() not in RAW_SUFFIXES:
            continue
        if _resolved(path) not in listed:
            rel = path.relative_to(root).as_posix()
            problems.append(
                Problem(
                    rel,
                    UNLISTED,
                    subject_id=path.parent.name,
                    trial_id=path.stem,
                )
            )
