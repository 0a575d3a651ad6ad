"""The text ``mocapik init`` writes: dataset.toml with its evidence, landmarks.csv, the notes."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mocapik.body import SEGMENTS
from mocapik.ingest.markers import PELVIS_MARKERS as PELVIS
from mocapik.ingest.markers import PLUG_IN_GAIT
from mocapik.ingest.segments import THEIA3D
from mocapik.joints import LANDMARKS
from mocapik.survey.frame import FloatArray, LabFrame, heading_words, mean_rotation
from mocapik.survey.groups import RIGID_SD_M, Group

if TYPE_CHECKING:
    from mocapik.survey.files import FileFacts
    from mocapik.survey.init import Survey

QUATERNION_KINDS = ("polhemus-liberty", "ndi")
# Plug-in Gait's cluster markers: a folder with every one of them takes the preset.
PLUG_IN_GAIT_LABELS = tuple(sorted({m for c in PLUG_IN_GAIT.clusters.values() for m in c}))
Frames = dict[str, tuple[LabFrame, list[Group], list[str]]]


def _q(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _list(names: tuple[str, ...] | list[str]) -> str:
    return "[" + ", ".join(_q(n) for n in names) + "]"


def _in_files(values: list[str], what: str) -> str:
    """``what`` 'in all N files', or 'in K of N files' with the others named."""
    counts = Counter(values)
    top, n = counts.most_common(1)[0]
    if n == len(values):
        return f"{what} in the one file" if n == 1 else f"{what} in all {n} files"
    others = ", ".join(f"{v} in {c}" for v, c in counts.items() if v != top)
    return f"{what} in {n} of {len(values)} files (CHECK: {others})"


def _rate(hz: float) -> str:
    """A nominal rate: the whole number of Hz within 1 % of the measured one, else to 0.001 Hz.

    Logs measure their rate on bursty stamps; trackers run at whole rates (120, 240 Hz).
    """
    if not np.isfinite(hz):
        return "nan"
    near = round(hz)
    return repr(float(near)) if near and abs(hz - near) <= 0.01 * near else repr(round(hz, 3))


def dataset_toml(survey: Survey, raw: Path, frames: Frames) -> str:
    """dataset.toml: every value the files gave with its evidence, EDIT where none could."""
    used = [f for files in survey.subjects.values() for f in files]
    rates = [_rate(f.rate_hz) for f in used]
    rate = Counter(rates).most_common(1)[0][0]
    lines = [f"# Written by mocapik init from {raw.name}/ ({len(used)} files). Each value says "
             "where it came from;", "# EDIT marks what only you know (init_notes.md lists "
             "them). Then: mocapik check, mocapik run.",
             f"name = {_q(raw.name)}", "format_version = 1", "", "[units]"]  # fmt: skip
    optical = survey.kind in ("c3d-markers", "c3d-segments")
    if optical:
        lines.append('length = "m"                 # targets and [seat] in metres; each file '
                     "scales its markers by " + used[0].unit[1])
    else:
        lines.append(f"length = {_q(used[0].unit[0])}  # {used[0].unit[1]}; EDIT if not")
    table = used[0].table if survey.kind == "tracker-table" else None
    turns = str(table["orientation"]) if table else ""
    lines.append('angle = "deg"                # ' + (
                 "unused: the orientations come from the markers" if optical else
                 "unused: the orientations are quaternions" if survey.kind in QUATERNION_KINDS
                 or turns == "quaternion" else "unused: the orientations are rotation "
                 "matrices" if turns == "matrix" else
                 "EDIT: the log's Euler angles' unit (init does not judge it)"))  # fmt: skip
    lines += ["", "[tracker]", f"kind = {_q(survey.kind)}  # "
              + _in_files([f.kind for f in used], used[0].evidence), f"sampling_hz = {rate}  # "
              + _in_files(rates, "the files' own rate (measured "
                          + ", ".join(sorted({f"{f.rate_hz:.6g}" for f in used})[:3])
                          + " Hz)")]  # fmt: skip
    pelvis = optical and all(all(m in f.labels for m in PELVIS) for f in used)
    translation, hip = (("translation = [0.0, 0.0, 0.0]", "hip_point = [0.0, 0.0, 0.0]  # HPT "
                         "from the pelvis markers (Harrington) is placed here") if pelvis
                        else _hip_point(frames))  # fmt: skip
    if table is not None:
        lines += ["", *_table(table, used)]
    lines += ["", *_transmitter(survey, frames, translation), "", "[seat]", hip]
    if survey.kind == "c3d-markers":
        lines += ["", *_markers(survey, frames)]
    elif survey.kind == "c3d-segments":
        lines += ["", *_segments(used)]
    else:
        lines += ["", *_birds(survey)]
    return "\n".join(lines) + "\n"


def _segments(used: list[FileFacts]) -> list[str]:
    """[segments]: Theia3D's preset where every file has its labels, else from the labels.

    Our segments and landmarks where the files name them so (each landmark a segment's
    origin); EDIT for the others, and for the segments' axes (init cannot tell them).
    """
    common = set.intersection(*(set(f.labels) for f in used))
    theia = {*THEIA3D.segments.values(), *(s for s, _ in THEIA3D.landmarks.values())}
    if theia <= common:
        pelvis = "" if THEIA3D.pelvis in common else "  # no pelvis segment: EDIT pelvis = \"\""
        return ["[segments]", 'preset = "theia3d"  # its segment labels in every file (docs/'
                f"recordings.md){pelvis}"]
    ours = [m for m in SEGMENTS if m in common]
    marks = [m for m in LANDMARKS if m != "HPT" and m in common]
    lines = ["[segments]", 'preset = "none"  # the files name the segments and landmarks as '
             "mocapik does", 'pelvis = ""  # no pelvis segment: the seat gives HPT',
             "axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]  # EDIT: rows forward, "
             "left, up in the file's segment axes (init cannot tell)", "",
             "[segments.segments]"]  # fmt: skip
    lines += [f"{m} = {_q(m)}  # a segment so named in every file" for m in ours]
    lines += [f"# EDIT: {m} = \"the file's label of the {m}\"" for m in SEGMENTS
              if m not in ours]  # fmt: skip
    lines += ["", "[segments.landmarks]  # a landmark -> a segment's label (its origin), or "
              "{segment = ..., offset_m = [x, y, z]}"]  # fmt: skip
    lines += [f"{m} = {_q(m)}  # a segment so named: its origin" for m in marks]
    lines += [f"# EDIT: {m} = {{segment = ..., offset_m = [x, y, z]}}" for m in LANDMARKS
              if m != "HPT" and m not in marks]  # fmt: skip
    return lines


def _table(table: dict[str, object], used: list[FileFacts]) -> list[str]:
    """[table] of a tracker-table, from its column names (what they leave open: EDIT)."""
    same = sum(f.table == table for f in used)
    where = "all" if same == len(used) else f"{same} of {len(used)}"
    position = [str(c) for c in table["position"]]  # type: ignore[attr-defined]
    turns = [str(c) for c in table["orientation_columns"]]  # type: ignore[attr-defined]
    lines = [f"[table]  # from the column names (the same in {where} files); EDIT what they "
             "do not say", 'layout = "wide"  # a row per time, each sensor\'s columns '
             "numbered", f"delimiter = {json.dumps(table['delimiter'])}",  # json escapes a tab
             f"time = {_q(str(table['time']))}",
             f"time_unit = {_q(str(table['time_unit']))}  # from the time column's name"
             + ("" if table["time_unit"] != "s" else " (none said: seconds)"),
             f"position = {_list(position)}",
             f"orientation = {_q(str(table['orientation']))}",
             f"orientation_columns = {_list(turns)}"]  # fmt: skip
    if "quaternion_order" in table:
        lines.append(f"quaternion_order = {_q(str(table['quaternion_order']))}  # the order "
                     "of its columns' names")
    if "euler_order" in table:
        lines += [f"euler_order = {_q(str(table['euler_order']))}  # EDIT: a guess (the "
                  "Flock of Birds' azimuth, elevation, roll: Rz Ry Rx); the names do not say",
                  'euler_convention = "intrinsic"  # EDIT: a guess, as the Flock of Birds']
    if table["orientation"] == "matrix":
        lines.append('matrix_order = "row"  # r11, r12, r13, ...: rows first; EDIT if the '
                     "matrix turns transmitter coordinates into the sensor's")
    return lines


def dataset_rotation(frames: Frames) -> tuple[FloatArray, float]:
    """The lab-to-L rotation (3, 3) for all subjects, and how far [deg] the farthest's is off.

    The mean of the subjects' own (:func:`mean_rotation`) that share the first subject's up
    axis: one subject's heading is off by its head's asymmetry (the ear canals' line turned
    2 degrees RMS from square over 12 departing synthetic heads, up to 5), the subjects'
    mean by less. Where subjects sit turned in truth, the spread says so.
    """
    first = next(iter(frames.values()))[0].rotation
    alike = [f.rotation for f, _, _ in frames.values() if np.allclose(f.rotation[2], first[2])]
    rot = mean_rotation(alike)
    spread = max(float(np.degrees(np.arccos(np.clip((np.trace(f.rotation @ rot.T) - 1) / 2,
                                                    -1, 1)))) for f, _, _ in frames.values())
    return rot, spread


SEAT_SPREAD_M = 0.03  # subjects' pivots farther apart than this did not share a seat


def _hip_point(frames: Frames) -> tuple[str, str]:
    """[transmitter].translation and [seat].hip_point: L's origin at HPT.

    HPT is the point the torso cluster turns about, where every subject's motion fixes it;
    else both are left for the user.
    """
    zero = "translation = [0.0, 0.0, 0.0]"
    edit = "hip_point = [0.0, 0.0, 0.0]  # EDIT: the subject's hip point in L, in [units].length"
    if not frames:  # a tracker's log: HPT digitised on the torso sensor, or the seat's
        return zero, edit
    if any(f.hip_pivot is None for f, _, _ in frames.values()):
        return zero, edit + " (the trunk's motion does not fix the point it turns about)"
    rot = dataset_rotation(frames)[0]  # the [transmitter] rotation: p_L = R p_lab
    fits = [f.hip_pivot for f, _, _ in frames.values() if f.hip_pivot is not None]  # all
    points = np.array([rot @ p.point_m for p in fits])
    hip = np.median(points, axis=0)
    spread = float(np.max(np.linalg.norm(points - hip, axis=1)))
    how = (f"the point the torso cluster turns about in the reaches (fit within "
           f"{1000.0 * max(p.rms_m for p in fits):.1f} mm RMS, {sum(p.frames for p in fits)} "
           f"frames of {len(fits)} subject(s), within {1000 * spread:.0f} mm of each other)")
    if spread > SEAT_SPREAD_M:
        value = "[" + ", ".join(f"{v:.4f}" for v in hip) + "]"
        return zero, f"hip_point = {value}  # EDIT: {how}: one seat for all?"
    shift = "[" + ", ".join(f"{-v:.4f}" for v in hip) + "]"
    return (f"translation = {shift}  # puts HPT at L's origin: {how}",
            "hip_point = [0.0, 0.0, 0.0]  # HPT, L's origin ([transmitter].translation)")


def _transmitter(survey: Survey, frames: Frames, translation: str) -> list[str]:
    """[transmitter]: the lab-to-L rotation, then the ``translation`` line (:func:`_hip_point`)."""
    lines = ["[transmitter]"]
    if not frames:
        return [*lines, "rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]  # "
                "EDIT: the transmitter's axes in L (x forward, y left, z up): p_L = R p_tx + t",
                "translation = [0.0, 0.0, 0.0]  # EDIT: the transmitter's origin in L"]
    rot, spread = dataset_rotation(frames)
    frame = next(iter(frames.values()))[0]
    rows = ", ".join("[" + ", ".join(f"{v:.6f}" for v in r) + "]" for r in rot)
    whose = (f"the mean of the {len(frames)} subjects' (each within {spread:.1f} degrees of it)"
             if len(frames) > 1 else f"from subject {next(iter(frames))}")  # fmt: skip
    forward = f"{frame.forward_how}: {heading_words(rot[0], rot[2])}"
    if len(frames) > 1:  # each subject's heading found alike, the rotation their mean
        forward = f"{frame.forward_how}, each subject's: {heading_words(rot[0], rot[2])} on average"
    guessed = [w for w, how in (("up", frame.up_how), ("forward", frame.forward_how))
               if "CHECK" in how]
    if guessed:  # a heading off by 15 degrees turns the torso's and shoulder's angles as much
        them = "it" if len(guessed) == 1 else "them"
        survey.edits.append(f"dataset.toml [transmitter].rotation: {' and '.join(guessed)} "
                            f"guessed (see its comments): check {them}, or give the lab's axes")
    return [*lines, f"# lab -> L (p_L = R p_lab), {whose}",
            f"# up: {frame.up_how}", f"# forward: {forward}",
            f"rotation = [{rows}]", translation]


def _markers(survey: Survey, frames: Frames) -> list[str]:
    used = [f for files in survey.subjects.values() for f in files]
    pig = [m for m in PLUG_IN_GAIT_LABELS if all(m in f.labels for f in used)]
    turns = max(f.pelvis_turns_deg for f, _, _ in frames.values())
    follow = ([f'follow_pelvis = "heading"  # the pelvis turns by up to {turns:.0f} degrees: '
               "its turns are taken off every frame"] if turns else [])  # fmt: skip
    pelvis = all(all(m in f.labels for m in PELVIS) for f in used)
    units = ([f"point_units = {_q(survey.point_units[0])}  # {survey.point_units[1]}"]
             if survey.point_units else [])  # fmt: skip
    if len(pig) == len(PLUG_IN_GAIT_LABELS):
        seat = [] if pelvis else ["pelvis = []  # no pelvis markers: the seat gives HPT"]
        return ["[markers]", f'preset = "plug-in-gait"  # its {len(pig)} upper-body labels in '
                f"every file; its clusters and landmarks (docs/recordings.md)", *seat, *follow,
                *units]
    _, groups, loose = next(iter(frames.values()))
    lines = ["[markers]", 'preset = "none"  # not Plug-in Gait: clusters from the markers that '
             "move together", f"pelvis = {_list(list(PELVIS)) if pelvis else '[]'}  # "
             + ("the four pelvis markers" if pelvis else "no pelvis markers: the seat gives HPT"),
             *follow, *units,
             "", "[markers.clusters]  # rigid groups: every pair's distance within "
             f"{1000 * RIGID_SD_M:.0f} mm (sd over the moving frames)"]  # fmt: skip
    return lines + _cluster_lines(groups) + _landmark_lines(survey, groups, loose)


def _cluster_lines(groups: list[Group]) -> list[str]:
    """[markers.clusters]' entries: each rigid group given a segment, and the others noted."""
    lines = []
    for g in groups:
        if g.segment in SEGMENTS:
            lines.append(f"{g.segment} = {_list(list(g.markers))}  # spread "
                         f"{1000 * g.spread_m:.1f} mm; segment {g.how}")
        else:
            lines.append(f"# another rigid group ({g.how}): {_list(list(g.markers))}")
    if "head" not in {g.segment for g in groups}:
        lines.append("# no head group: an arm-only recording (the manual model alone)")
    return lines


