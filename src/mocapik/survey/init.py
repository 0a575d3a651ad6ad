"""``mocapik init RAW_DIR --out DATASET``: a dataset directory from a folder of recordings.

Every raw file under RAW_DIR is surveyed (:mod:`mocapik.survey.files`); the dataset's tables
get everything the files tell, each inferred value with its evidence as a TOML comment, and
``EDIT`` on each value only the user knows. The raw files are linked (or copied) into
``DATASET/raw/<subject>/``: RAW_DIR is never changed, and an existing DATASET is never
replaced without ``force``. ``DATASET/init_notes.md`` lists every file's facts and what is left
to edit.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import warnings
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.atomic import write_bytes_atomic
from mocapik.errors import MocapikError
from mocapik.ingest.markers import PELVIS_MARKERS
from mocapik.ingest.reach_heading import (
    MAX_FIT_RMS_M,
    fingertip_label,
    heading_from_targets,
    reach_end,
)
from mocapik.joints import LANDMARKS
from mocapik.linkage import vector_angle_rad
from mocapik.survey.files import (
    BODY_SPAN_M,
    RECORDING_SUFFIXES,
    FileFacts,
    body_span_m,
    guess_unit,
    in_unit,
    rescaled,
    survey_file,
    transmitter_distance,
    unit_of_empty,
)
from mocapik.survey.frame import (
    ASSUMED_UP,
    LabFrame,
    forward_axis,
    heading_range_deg,
    lab_frame,
    up_axis,
    up_from_pivot,
)
from mocapik.survey.groups import Group, name_segments, pair_spread, rigid_groups, split_by_prefix
from mocapik.survey.pivot import Pivot, torso_pivot
from mocapik.survey.toml_out import dataset_toml, landmarks_template, notes_text

Progress = Callable[[int, int], None]
FloatArray = NDArray[np.float64]

WAND_WORDS = ("WAND", "POINTER", "PTR", "PROBE")
STATIC_SHARE = 0.8  # a file still for this share of its length is a static trial
REST_AT_START_S = 0.1  # a reach starts at rest: its first frames show the hand's rest
PLACEHOLDER_STATURE_CM = 170.0
# A file whose declared unit puts its markers' span outside this [m] is read in a wrong unit
# (a unit's factor away from a body's 0.15-4 m; a file seeing one cluster alone stays inside).
UNIT_OFF_M = (0.02, 30.0)
TRIAL_HEADER = ("subject_id", "trial_id", "file", "target_azimuth_deg", "target_height",
                "target_distance_cm", "target_x", "target_y", "target_z", "repetition",
                "onset_s", "offset_s", "kind")  # fmt: skip


class InitError(MocapikError):
    """The folder cannot be made into a dataset as asked."""


@dataclass
class Survey:
    """What init found: per file, per subject, and what is left to the user."""

    files: list[FileFacts]
    kind: str
    subjects: dict[str, list[FileFacts]]
    edits: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    point_units: tuple[str, str] | None = None  # [markers].point_units and its evidence


def init_dataset(raw: Path, out: Path, *, force: bool = False,
                 progress: Progress | None = None) -> Survey:  # fmt: skip
    """Survey ``raw`` and write the dataset directory ``out`` (module docstring)."""
    raw, out = Path(raw).resolve(), Path(out).resolve()
    if not raw.is_dir():
        raise InitError(f"{raw} is not a folder of recordings")
    if out == raw or out.is_relative_to(raw):
        raise InitError(f"--out {out} is inside RAW_DIR {raw}: init never writes into the raw "
                        "folder; choose a folder outside it")  # fmt: skip
    if out.exists() and any(out.iterdir()) and not force:
        raise InitError(f"{out} exists and is not empty: init never replaces a dataset; use "
                        "--force to write it again, or another --out")  # fmt: skip
    paths = sorted(p for p in raw.rglob("*") if p.is_file() and not p.name.startswith(".")
                   and p.suffix.lower() in RECORDING_SUFFIXES and p.name != "targets.csv")
    if not paths:
        raise InitError(f"no recording under {raw}: expected C3D, TRC or tracker logs "
                        f"({', '.join(RECORDING_SUFFIXES)})")  # fmt: skip
    facts = []
    for k, p in enumerate(paths):
        facts.append(survey_file(p, raw))
        if progress is not None:
            progress(k + 1, len(paths))
    survey = _decide(facts)
    if out.exists() and force:
        shutil.rmtree(out)
    _write(survey, raw, out)
    return survey


def _decide(facts: list[FileFacts]) -> Survey:
    counts = Counter(f.kind for f in facts if f.kind)
    if not counts:
        reasons = "; ".join(f"{f.path}: {f.evidence}" for f in facts[:5])
        raise InitError(f"no file is a recording mocapik reads ({reasons})")
    kind = counts.most_common(1)[0][0]
    survey = Survey(facts, kind, {})
    for f in facts:
        if f.kind != kind:
            survey.notes.append(f"{f.path} left out: " + (f"a {f.kind} file, and the folder is "
                                f"{kind}" if f.kind else f.evidence))  # fmt: skip
    used = [f for f in facts if f.kind == kind]
    if kind not in ("c3d-markers", "c3d-segments"):  # a log's numbers carry no unit
        unit = guess_unit([transmitter_distance(f) for f in used])
        used = [in_unit(f, unit) for f in used]
    else:
        used = _point_units(used, survey, kind)
    for f, sid in zip(used, subject_ids([f.path for f in used]), strict=True):
        survey.subjects.setdefault(sid, []).append(f)
    return survey


def _point_units(used: list[FileFacts], survey: Survey, kind: str) -> list[FileFacts]:
    """Optical files with their lengths in the unit their numbers show, where none is declared.

    A C3D whose POINT:UNITS is empty was read as mm; where its markers' span says otherwise
    (scripts writing C3D often leave the unit out over metres), its positions are scaled and
    ``survey.point_units`` says so, for dataset.toml's [markers].point_units. A file whose
    declared unit gives no body's span cannot be read right by any table: an edit. A segment
    file's span is not judged (its axis points would hide a misread origin): an edit names
    [segments].point_units where its POINT:UNITS is empty.
    """
    from mocapik.ingest.spec import METRES_PER_UNIT

    empty = [f for f in used if not f.unit_declared]
    if kind == "c3d-segments":
        if empty:
            survey.edits.append(f"{len(empty)} C3D file(s) leave POINT:UNITS empty (e.g. "
                                f"{empty[0].path.as_posix()}): their segments' positions are "
                                "read as mm, C3D's default; if they are in another unit, give "
                                "[segments].point_units in dataset.toml")  # fmt: skip
        return used
    spans = [body_span_m(f.xyz_m) for f in used]
    odd = [(f, span) for f, span in zip(used, spans, strict=True)
           if f.unit_declared and not UNIT_OFF_M[0] <= span <= UNIT_OFF_M[1]]  # fmt: skip
    if odd:
        survey.edits.append(
            f"{len(odd)} file(s) hold markers spanning {odd[0][1]:.3g} m in their own unit "
            f"({odd[0][0].unit[1]}; e.g. {odd[0][0].path.as_posix()}), where a seated body "
            f"spans {BODY_SPAN_M[0]:g}-{BODY_SPAN_M[1]:g} m: a declared unit is read as it is, "
            "so export them again with the right one")  # fmt: skip
    if not empty:
        return used
    found = unit_of_empty([span for f, span in zip(used, spans, strict=True)
                           if not f.unit_declared])  # fmt: skip
    if found is None:
        survey.edits.append(f"{len(empty)} C3D file(s) leave POINT:UNITS empty (e.g. "
                            f"{empty[0].path.as_posix()}), and no length unit makes their "
                            "markers a seated body's size: give [markers].point_units in "
                            "dataset.toml, or export them again with their unit")  # fmt: skip
        return used
    if found[0] != "mm":
        survey.point_units = found
    factor = METRES_PER_UNIT[found[0]] / METRES_PER_UNIT["mm"]
    said = ("its own POINT:UNITS, or [markers].point_units where that is empty"
            if found[0] != "mm" else "its own POINT:UNITS (mm, C3D's default, where empty)")
    return [dataclasses.replace(f, unit=("m", said)) if f.unit_declared
            else rescaled(f, factor, ("m", said)) for f in used]  # fmt: skip


def subject_ids(paths: list[Path]) -> list[str]:
    """Each file's subject: its first folder, else its name's first word, else ``S1``.

    The first word counts when the names differ in it and every one holds a digit (S01_...).
    """
    if all(len(p.parts) > 1 for p in paths):
        return [_safe(p.parts[0]) for p in paths]
    words = [re.split(r"[_\-\s.]+", p.stem)[0] for p in paths]
    if len(set(words)) > 1 and all(any(c.isdigit() for c in w) for w in words):
        return [_safe(w) for w in words]
    return ["S1"] * len(paths)


def _safe(text: str) -> str:
    out = re.sub(r"[^A-Za-z0-9_.-]", "_", text).lstrip(".") or "S"
    return out


def _write(survey: Survey, raw: Path, out: Path) -> None:
    (out / "raw").mkdir(parents=True, exist_ok=True)
    rows, subjects, frames = [], [], {}
    sources: dict[str, str] = {}  # the dataset's file -> its path under RAW_DIR
    facts_of: dict[str, FileFacts] = {}  # the dataset's file -> what the survey found in it
    listed = _listed_targets(raw, survey)
    for sid, files in survey.subjects.items():
        (out / "raw" / sid).mkdir(parents=True, exist_ok=True)
        names: set[str] = set()
        aims: list[FloatArray | None] = []  # each file's listed target [m] in L, if a reach's
        for f in files:
            tid = _unique(_safe(f.path.stem), names)
            target = out / "raw" / sid / f"{tid}{f.path.suffix.lower()}"
            _link(raw / f.path, target)
            rows.append(_trial_row(sid, tid, target.relative_to(out).as_posix(), f))
            sources[target.relative_to(out).as_posix()] = f.path.as_posix()
            facts_of[target.relative_to(out).as_posix()] = f
            aims.append(_target_point(listed(f.path.as_posix(), tid))
                        if rows[-1]["kind"] == "reach" else None)  # fmt: skip
        if not any(r["kind"] == "static" for r in rows if r["subject_id"] == sid):
            rows += _static_from_a_stretch(sid, files, rows, _unique("static", names))
        if survey.kind == "c3d-markers":
            with warnings.catch_warnings():  # markers never seen give all-NaN means: no group
                warnings.simplefilter("ignore", RuntimeWarning)
                frames[sid] = _subject_frame(files, aims)
        up = frames[sid][0].rotation[2] if sid in frames else None  # L's z in the lab frame
        _held_statics(sid, rows, facts_of, survey, up)
        subjects.append(_subject_row(sid, files, survey))
    held = any(r.get("posture") for r in rows)
    trials = pd.DataFrame(rows, columns=[*TRIAL_HEADER, "posture"] if held else list(TRIAL_HEADER))
    _targets(raw, trials, sources, listed, survey)
    write_bytes_atomic(out / "trials.csv", trials.to_csv(index=False).encode())
    write_bytes_atomic(out / "subjects.csv", pd.DataFrame(subjects).to_csv(index=False).encode())
    toml = dataset_toml(survey, raw, frames)
    write_bytes_atomic(out / "dataset.toml", toml.encode())
    if survey.kind not in ("c3d-markers", "c3d-segments"):
        landmarks_template(out, survey)
    write_bytes_atomic(out / "init_notes.md", notes_text(survey, raw).encode())


def _unique(name: str, taken: set[str]) -> str:
    out, k = name, 2
    while out in taken:
        out, k = f"{name}_{k}", k + 1
    taken.add(out)
    return out


def _link(source: Path, target: Path) -> None:
    """``target`` a hard link to ``source`` where the disk allows, else a copy."""
    if target.exists():
        target.unlink()
    try:
        os.link(source, target)
    except OSError:
        shutil.copy2(source, target)


def _is_wand(f: FileFacts) -> bool:
    wand = [label for label in f.labels if any(w in label.upper() for w in WAND_WORDS)]
    return len(wand) >= 3


def _trial_row(sid: str, tid: str, file: str, f: FileFacts) -> dict[str, object]:
    row: dict[str, object] = {c: "" for c in TRIAL_HEADER}
    row.update(subject_id=sid, trial_id=tid, file=file, kind="reach")
    if _is_wand(f):
        row["kind"] = "pointer"
    elif f.still_share >= STATIC_SHARE:
        row["kind"] = "static"
        start, end = max(f.still, key=lambda s: s[1] - s[0])
        row["onset_s"], row["offset_s"] = start, end
    return row


def _static_from_a_stretch(sid: str, files: list[FileFacts], rows: list[dict[str, object]],
                           tid: str) -> list[dict[str, object]]:  # fmt: skip
    """A static row (trial ``tid``) on the subject's longest still stretch, if 1 s or longer."""
    best = None
    for f in files:
        for start, end in f.still:
            if best is None or end - start > best[2] - best[1]:
                best = (f, start, end)
    if best is None:
        return []
    f, start, end = best
    file = next(r["file"] for r in rows if r["subject_id"] == sid
                and Path(str(r["file"])).stem.startswith(_safe(f.path.stem)))  # fmt: skip
    row: dict[str, object] = {c: "" for c in TRIAL_HEADER}
    row.update(subject_id=sid, trial_id=tid, file=file, onset_s=start, offset_s=end,
               kind="static")  # fmt: skip
    return [row]


