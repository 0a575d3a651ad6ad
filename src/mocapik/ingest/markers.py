"""Optical markers (C3D or OpenSim TRC) as virtual birds: ``[tracker] kind = "c3d-markers"``.

Each tracked segment carries a rigid cluster of 3 or more markers (``[markers.clusters]``).
Its virtual bird is the cluster's pose: at the reference posture (the subject's static trial,
held still; else the first frame of its first trial in which every marker used is seen) the
bird's frame is parallel to the marker file's lab frame with its origin at the cluster's
centroid, and in every frame the least-squares rigid fit of the reference shape to the markers
seen (:mod:`mocapik.ingest.rigid`) gives its pose. A cluster with a marker missing
keeps going on the others while 3 are seen; with fewer, that frame is a gap (filled up to
``ingest.max_gap_s``). Each cluster's fit residual goes to tables/trial_notes.csv, per trial.

Landmarks (``[markers.landmarks]``) are defined on the reference posture: the mean of one or
more markers plus an offset in ``L``'s axes there (forward, left, up: at the zero posture each
segment's own axes), and fixed from then on in their segment's bird frame. HPT: with pelvis
markers, the midpoint of the two hip joint centres by the regression of Harrington et al.
(2007, J Biomech 40:595-602), per frame (a frame that misses one of the four places it by the
rigid fit of their static shape to the other three); the whole trial is then translated so
that it sits at ``[seat].hip_point`` (the linkage's base does not translate; a standing
subject's pelvis does). ``follow_pelvis = "heading"`` also turns each
frame about the vertical by the pelvis's change of heading (:mod:`mocapik.ingest.heading`: for
a standing subject who turns). Without pelvis markers, the seat gives HPT.

The built-in Vicon Plug-in Gait upper-body mapping (``preset = "plug-in-gait"``, the default)
needs no table at all; each entry of a table replaces the preset's. Its joint centres are
estimates from surface markers, stated here so they can be replaced: T1 at C7, SC at CLAV, GH
17 % of the acromion distance below RSHO (Rab et al. 2002, Gait Posture 15:113-119), EJC 3.5 cm
medial of RELB (half an elbow width), WJC the midpoint of RWRA and RWRB (Plug-in Gait's wrist
centre), FT at RFIN (the knuckle, not the fingertip), the head's landmarks from the four head
markers (HNJ 9 cm below their centre, TRL/TRR 4 cm below each side's midpoint, EYE 3.5 cm below
the front pair's midpoint: estimates from the stature template's proportions).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapik.body import SEGMENT_JOINT
from mocapik.errors import MocapikError
from mocapik.ingest.c3d_file import C3DContent, C3DError, read_c3d
from mocapik.ingest.heading import FOLLOW_PELVIS, heading_rad, turned_note, turns_back
from mocapik.ingest.partial_clusters import partial_poses
from mocapik.ingest.pelvis import pelvis_completed
from mocapik.ingest.pointer import PointerSpec, pointer_spec
from mocapik.ingest.problems import Repair
from mocapik.ingest.rigid import cluster_poses, rigid_fit
from mocapik.ingest.spec import METRES_PER_UNIT
from mocapik.joints import LANDMARKS

FloatArray = NDArray[np.float64]

MARKER_KEYS = ("preset", "clusters", "landmarks", "pelvis", "follow_pelvis", "pointer",
               "point_units")  # fmt: skip
PRESETS = ("plug-in-gait", "none")
PELVIS_MARKERS = ("LASI", "RASI", "LPSI", "RPSI")
# The segment each landmark is fixed to (its bird).
LANDMARK_SEGMENT = {"T1": "torso", "SC": "torso", "GH": "upper_arm", "EJC": "upper_arm",
                    "WJC": "forearm", "FT": "hand", "HNJ": "head", "EYE": "head",
                    "TRL": "head", "TRR": "head"}  # fmt: skip
HEAD_LANDMARKS = ("HNJ", "EYE", "TRL", "TRR")  # optional without a head cluster
RAB_GH_FRACTION = 0.17  # GH below the acromion marker, over the acromion distance
MIN_STATIC_FRAMES = 10  # a static trial's marker seen in fewer frames gives no steady place
# A cluster whose rigid fit leaves more (median over a trial) has not kept its reference shape:
# skin clusters leave 1-8 mm (a scapula's 8), two labels swapped within a cluster 25.
MAX_CLUSTER_FIT_M = 0.020


class MarkerError(MocapikError):
    """A marker file or the [markers] table cannot be used."""


@dataclass(frozen=True)
class LandmarkDef:
    """A landmark at the reference posture, from markers.

    The mean of ``markers`` plus ``offset_m`` [m] (``L``'s axes at the reference posture:
    forward, left, up; at the zero posture each segment's own), and, for GH by Rab's rule,
    ``below_acromions`` times the LSHO-RSHO distance down; or, with ``pointer``, where a
    pointer trial's wand touched it (:mod:`mocapik.ingest.pointer`).
    """

    markers: tuple[str, ...]
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    below_acromions: float = 0.0
    pointer: bool = False


@dataclass(frozen=True)
class MarkerSpec:
    """The [markers] table: segment -> cluster markers, landmark -> definition, pelvis markers."""

    clusters: dict[str, tuple[str, ...]]
    landmarks: dict[str, LandmarkDef]
    pelvis: tuple[str, ...] = PELVIS_MARKERS
    follow_pelvis: str = "none"  # or "heading" (mocapik.ingest.heading)
    pointer: PointerSpec | None = None  # the wand of the pointer trials
    # The length unit of a C3D file whose POINT:UNITS is empty or absent (a declared one is
    # always the file's): C3D's default, mm, unless the table says otherwise.
    point_units: str = "mm"

    @property
    def probed(self) -> tuple[str, ...]:
        """The landmarks a pointer trial gives."""
        return tuple(name for name, d in self.landmarks.items() if d.pointer)

    @property
    def tracked(self) -> tuple[str, ...]:
        """Our segments that have a bird (a cluster)."""
        return tuple(self.clusters)

    @property
    def clusters_place_no_landmark(self) -> bool:
        """No cluster marker is a landmark's: plates of their own (technical clusters).

        Not Plug-in Gait's segments, whose markers sit on the landmarks (RSHO, RELB, the wrist
        bar): the skin over a bony landmark slides otherwise than a plate.
        """
        on_landmarks = {m for d in self.landmarks.values() for m in d.markers}
        return not any(m in on_landmarks for c in self.clusters.values() for m in c)

    def placing(self) -> set[str]:
        """Every marker that places a landmark (its own, and the acromions for "below")."""
        names: set[str] = set()
        for d in self.landmarks.values():
            names |= set(d.markers) | ({"LSHO", "RSHO"} if d.below_acromions else set())
        return names

    def used(self) -> tuple[str, ...]:
        """Every marker a cluster or landmark uses (the reference frame must see them all)."""
        return tuple(sorted({m for c in self.clusters.values() for m in c} | self.placing()))


PLUG_IN_GAIT = MarkerSpec(
    clusters={"torso": ("C7", "T10", "CLAV", "STRN"), "head": ("LFHD", "RFHD", "LBHD", "RBHD"),
              "upper_arm": ("RSHO", "RUPA", "RELB"), "forearm": ("RFRM", "RWRA", "RWRB"),
              "hand": ("RWRA", "RWRB", "RFIN")},
    landmarks={
        "T1": LandmarkDef(("C7",)), "SC": LandmarkDef(("CLAV",)),
        "GH": LandmarkDef(("RSHO",), below_acromions=RAB_GH_FRACTION),
        "EJC": LandmarkDef(("RELB",), (0.0, 0.035, 0.0)),
        "WJC": LandmarkDef(("RWRA", "RWRB")), "FT": LandmarkDef(("RFIN",)),
        "HNJ": LandmarkDef(("LFHD", "RFHD", "LBHD", "RBHD"), (0.0, 0.0, -0.09)),
        "EYE": LandmarkDef(("LFHD", "RFHD"), (0.0, 0.0, -0.035)),
        "TRL": LandmarkDef(("LFHD", "LBHD"), (0.0, 0.0, -0.04)),
        "TRR": LandmarkDef(("RFHD", "RBHD"), (0.0, 0.0, -0.04)),
    },
)  # fmt: skip


def marker_spec(table: Any) -> MarkerSpec:
    """The [markers] table of dataset.toml (its preset, with its entries replacing the preset's).

    Raises:
        MarkerError: an unknown key, preset, segment or landmark, or a malformed entry.
    """
    table, preset = table_and_preset(table, "markers", MARKER_KEYS, PRESETS)
    base = PLUG_IN_GAIT if preset == "plug-in-gait" else MarkerSpec({}, {})
    clusters = _clusters(dict(base.clusters), dict(table.get("clusters", {})))
    landmarks = dict(base.landmarks)
    for name, value in dict(table.get("landmarks", {})).items():
        landmarks[name] = _landmark_def(name, value)
    if "head" not in clusters:  # an arm-only recording: no head to place landmarks on
        landmarks = {n: d for n, d in landmarks.items() if n not in HEAD_LANDMARKS}
    check_landmarks_covered(landmarks, set(clusters), "markers", "cluster in [markers.clusters]",
                            head_optional=True)  # fmt: skip
    pelvis = table.get("pelvis", list(PELVIS_MARKERS))
    if not (isinstance(pelvis, list) and len(pelvis) in (0, 4)):
        raise MarkerError("[markers].pelvis must list LASI, RASI, LPSI, RPSI's names (or be "
                          "empty: the seat gives HPT)")  # fmt: skip
    follow = follow_pelvis_option(table, "markers")
    if follow != "none" and not pelvis:
        raise MarkerError("[markers].follow_pelvis = \"heading\" needs the pelvis markers "
                          "([markers].pelvis)")  # fmt: skip
    pointer = None if "pointer" not in table else pointer_spec(table["pointer"], MarkerError)
    probed = [name for name, d in landmarks.items() if d.pointer]
    if probed and pointer is None:
        raise MarkerError(f"[markers.landmarks] {', '.join(probed)}: probed with a pointer, but "
                          "there is no [markers.pointer] (its markers, shape_m and "
                          "tip_m)")  # fmt: skip
    return MarkerSpec(clusters, landmarks, tuple(str(p) for p in pelvis), follow, pointer,
                      point_units_option(table, "markers"))  # fmt: skip


def _clusters(preset: dict[str, tuple[str, ...]],
              entries: dict[str, Any]) -> dict[str, tuple[str, ...]]:  # fmt: skip
    """[markers.clusters]: the preset's clusters with the table's entries replacing them.

    ``head = []`` drops the head's cluster (no head markers: the manual model alone).

    Raises:
        MarkerError: an unknown segment, or fewer than 3 marker names.
    """
    clusters = dict(preset)
    for segment, names in entries.items():
        if segment not in set(LANDMARK_SEGMENT.values()):
            raise MarkerError(f"[markers.clusters].{segment}: not a segment; expected one of "
                              f"{', '.join(sorted(set(LANDMARK_SEGMENT.values())))}")  # fmt: skip
        if segment == "head" and names == []:
            clusters.pop("head", None)
            continue
        if not (isinstance(names, list) and len(names) >= 3
                and all(isinstance(n, str) for n in names)):  # fmt: skip
            raise MarkerError(f"[markers.clusters].{segment} must list 3 or more marker names "
                              f"(a rigid cluster), got {names!r}")  # fmt: skip
        clusters[segment] = tuple(names)
    return clusters


def follow_pelvis_option(table: dict[str, Any], name: str) -> str:
    """[markers] or [segments]'s ``follow_pelvis`` ("none", the default, or "heading").

    Raises:
        MarkerError: another value.
    """
    follow = table.get("follow_pelvis", "none")
    if follow not in FOLLOW_PELVIS:
        raise MarkerError(f"[{name}].follow_pelvis {follow!r}: expected one of "
                          f"{', '.join(FOLLOW_PELVIS)}")  # fmt: skip
    return str(follow)


def point_units_option(table: dict[str, Any], name: str) -> str:
    """[markers] or [segments]'s ``point_units``: a C3D's unit where POINT:UNITS is empty.

    mm, C3D's own default, unless the table says otherwise; a declared unit is the file's.

    Raises:
        MarkerError: not a length unit.
    """
    units = table.get("point_units", "mm")
    if units not in METRES_PER_UNIT:
        raise MarkerError(f"[{name}].point_units {units!r}: expected one of "
                          f"{', '.join(METRES_PER_UNIT)} (the unit of a C3D file whose "
                          "POINT:UNITS is empty)")  # fmt: skip
    return str(units)


def table_and_preset(table: Any, name: str, keys: tuple[str, ...],
                     presets: tuple[str, ...]) -> tuple[dict[str, Any], str]:  # fmt: skip
    """A dataset.toml table of the marker kinds, its keys checked, and its preset.

    The preset is the first of ``presets`` unless the table names one.

    Raises:
        MarkerError: not a table, an unknown key, or an unknown preset.
    """
    table = {} if table is None else table
    if not isinstance(table, dict):
        raise MarkerError(f"[{name}] must be a table")
    unknown = sorted(set(table) - set(keys))
    if unknown:
        raise MarkerError(f"unknown key(s) {', '.join(unknown)} in [{name}]; expected "
                          f"{', '.join(keys)}")  # fmt: skip
    preset = table.get("preset", presets[0])
    if preset not in presets:
        raise MarkerError(f"[{name}].preset {preset!r}: expected one of {', '.join(presets)}")
    return table, str(preset)


def check_landmarks_covered(landmarks: dict[str, Any], tracked: set[str], name: str,
                            what: str, *, head_optional: bool = False) -> None:  # fmt: skip
    """Every landmark defined, each on a segment that is tracked.

    ``head_optional``: without a tracked head, its landmarks may be left out (the manual
    model alone).

    Raises:
        MarkerError: naming the landmarks missing, or the segment without a bird.
    """
    missing = [n for n in LANDMARK_SEGMENT if n not in landmarks
               and not (head_optional and n in HEAD_LANDMARKS and "head" not in tracked)]
    if missing:
        raise MarkerError(f"[{name}.landmarks] does not define {', '.join(missing)}")
    for landmark in landmarks:
        if LANDMARK_SEGMENT[landmark] not in tracked:
            raise MarkerError(f"landmark {landmark} belongs to the {LANDMARK_SEGMENT[landmark]}, "
                              f"which has no {what}")  # fmt: skip


def _landmark_def(name: str, value: Any) -> LandmarkDef:
    if name not in LANDMARK_SEGMENT:
        raise MarkerError(f"[markers.landmarks].{name}: not a landmark; expected one of "
                          f"{', '.join(LANDMARK_SEGMENT)} (HPT comes from the pelvis markers or "
                          "the seat)")  # fmt: skip
    if isinstance(value, str):
        return LandmarkDef((value,))
    if value == {"pointer": True}:
        return LandmarkDef((), pointer=True)
    if isinstance(value, dict) and set(value) <= {"markers", "offset_m"}:
        markers = value.get("markers")
        offset = value.get("offset_m", [0.0, 0.0, 0.0])
        if (isinstance(markers, list) and markers and all(isinstance(m, str) for m in markers)
                and isinstance(offset, list) and len(offset) == 3
                and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                        for v in offset)):  # fmt: skip
            return LandmarkDef(tuple(markers), (float(offset[0]), float(offset[1]),
                                                float(offset[2])))  # fmt: skip
    raise MarkerError(f"[markers.landmarks].{name} must be a marker name, "
                      f"{{markers = [...], offset_m = [x, y, z]}} (their mean plus an offset in "
                      f"metres, L's axes at the reference posture) or {{pointer = true}} (probed "
                      f"in a pointer trial), got {value!r}")  # fmt: skip


@dataclass(frozen=True, eq=False)
class MarkerTrial:
    """One marker file's markers.

    Times [s] (T,), labels (M,) without a ``Subject:`` prefix, positions [m] (T, M, 3) in the
    file's lab frame, NaN where a marker is not seen.
    """

    time_s: FloatArray
    labels: tuple[str, ...]
    xyz_m: FloatArray

    def select(self, keep: NDArray[np.bool_]) -> MarkerTrial:
        """The frames where ``keep`` (T,) is True."""
        return MarkerTrial(self.time_s[keep], self.labels, self.xyz_m[keep])

    def get(self, names: tuple[str, ...], where: str) -> FloatArray:
        """(T, len(names), 3) of the named markers."""
        index = {n: i for i, n in enumerate(self.labels)}
        absent = [n for n in names if n not in index]
        if absent:
            raise MarkerError(f"marker(s) {', '.join(absent)} ({where}) are not in the file"
                              f"{spelt_otherwise(absent, self.labels)}; it has "
                              f"{', '.join(self.labels)}")  # fmt: skip
        twice = [n for n in dict.fromkeys(names) if self.labels.count(n) > 1]
        if twice:  # which column is the marker's? The last one had been taken, silently
            columns = "; ".join(f"{n} in columns {_columns_of(self.labels, n)}" for n in twice)
            raise MarkerError(f"marker(s) {', '.join(twice)} ({where}) are labelled more than "
                              f"once in the file ({columns}): a labelling slip? Label each "
                              "marker once")  # fmt: skip
        return self.xyz_m[:, [index[n] for n in names]]


def _columns_of(labels: tuple[str, ...], name: str) -> str:
    """The 1-based columns where ``labels`` has ``name``, as text."""
    return ", ".join(str(i + 1) for i, m in enumerate(labels) if m == name)


def read_marker_file(path: Path, unit_if_absent: str = "mm") -> MarkerTrial:
    """A C3D (read with ezc3d) or TRC file's markers.

    ``unit_if_absent``: a C3D's length unit where its POINT:UNITS is empty or absent
    (``[markers].point_units``).

    Raises:
        MarkerError: not a readable C3D/TRC file, no markers, or an unknown length unit.
    """
    if path.suffix.lower() == ".trc":
        return _read_trc(path)
    try:
        content = read_c3d(path, unit_if_absent=unit_if_absent)
    except C3DError as exc:
        raise MarkerError(str(exc)) from None
    return c3d_markers(content)


def c3d_markers(content: C3DContent) -> MarkerTrial:
    """A C3D file's markers, from what :func:`mocapik.ingest.c3d_file.read_c3d` read.

    Raises:
        MarkerError: no markers.
    """
    xyz = content.points_m
    if xyz.shape[1] == 0:
        raise MarkerError("the C3D file has no markers (POINT data); segment poses in a "
                          "ROTATION group are the c3d-segments kind")  # fmt: skip
    time_s = np.arange(xyz.shape[2]) / content.point_rate_hz
    return MarkerTrial(time_s, tuple(_strip(list(content.point_labels))),
                       np.ascontiguousarray(np.transpose(xyz, (2, 1, 0))))  # fmt: skip


def spelt_otherwise(absent: list[str], labels: tuple[str, ...]) -> str:
    """What to add where the file's ``labels`` hold ``absent`` names in other letter case.

    `` (labels are case-sensitive: the file spells X as x)``, else ``""``.
    """
    folded = {n.casefold(): n for n in labels}
    cased = [f"{n} as {folded[n.casefold()]}" for n in absent if n.casefold() in folded]
    if not cased:
        return ""
    more = ", ..." if len(cased) > 4 else ""
    return f" (labels are case-sensitive: the file spells {', '.join(cased[:4])}{more})"


def _strip(labels: list[str]) -> list[str]:
    """``Derrick:C7`` -> ``C7`` (Vicon prefixes a subject's name)."""
    return [str(label).split(":")[-1].strip() for label in labels]


def _read_trc(path: Path) -> MarkerTrial:
    """An OpenSim TRC file: 5 header lines (the 3rd gives the units, the 4th the names)."""
    try:
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        keys, values = lines[1].split("\t"), lines[2].split("\t")
        header = dict(zip((k.strip() for k in keys), values, strict=False))
        unit = header.get("Units", "mm").strip()
        names = [n for n in lines[3].split("\t")[2:] if n.strip()]
        rows = [line.split("\t") for line in lines[5:] if line.strip()]
        width = 2 + 3 * len(names)  # a row may end early: exporters drop trailing empty fields
        if rows and len(rows[-1]) < width and not text.endswith(("\n", "\r")):
            rows.pop()  # but a last line cut within, with no end of line, is not a frame
        declared = header.get("NumFrames", "").strip()
        if declared.isdigit() and len(rows) < int(declared):
            raise MarkerError(f"the file is cut short: its header lists {declared} frames, "
                              f"{len(rows)} are in it (an interrupted copy or export?)")
        table = np.array([[float(v) if v.strip() else np.nan for v in r[:width]]
                          + [np.nan] * (width - len(r)) for r in rows])  # fmt: skip
    except (OSError, UnicodeDecodeError, IndexError, ValueError) as exc:
        raise MarkerError(f"not a TRC file ({type(exc).__name__}: {exc})") from None
    if unit not in METRES_PER_UNIT:
        raise MarkerError(f"TRC Units {unit!r} is not a length unit mocapik knows")
    xyz = table[:, 2:].reshape(len(table), len(names), 3) * METRES_PER_UNIT[unit]
    xyz[np.all(xyz == 0.0, axis=2)] = np.nan  # a gap written as zeros, as in a C3D (c3d_file)
    return MarkerTrial(table[:, 1] - table[0, 1], tuple(_strip(names)), xyz)


def pelvis_forward(pelvis: FloatArray) -> FloatArray:
    """The pelvis's forward direction (T, 3): the PSIS midpoint to the ASIS midpoint.

    ``pelvis``: LASI, RASI, LPSI, RPSI (T, 4, 3).
    """
    return np.asarray((pelvis[:, 0] + pelvis[:, 1] - pelvis[:, 2] - pelvis[:, 3]) / 2.0)


def hip_point(pelvis: FloatArray) -> FloatArray:
    """Midpoint of the hip joint centres [m], (T, 3), from LASI, RASI, LPSI, RPSI (T, 4, 3).

    Harrington et al. (2007): with PW the ASIS distance and PD the depth from the ASIS to the
    PSIS midpoints, each centre lies -0.24 PD - 9.9 mm anterior and -0.30 PW - 10.9 mm superior
    of the ASIS midpoint (and +-0.33 PW + 7.3 mm lateral: their midpoint is on the midline).
    """
    lasi, rasi, lpsi, rpsi = (pelvis[:, k] for k in range(4))
    mid_asis, mid_psis = (lasi + rasi) / 2, (lpsi + rpsi) / 2
    right = rasi - lasi
    width = np.linalg.norm(right, axis=1)
    right = right / width[:, None]
    forward = mid_asis - mid_psis
    depth = np.linalg.norm(forward, axis=1)
    forward = forward - np.sum(forward * right, axis=1)[:, None] * right
    forward /= np.linalg.norm(forward, axis=1)[:, None]
    up = np.cross(right, forward)
    return np.asarray(mid_asis + (-0.24 * depth - 0.0099)[:, None] * forward
                      + (-0.30 * width - 0.0109)[:, None] * up)  # fmt: skip


@dataclass(frozen=True, eq=False)
class MarkerModel:
    """One subject's reference: each cluster's shape and each landmark in its bird's frame.

    Attributes:
        spec: the [markers] table.
        birds: bird number -> segment, in SEGMENTS order.
        shapes: bird number -> (K, 3) its cluster at the reference posture [m] (lab frame).
        landmark_table: (bird index or -1, offset [m]) per landmark, as landmarks.csv gives.
        hip_target_m: where HPT is put, in the lab frame [m], or None (no pelvis markers).
        heading_rad: the pelvis's heading at the reference posture, when it is followed
            (:mod:`mocapik.ingest.heading`), else None.
        up_lab: the vertical (``L``'s z) in the lab frame, (3,).
        pelvis_shape: LASI, RASI, LPSI, RPSI (4, 3) at the reference posture [m] (lab frame),
            or None: fitted rigidly to the other three where a frame misses one.
        unseen: cluster markers the static trial does not see (NaN in ``shapes``): their
            clusters are fitted with the others (3 or more) in every trial.
        offsets_L: (11, 3) [m] each landmark's offset from its markers in ``L``'s axes, as
            placed at the reference posture (``offset_m`` and ``below_acromions``), meant in
            its own segment's axes (GH's below RSHO: the upper arm's, whose cluster carries
            RSHO); zero for none. A static held in another posture turns them with their
            segments (:func:`mocapik.ingest.held_posture.turned_offsets`).
        offset_frames: (11,) the joint frame each landmark's segment moves with
            (:data:`mocapik.body.SEGMENT_JOINT`; the torso's for HPT).
        acromions_L: LSHO - RSHO [m] at the reference posture in ``L``'s axes, (3,), where a
            landmark is placed below the acromions (the distance it is scaled by); else None.
    """

    spec: MarkerSpec
    birds: dict[int, str]
    shapes: dict[int, FloatArray]
    landmark_table: tuple[NDArray[np.int64], FloatArray]
    hip_target_m: FloatArray | None = None
    heading_rad: float | None = None
    up_lab: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    pelvis_shape: FloatArray | None = None
    unseen: tuple[str, ...] = ()
    offsets_L: FloatArray = field(default_factory=lambda: np.zeros((len(LANDMARKS), 3)))
    offset_frames: NDArray[np.int64] = field(default_factory=lambda: np.array(
        [SEGMENT_JOINT[LANDMARK_SEGMENT.get(n, "torso")] for n in LANDMARKS]))
    acromions_L: FloatArray | None = None

    def records(self, path: Path) -> tuple[FloatArray, list[str]]:
        """Records (time, bird, x, y, z [m], qx, qy, qz, qw) of one marker file, lab frame."""
        return marker_records(read_marker_file(path, self.spec.point_units), self)


def reference_model(trial: MarkerTrial, spec: MarkerSpec, birds: dict[int, str],
                    hip_point_lab_m: FloatArray, hip_point_l_m: FloatArray,
                    static: bool, lab_to_l: FloatArray | None = None) -> MarkerModel:  # fmt: skip
    """The subject's reference from one trial: its median (``static``) or its first full frame.

    ``hip_point_lab_m``: [seat].hip_point in the file's lab frame; ``hip_point_l_m`` in ``L``;
    ``lab_to_l``: the rotation from the lab frame to ``L`` ([transmitter].rotation; default
    the identity).
    """
    to_l = np.eye(3) if lab_to_l is None else np.asarray(lab_to_l, dtype=np.float64)
    up = to_l.T @ np.array([0.0, 0.0, 1.0])  # L's z, in the lab frame
    used = spec.used()
    pelvis = spec.pelvis if all(p in trial.labels for p in spec.pelvis) and spec.pelvis else ()
    xyz = trial.get(used + pelvis, "the [markers] table")
    ref, unseen = _reference_frame(xyz, used, pelvis, static, spec.clusters, spec.placing())
    at = dict(zip(used + pelvis, ref, strict=True))
    shift = np.zeros(3)
    if pelvis:
        shift = hip_point_lab_m - hip_point(ref[None, len(used):])[0]
    shapes = {b: np.stack([at[m] for m in spec.clusters[seg]]) + shift for b, seg in birds.items()}
    centroid = {seg: np.nanmean(shapes[b], axis=0) for b, seg in birds.items()}  # rigid_fit's
    index = np.full(len(LANDMARKS), -1, dtype=np.int64)
    offset = np.full((len(LANDMARKS), 3), np.nan)  # a landmark no cluster carries: not seen
    offset[LANDMARKS.index("HPT")] = hip_point_l_m
    order = list(birds)
    offsets_l = np.zeros((len(LANDMARKS), 3))
    acromions = None
    for name, d in spec.landmarks.items():
        seg = LANDMARK_SEGMENT[name]
        b = next(k for k, s in birds.items() if s == seg)
        index[LANDMARKS.index(name)] = order.index(b)
        if d.pointer:  # a pointer trial gives it (with_probed)
            offset[LANDMARKS.index(name)] = np.nan
            continue
        # The offset is in L's axes (forward, left, up) at the reference posture: at the zero
        # posture those are every segment's own axes, whichever way the lab's axes point.
        x = np.mean([at[m] for m in d.markers], axis=0) + shift + to_l.T @ np.array(d.offset_m)
        offsets_l[LANDMARKS.index(name)] = d.offset_m
        if d.below_acromions:
            down = d.below_acromions * float(np.linalg.norm(at["LSHO"] - at["RSHO"]))
            x -= down * up
            offsets_l[LANDMARKS.index(name), 2] -= down
            acromions = to_l @ (at["LSHO"] - at["RSHO"])
        offset[LANDMARKS.index(name)] = x - centroid[seg]
    heading = None
    if pelvis and spec.follow_pelvis == "heading":
        heading = float(heading_rad(pelvis_forward(ref[None, len(used):]), up)[0])
    return MarkerModel(spec, birds, shapes, (index, offset), hip_point_lab_m if pelvis else None,
                       heading, up, ref[len(used):] if pelvis else None, unseen,
                       offsets_l, acromions_L=acromions)  # fmt: skip


def _reference_frame(xyz: FloatArray, used: tuple[str, ...], pelvis: tuple[str, ...],
                     static: bool, clusters: dict[str, tuple[str, ...]], needed: set[str],
                     ) -> tuple[FloatArray, tuple[str, ...]]:  # fmt: skip
    """The markers (M, 3), ``used`` then ``pelvis``, of the reference posture of a trial.

    ``xyz``: the trial's (T, M, 3). A static trial, held still: each marker's median over the
    frames that see it; a cluster's marker it does not see (fallen off, hidden) is left out
    (NaN; returned) where 3 or more of that cluster are seen. Otherwise the first frame that
    sees every marker. ``needed``: the markers that place a landmark (never left out).

    Raises:
        MarkerError: a marker seen in too few static frames (a landmark's or the pelvis's, or
            a cluster's that keeps fewer than 3), or no frame sees them all.
    """
    if static:
        seen = np.isfinite(xyz).all(axis=2).sum(axis=0)
        rare = {m for m, n in zip(used + pelvis, seen, strict=True) if n < MIN_STATIC_FRAMES}
        spared = {m for names in clusters.values() if len(set(names) - rare) >= 3
                  for m in names if m in rare and m not in needed}  # fmt: skip
        if rare - spared:
            lacking = ", ".join(m for m in used + pelvis if m in rare - spared)
            raise MarkerError(f"marker(s) {lacking} are seen in fewer than {MIN_STATIC_FRAMES} "
                              "frames of the static trial: the reference posture cannot be "
                              "taken")  # fmt: skip
        keep = np.array([m not in spared for m in used + pelvis])
        ref = np.full(xyz.shape[1:], np.nan)
        ref[keep] = np.nanmedian(xyz[:, keep], axis=0)
        return ref, tuple(m for m in used if m in spared)
    full = np.flatnonzero(np.all(np.isfinite(xyz), axis=(1, 2)))
    if not full.size:
        raise MarkerError(f"no frame sees every marker the clusters and landmarks use "
                          f"({', '.join(used)}): the reference posture cannot be "
                          "taken")  # fmt: skip
    return np.asarray(xyz[full[0]]), ()


def _misshapen(seg: str, names: tuple[str, ...], reference: FloatArray, current: FloatArray,
               median_m: float) -> str:  # fmt: skip
    """Why a cluster cannot be fitted rigidly, with the two labels whose exchange would fit it.

    ``reference`` (K, 3) and ``current`` (T, K, 3) [m]: the cluster at the reference posture
    and in the trial; ``median_m``: its fit's median residual there.
    """
    said = (f"the {seg} cluster does not keep the shape of the reference posture: its rigid fit "
            f"leaves {median_m * 1000:.1f} mm (median over the trial; more than "
            f"{MAX_CLUSTER_FIT_M * 1000:.0f} mm)")
    with np.errstate(invalid="ignore", divide="ignore"):  # each marker's reach from the centre
        here = np.nanmedian(np.linalg.norm(current - np.nanmean(current, 1, keepdims=True), axis=2),
                            axis=0)  # fmt: skip
        there = np.linalg.norm(reference - np.nanmean(reference, axis=0), axis=1)
        scales = here / there
    ratio = float(np.nanmedian(scales))
    if not 0.4 <= ratio <= 2.5 and np.nanmax(scales) <= 1.2 * np.nanmin(scales):
        # every marker's distance scaled alike (the smallest unit factor is 2.54): a unit
        return (f"{said}: it is {ratio:.3g} times its size there, as if this file's lengths "
                "were in another unit than the reference posture's file (a C3D's POINT:UNITS, "
                "a TRC's Units)")  # fmt: skip
    best, pair = median_m, None
    for i, j in itertools.combinations(range(len(names)), 2):
        swapped = current.copy()
        swapped[:, [i, j]] = current[:, [j, i]]
        with np.errstate(invalid="ignore"):
            fit = float(np.nanmedian(rigid_fit(reference, swapped)[2]))
        if fit < best:
            best, pair = fit, (names[i], names[j])
    if pair is not None and best <= MAX_CLUSTER_FIT_M:
        return (f"{said}: {pair[0]} and {pair[1]} look swapped in this file (with their labels "
                f"exchanged it leaves {best * 1000:.1f} mm); label them as the reference "
                "posture's file does")
    return f"{said}: a marker mislabelled in this file, or come loose?"


def marker_records(trial: MarkerTrial, model: MarkerModel) -> tuple[FloatArray, list[str]]:
    """Records (time, bird, x, y, z [m], qx, qy, qz, qw) of the virtual birds, lab frame.

    With pelvis markers, every frame is first translated to put HPT at the hip point.
    """
    notes: list[str] = []
    shift = np.zeros((len(trial.time_s), 3))
    turn = None
    if model.hip_target_m is not None:
        pelvis = pelvis_completed(trial.get(model.spec.pelvis, "pelvis"), model.pelvis_shape,
                                  trial.time_s, notes)  # fmt: skip
        shift = model.hip_target_m - hip_point(pelvis)  # NaN where not completed: a gap
        if model.heading_rad is not None:
            heading = heading_rad(pelvis_forward(pelvis), model.up_lab)
            turn = turns_back(heading, model.heading_rad, model.up_lab)
            notes.append(turned_note(heading, model.heading_rad))
    # Every cluster in one fit: the clusters stacked frame by frame, padded with NaN markers.
    birds = list(model.birds.items())
    size = max(len(model.spec.clusters[seg]) for _, seg in birds)
    t_n = len(trial.time_s)
    reference = np.full((len(birds), size, 3), np.nan)
    current = np.full((t_n, len(birds), size, 3), np.nan)
    for c, (b, seg) in enumerate(birds):
        names = model.spec.clusters[seg]
        reference[c, : len(names)] = model.shapes[b]
        at = trial.get(names, f"the {seg} cluster") + shift[:, None]
        if turn is not None:  # about the vertical through HPT
            target = np.asarray(model.hip_target_m)
            at = np.einsum("tij,tkj->tki", turn, at - target) + target
        current[:, c, : len(names)] = at
    quat, origin, rms = cluster_poses(reference, current)  # origin: the centroid's
    for c, (_, seg) in enumerate(birds):
        fits = rms[:, c][np.isfinite(rms[:, c])]
        if fits.size and np.median(fits) > MAX_CLUSTER_FIT_M:
            k = len(model.spec.clusters[seg])
            raise MarkerError(_misshapen(seg, model.spec.clusters[seg], reference[c, :k],
                                         current[:, c, :k], float(np.median(fits))))  # fmt: skip
    # After the shape check, which judges the full fits alone (as the residual note does).
    full_rms = rms.copy()
    partial = partial_poses(reference, current, quat, origin, rms, trial.time_s)
    for c, (b, seg) in enumerate(birds):
        if partial[c]:
            notes.append(Repair(f"{seg} cluster: {partial[c]} frame(s) that see 1 or 2 of its "
                                "markers placed by them, the rest of the pose interpolated",
                                sensor=b, kind="partial_fits", number=int(partial[c])))  # fmt: skip
    for seg in (seg for _, seg in birds if set(model.spec.clusters[seg]) & set(model.unseen)):
        left_out = [m for m in model.spec.clusters[seg] if m in model.unseen]
        notes.append(f"{seg} cluster: fitted without {', '.join(left_out)}, which the static "
                     "trial does not see")  # fmt: skip
    rows = []
    for c, (b, seg) in enumerate(birds):
        block = np.empty((t_n, 9))
        block[:, 0] = trial.time_s
        block[:, 1] = b
        block[:, 2:5] = origin[:, c]
        block[:, 5:] = quat[:, c]
        rows.append(block[np.all(np.isfinite(block), axis=1)])
        seen = full_rms[:, c][np.isfinite(full_rms[:, c])]
        if seen.size:
            notes.append(f"{seg} cluster: rigid-fit residual median {np.median(seen) * 1000:.1f} "
                         f"mm, max {seen.max() * 1000:.1f} mm over {seen.size} frames")  # fmt: skip
    out = np.concatenate(rows)
    return out[np.lexsort((out[:, 1], out[:, 0]))], notes  # in time order, as trackers log