def _landmark_lines(survey: Survey, groups: list[Group], loose: list[str]) -> list[str]:
    """[markers.landmarks]: markers named as landmarks; EDIT and the candidates for the rest."""
    as_landmark = [m for m in loose if m in LANDMARKS and m != "HPT"]
    lines = ["", "[markers.landmarks]  # a landmark -> a marker, or {markers = [...], "
             "offset_m = [x, y, z]}"]  # fmt: skip
    lines += [f"{m} = {_q(m)}  # a marker named as the landmark" for m in as_landmark]
    heads = "head" in {g.segment for g in groups}
    wanted = [n for n in LANDMARKS if n != "HPT" and n not in as_landmark
              and (heads or n not in ("HNJ", "EYE", "TRL", "TRR"))]
    # A rigid group no segment takes is markers riding one segment together: landmarks on the
    # head (its ears, eye and neck) ride it as rigidly as its cluster does.
    spare = [m for g in groups if not g.segment for m in g.markers]
    others = [m for m in loose if m not in as_landmark] + spare
    if wanted:
        lines.append(f"# EDIT: {', '.join(wanted)}; markers no cluster holds (landmark "
                     f"candidates): {', '.join(others) or 'none'}")
        survey.edits.append(f"dataset.toml [markers.landmarks]: place {', '.join(wanted)} at a "
                            "marker or the mean of markers plus an offset; candidates: "
                            + (", ".join(others) or "none (every marker is in a cluster)"))
    return lines