HELD_ELBOW_DEG = 30.0  # a static elbow bent more than this is no zero posture (arm straight)
HELD_ARM_DEG = 30.0  # nor an upper arm this far from hanging (a T-pose, the arms forward)
# The elbow's three points: a landmark's marker, else Plug-in Gait's (the wrist bar's middle).
ELBOW_POINTS = ((("GH",), ("RSHO",)), (("EJC",), ("RELB",)), (("WJC",), ("RWRA", "RWRB")))


def _held_statics(sid: str, rows: list[dict[str, object]], facts_of: dict[str, FileFacts],
                  survey: Survey, up: FloatArray | None = None) -> None:  # fmt: skip
    """``posture = "held"`` on the subject's static rows not in the zero posture, with a note.

    The zero posture hangs the arm straight; a static trial held seated (hands on the thighs,
    elbow bent) or in a T-pose (the arm raised) calibrates the geometry, with the angles' zero
    taken from the template (docs/pipeline.md), only if trials.csv says it is held. The upper
    arm is judged where ``up`` (3,), the vertical in the lab frame, is known.
    """
    for r in rows:
        f = facts_of.get(str(r["file"]))
        if r["subject_id"] != sid or r["kind"] != "static" or f is None:
            continue
        points = _arm_points(f, float(str(r["onset_s"]) or 0.0),
                             float(str(r["offset_s"]) or f.duration_s))  # fmt: skip
        if points is None:
            continue
        upper, fore = points[1] - points[0], points[2] - points[1]
        held = []
        elbow = _angle_deg(upper, fore)
        if elbow > HELD_ELBOW_DEG:
            held.append(f"the elbow bent {elbow:.0f} degrees, not the zero posture's straight arm")
        arm = 0.0 if up is None else _angle_deg(upper, -np.asarray(up))
        if arm > HELD_ARM_DEG:
            held.append(f"the upper arm {arm:.0f} degrees from hanging")
        if held:
            r["posture"] = "held"
            survey.notes.append(f"{sid}: the static trial holds {' and '.join(held)}: posture "
                                "= held in trials.csv (the zero is the template's)")  # fmt: skip


def _arm_points(f: FileFacts, start_s: float, end_s: float) -> list[FloatArray] | None:
    """GH, EJC and WJC (3, 3) over a still stretch, from their markers; None without them."""
    index = {n: i for i, n in enumerate(f.labels)}
    frames = f.xyz_m[int(start_s * f.rate_hz):max(int(end_s * f.rate_hz), 1)]
    points = []
    for named, plug_in_gait in ELBOW_POINTS:
        names = next((m for m in (named, plug_in_gait) if all(n in index for n in m)), None)
        if names is None or not frames.size:
            return None
        points.append(np.nanmedian(np.mean(frames[:, [index[n] for n in names]], axis=1), axis=0))
    return points


def _angle_deg(a: FloatArray, b: FloatArray) -> float:
    """The angle [deg] between two vectors (3,); 0 where either is not finite."""
    angle = float(np.degrees(vector_angle_rad(a, b)))
    return angle if np.isfinite(angle) else 0.0


def _subject_row(sid: str, files: list[FileFacts], survey: Survey) -> dict[str, object]:
    stature, how = PLACEHOLDER_STATURE_CM, ""
    estimate = _standing_stature_cm(files)
    if estimate is not None:
        stature, how = estimate, "from the head markers' height while standing (a guess)"
    else:
        survey.edits.append(f"subjects.csv, {sid}: stature_cm is a placeholder "
                            f"({PLACEHOLDER_STATURE_CM:g}); sex and age_years are empty")
    if how:
        survey.notes.append(f"{sid}: stature_cm {stature:g} {how}")
    return {"subject_id": sid, "sex": "", "age_years": "", "stature_cm": stature}