def _birds(survey: Survey) -> list[str]:
    used = [f for files in survey.subjects.values() for f in files]
    sensors = sorted({s for f in used for s in f.labels}, key=int)
    position_only = sorted({s for f in used for s in f.position_only}, key=int)
    lines = ["[birds]  # EDIT: sensor number -> the segment it is strapped to (torso, head, "
             "upper_arm, forearm, hand)"]
    for k, s in enumerate(sensors):
        guess = SEGMENTS[k] if k < len(SEGMENTS) else "hand"
        lines.append(f"{s} = {_q(guess)}  # EDIT: a placeholder, in the Flock of Birds order")
    if position_only:
        lines.append(f"# sensor(s) {', '.join(position_only)} record positions only (no "
                     "orientation): list them in [landmark_tracks] instead (docs/recordings.md)")
        survey.edits.append(f"dataset.toml: sensor(s) {', '.join(position_only)} are "
                            "position-only: move them to [landmark_tracks]")
    survey.edits.append("dataset.toml [birds]: which sensor is on which segment; "
                        "landmarks.csv: each landmark in its sensor's frame (a digitised "
                        "calibration)")  # fmt: skip
    return lines


def landmarks_template(out: Path, survey: Survey) -> None:
    """landmarks.csv with every subject's landmarks and empty positions (EDIT)."""
    from mocapik.atomic import write_bytes_atomic

    rows = ["subject_id,landmark,bird,x,y,z"]
    for sid in survey.subjects:
        rows += [f"{sid},{name},,,," for name in LANDMARKS if name != "HPT"]
    write_bytes_atomic(out / "landmarks.csv", ("\n".join(rows) + "\n").encode())


def notes_text(survey: Survey, raw: Path) -> str:
    """init_notes.md: what to edit, then every file's facts."""
    lines = [f"# What mocapik init found in {raw.name}/", "", "## To edit", ""]
    lines += [f"- {e}" for e in survey.edits] or ["- nothing: run `mocapik check`, then "
                                                  "`mocapik run`"]
    if survey.notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in survey.notes]
    lines += ["", "## Files", "", "| file | subject | kind | rate (Hz) | duration (s) | "
              "labels | missing | still stretches (s) |", "|---|---|---|---|---|---|---|---|"]
    for sid, files in survey.subjects.items():
        for f in files:
            still = ", ".join(f"{a:g}-{b:g}" for a, b in f.still) or "none"
            labels = " ".join(f.labels[:12]) + (" ..." if len(f.labels) > 12 else "")
            lines.append(f"| {f.path.as_posix()} | {sid} | {f.kind} | {f.rate_hz:.6g} | "
                         f"{f.duration_s:.2f} | {labels} ({len(f.labels)}) | "
                         f"{100 * f.missing:.1f} % | {still} |")
    return "\n".join(lines) + "\n"