STANDING_PELVIS_M = 0.75  # the ASIS and PSIS higher above the floor than this: standing


def _standing_stature_cm(files: list[FileFacts]) -> float | None:
    """The top head markers' height above the lab floor (z = 0) + 2 cm, if it looks standing.

    Standing: that height within 1.3-2.1 m, and the pelvis markers, where there are, above
    :data:`STANDING_PELVIS_M` (a tall subject's head, seated, is as high as a short one's
    standing; the seated pelvis is not).
    """
    for f in files:
        index = {n: i for i, n in enumerate(f.labels)}
        head = [index[m] for m in ("LFHD", "RFHD", "LBHD", "RBHD") if m in index]
        if len(head) != 4 or not f.xyz_m.size:
            continue
        pelvis = [index[m] for m in PELVIS_MARKERS if m in index]
        if len(pelvis) == 4 and not np.nanmedian(f.xyz_m[:, pelvis, 2]) > STANDING_PELVIS_M:
            continue
        top = float(np.nanmedian(np.nanmax(f.xyz_m[:, head, 2], axis=1)))
        if 1.3 <= top + 0.02 <= 2.1:
            return round(100.0 * (top + 0.02), 1)
    return None


def _subject_frame(files: list[FileFacts], aims: list[FloatArray | None] | None = None,
                   ) -> tuple[LabFrame, list[Group], list[str]]:  # fmt: skip
    """One subject's lab frame, rigid groups and loose markers, over its files.

    ``aims``: each file's listed target (3,) [m] in L (None: none); with a fingertip marker,
    the reaches fix the heading (:func:`_heading_from_reaches`).
    """
    labels = files[0].labels
    common = [m for m in labels if all(m in f.labels for f in files)]
    columns = [[f.labels.index(m) for m in common] for f in files]
    xyz = np.concatenate([f.xyz_m[:, c] for f, c in zip(files, columns, strict=True)])
    moving = np.concatenate([_moving(f) for f in files])
    rest = _reference(files, columns)
    default_up = "y" if all(f.path.suffix.lower() == ".trc" for f in files) else "z"
    up = up_axis(tuple(common), rest, default_up)
    rigid, loose = _groups(common, xyz, moving)
    groups = name_segments(rigid, xyz, tuple(common), up[0])
    pivot = _hip_pivot(files, columns, common, _torso(groups))
    if ASSUMED_UP in up[1] and pivot is not None:  # no label shows up: the trunk's motion may
        up = up_from_pivot(rest[:, [common.index(m) for m in _torso(groups)]], pivot)
        groups = name_segments(rigid, xyz, tuple(common), up[0])  # the head: the highest
        pivot = _hip_pivot(files, columns, common, _torso(groups))
    forward, unfit = _heading_from_reaches(files, columns, common, aims or [], up[0])
    if forward is None:
        forward = forward_axis(tuple(common), rest, up[0], _torso(groups),
                               _hands(common, groups), _reach_starts(files, columns))  # fmt: skip
        forward = (forward[0], forward[1] + unfit)
    frame = lab_frame(up, forward, heading_range_deg(tuple(common), xyz, up[0]))
    frame = dataclasses.replace(frame, hip_pivot=pivot)
    return frame, groups, loose + [m for m in labels if m not in common]


def _heading_from_reaches(files: list[FileFacts], columns: list[list[int]], common: list[str],
                          aims: list[FloatArray | None],
                          up: FloatArray) -> tuple[tuple[FloatArray, str] | None, str]:  # fmt: skip
    """Forward from where the fingertip's marker went and the listed targets, if they fit.

    (forward, how), or None without a fingertip marker (:func:`fingertip_label`), enough
    spread targets, or a fit within :data:`MAX_FIT_RMS_M` (the other cues then give it); and
    where the targets did not fit, words saying so.
    """
    tip = fingertip_label(common)
    if tip is None:
        return None, ""
    ends, targets = [], []
    for f, c, aim in zip(files, columns, aims, strict=False):
        end = None if aim is None else reach_end(f.xyz_m[:, c[common.index(tip)]],
                                                 f.frame_rate_hz)  # fmt: skip
        if end is not None:
            ends.append(end)
            targets.append(aim)
    fit = heading_from_targets(np.array(ends).reshape(-1, 3), np.array(targets).reshape(-1, 3),
                               up)  # fmt: skip
    if fit is None:
        return None, ""
    forward, rms = fit
    if rms > MAX_FIT_RMS_M:
        return None, (f" (not from the listed targets: turned onto them, {tip}'s farthest "
                      f"points in {len(ends)} reaches miss them by {100 * rms:.0f} cm RMS; "
                      "are targets.csv's coordinates in metres, in L?)")
    return (forward, f"from the reaches: the turn about up that carries {tip}'s farthest "
            f"point in each of {len(ends)} reaches onto its listed target (within "
            f"{100 * rms:.1f} cm RMS)"), ""


def _torso(groups: list[Group]) -> tuple[str, ...]:
    """The markers of the group named torso (none: empty)."""
    return next((g.markers for g in groups if g.segment == "torso"), ())


def _hands(common: list[str], groups: list[Group]) -> tuple[str, ...]:
    """Markers on the hand: those named so, then the group named hand's."""
    named = tuple(m for m in ("RFIN", "FT", "RHAND", "FIN") if m in common)
    return named + next((g.markers for g in groups if g.segment == "hand"), ())


def _hip_pivot(files: list[FileFacts], columns: list[list[int]], common: list[str],
               torso: tuple[str, ...]) -> Pivot | None:  # fmt: skip
    """Where the torso cluster turns about over the subject's files (HPT without a pelvis)."""
    if not torso:
        return None
    at = [common.index(m) for m in torso]
    return torso_pivot([f.xyz_m[:, c][:, at] for f, c in zip(files, columns, strict=True)])


def _groups(common: list[str], xyz: np.ndarray,
            moving: np.ndarray) -> tuple[list[Group], list[str]]:  # fmt: skip
    """The subject's rigid groups (their segments not yet named) and the markers none holds.

    A marker named as a landmark is that landmark, not a cluster's (it may ride on one).
    """
    named = [m for m in common if m in LANDMARKS]
    clustered = [m for m in common if m not in named]
    keep = [common.index(m) for m in clustered]
    groups, loose = rigid_groups(tuple(clustered), pair_spread(xyz[:, keep], moving))
    groups, apart = split_by_prefix(groups)
    return groups, named + apart + loose


def _reference(files: list[FileFacts], columns: list[list[int]]) -> np.ndarray:
    """The frames the subject's heading is taken from.

    Its longest still stretch, else the first second of its first file (a trial starts at rest).
    """
    best = max(((f, c, s) for f, c in zip(files, columns, strict=True) for s in f.still),
               key=lambda x: x[2][1] - x[2][0], default=None)  # fmt: skip
    if best is not None:
        f, c, (start, end) = best
        return f.xyz_m[int(start * f.frame_rate_hz):int(end * f.frame_rate_hz)][:, c]
    f, c = files[0], columns[0]
    return f.xyz_m[:max(2, int(f.frame_rate_hz))][:, c]


def _reach_starts(files: list[FileFacts], columns: list[list[int]]) -> np.ndarray | None:
    """The first :data:`REST_AT_START_S` of each file that is not a static trial (T, M, 3)."""
    starts = [f.xyz_m[:max(2, int(REST_AT_START_S * f.frame_rate_hz))][:, c]
              for f, c in zip(files, columns, strict=True)
              if f.still_share < STATIC_SHARE and f.xyz_m.size]  # fmt: skip
    return np.concatenate(starts) if starts else None


def _moving(f: FileFacts) -> np.ndarray:
    keep = np.ones(f.frames, dtype=bool)
    for start, end in f.still:
        keep[int(start * f.frame_rate_hz):int(end * f.frame_rate_hz)] = False
    return keep


def _listed_targets(raw: Path, survey: Survey) -> Callable[[str, str], dict[str, str] | None]:
    """RAW_DIR/targets.csv's row for a file (its path under RAW_DIR) and trial id, or None.

    Its rows name a file (its path under RAW_DIR, or a name no other file has) or a trial_id.
    """
    path = raw / "targets.csv"
    if not path.is_file():
        return lambda source, tid: None
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    key = "file" if "file" in table else "trial_id"
    by = {Path(str(v)).as_posix(): r for v, r in zip(table[key], table.to_dict("records"),
                                                      strict=True)}  # fmt: skip
    stems = Counter(f.path.stem for files in survey.subjects.values() for f in files)

    def find(source: str, tid: str) -> dict[str, str] | None:
        unique = Path(source).stem if stems[Path(source).stem] == 1 else None
        return by.get(source) or (by.get(unique) if unique else None) or by.get(tid)

    return find


def _target_point(row: dict[str, str] | None) -> FloatArray | None:
    """A targets.csv row's target (3,) [m] in L, or None where it has none."""
    try:
        point = np.array([float(row[f"target_{a}"]) for a in "xyz"]) if row else None
    except (KeyError, ValueError):
        return None
    return point if point is not None and np.isfinite(point).all() else None


Listed = Callable[[str, str], "dict[str, str] | None"]  # a file and trial id -> its row


def _targets(raw: Path, trials: pd.DataFrame, sources: dict[str, str], listed: Listed,
             survey: Survey) -> None:  # fmt: skip
    """Targets from RAW_DIR/targets.csv (``listed``: :func:`_listed_targets`), where it has them."""
    reaches = trials["kind"] == "reach"
    if (raw / "targets.csv").is_file():
        found = 0
        for i in np.flatnonzero(reaches.to_numpy()):
            r = listed(sources[str(trials.at[i, "file"])], str(trials.at[i, "trial_id"]))
            if r is None:
                continue
            found += 1
            for col in TRIAL_HEADER[3:10]:
                if col in r:
                    trials.at[i, col] = r[col]
        survey.notes.append(f"targets of {found} of {int(reaches.sum())} reaches from "
                            "targets.csv")  # fmt: skip
    missing = int((reaches & trials["target_x"].astype(str).eq("")).sum())
    if missing:
        survey.edits.append(f"trials.csv: {missing} reach(es) have no target: they are "
                            "reconstructed only; give target_x, target_y, target_z (in the lab "
                            "frame L), target_azimuth_deg, target_height, target_distance_cm and "
                            "repetition to model them")  # fmt: skip
