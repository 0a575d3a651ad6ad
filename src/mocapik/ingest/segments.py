"""Segment poses from C3D files (the ROTATION group): ``[tracker] kind = "c3d-segments"``.

Markerless and IMU systems (Theia3D, Xsens, ...) export each body segment's pose per frame as a
4x4 matrix in the C3D ROTATION group. Each tracked segment's pose is its bird's, as it is
(``[segments.segments]``: our segment -> the file's label, ``_4X4`` dropped). Landmarks
(``[segments.landmarks]``) are a segment's origin plus an offset in that segment's frame
(metres), taken at the reference posture (the static trial's median, else the first frame in
which every segment used is seen) and fixed from then on in the bird of the segment the
landmark belongs to. HPT is the ``pelvis`` segment's origin, per frame, with the trial
translated to put it at ``[seat].hip_point`` (as for markers, :mod:`mocapik.ingest.markers`);
without one, the seat gives HPT. ``follow_pelvis = "heading"`` also turns each frame about the
vertical by the pelvis's change of heading (:mod:`mocapik.ingest.heading`).

Each segment's frame must be anatomical: ``axes`` (rows: forward, left, up in the file's
segment axes) says how its axes are named. The built-in Theia3D mapping (``preset =
"theia3d"``, the default; x right, y forward, z up) uses its segments torso,
head, r_uarm, r_larm, r_hand, r_clavicle and pelvis, whose origins are the joint centres (T1 and
SC at the torso's and the clavicle's origin, GH, EJC and WJC at the upper arm's, forearm's and
hand's, HNJ at the head's) and whose long axes point along -z of each frame. FT is 10 cm along
the hand (the knuckles, not the fingertip); EYE 9 cm forward and 6 cm up of the head's origin,
TRL and TRR 7.5 cm to each side, 1 cm back and 5 cm up (estimates from the stature template's
proportions).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.c3d_file import C3DError, read_c3d
from mocapik.ingest.heading import heading_rad, turned_note, turns_back
from mocapik.ingest.markers import (
    LANDMARK_SEGMENT,
    MarkerError,
    check_landmarks_covered,
    follow_pelvis_option,
    point_units_option,
    spelt_otherwise,
    table_and_preset,
)
from mocapik.joints import LANDMARKS
from mocapik.linkage import mean_rotation

FloatArray = NDArray[np.float64]

SEGMENT_KEYS = ("preset", "segments", "landmarks", "pelvis", "clavicle", "neck", "axes",
                "follow_pelvis", "point_units")  # fmt: skip
SEGMENT_PRESETS = ("theia3d", "none")


@dataclass(frozen=True)
class SegmentSpec:
    """The [segments] table: segment -> file label, landmark -> (file label, offset [m])."""

    segments: dict[str, str]
    landmarks: dict[str, tuple[str, tuple[float, float, float]]]
    pelvis: str = ""
    clavicle: str = ""  # the file's clavicle, whose frame holds SC -> GH (else the torso's)
    neck: str = ""  # the file's neck, whose frame holds T1 -> HNJ (else the torso's)
    # Rows: our forward, left and up in the file's segment axes (the segments' convention).
    axes: tuple[tuple[float, float, float], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
                                                    (0.0, 0.0, 1.0))  # fmt: skip
    follow_pelvis: str = "none"  # or "heading" (mocapik.ingest.heading)
    point_units: str = "mm"  # a C3D's length unit where its POINT:UNITS is empty (as [markers])

    @property
    def tracked(self) -> tuple[str, ...]:
        """Our segments that have a bird."""
        return tuple(self.segments)

    def used(self) -> tuple[str, ...]:
        """Every file label a bird, a landmark or HPT uses."""
        labels = set(self.segments.values()) | {s for s, _ in self.landmarks.values()}
        return tuple(sorted(labels | ({self.pelvis} if self.pelvis else set())))


ORIGIN = (0.0, 0.0, 0.0)
THEIA3D = SegmentSpec(
    segments={"torso": "torso", "head": "head", "upper_arm": "r_uarm", "forearm": "r_larm",
              "hand": "r_hand"},
    landmarks={"T1": ("torso", ORIGIN), "SC": ("r_clavicle", ORIGIN), "GH": ("r_uarm", ORIGIN),
               "EJC": ("r_larm", ORIGIN), "WJC": ("r_hand", ORIGIN),
               "FT": ("r_hand", (0.0, 0.0, -0.10)), "HNJ": ("head", ORIGIN),
               "EYE": ("head", (0.0, 0.09, 0.06)), "TRL": ("head", (-0.075, -0.01, 0.05)),
               "TRR": ("head", (0.075, -0.01, 0.05))},
    pelvis="pelvis", neck="neck",
    axes=((0.0, 1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),  # x right, y forward, z up
)  # fmt: skip


def segment_spec(table: Any) -> SegmentSpec:
    """The [segments] table of dataset.toml (its preset, with its entries replacing the preset's).

    Raises:
        MarkerError: an unknown key, preset, segment or landmark, or a malformed entry.
    """
    table, preset = table_and_preset(table, "segments", SEGMENT_KEYS, SEGMENT_PRESETS)
    base = THEIA3D if preset == "theia3d" else SegmentSpec({}, {})
    segments = dict(base.segments)
    for ours, label in dict(table.get("segments", {})).items():
        if ours not in set(LANDMARK_SEGMENT.values()) or not isinstance(label, str):
            raise MarkerError(f"[segments.segments].{ours} = {label!r}: expected one of "
                              f"{', '.join(sorted(set(LANDMARK_SEGMENT.values())))} = the file's "
                              "segment label")  # fmt: skip
        segments[ours] = label
    landmarks = dict(base.landmarks)
    for name, value in dict(table.get("landmarks", {})).items():
        landmarks[name] = _landmark(name, value)
    check_landmarks_covered(landmarks, set(segments), "segments",
                            "segment in [segments.segments]")
    extra = {key: table.get(key, getattr(base, key)) for key in ("pelvis", "clavicle", "neck")}
    for key, value in extra.items():
        if not isinstance(value, str):
            raise MarkerError(f"[segments].{key} must be a segment label or \"\", got {value!r}")
    axes = np.asarray(table.get("axes", base.axes), dtype=np.float64)
    if axes.shape != (3, 3) or not np.allclose(axes @ axes.T, np.eye(3), atol=1e-6) \
            or np.linalg.det(axes) < 0:  # fmt: skip
        raise MarkerError("[segments].axes must be a rotation: rows our forward, left and up in "
                          "the file's segment axes")  # fmt: skip
    follow = follow_pelvis_option(table, "segments")
    if follow != "none" and not extra["pelvis"]:
        raise MarkerError("[segments].follow_pelvis = \"heading\" needs a pelvis segment "
                          "([segments].pelvis)")  # fmt: skip
    return SegmentSpec(segments, landmarks, **extra,
                       axes=tuple((float(r[0]), float(r[1]), float(r[2])) for r in axes),
                       follow_pelvis=follow,
                       point_units=point_units_option(table, "segments"))  # fmt: skip


def _landmark(name: str, value: Any) -> tuple[str, tuple[float, float, float]]:
    if name not in LANDMARK_SEGMENT:
        raise MarkerError(f"[segments.landmarks].{name}: not a landmark; expected one of "
                          f"{', '.join(LANDMARK_SEGMENT)}")  # fmt: skip
    if isinstance(value, str):
        return value, ORIGIN
    if isinstance(value, dict) and set(value) <= {"segment", "offset_m"}:
        label, offset = value.get("segment"), value.get("offset_m", [0.0, 0.0, 0.0])
        if (isinstance(label, str) and isinstance(offset, list) and len(offset) == 3
                and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                        for v in offset)):  # fmt: skip
            return label, (float(offset[0]), float(offset[1]), float(offset[2]))
    raise MarkerError(f"[segments.landmarks].{name} must be a segment label (its origin) or "
                      f"{{segment = \"...\", offset_m = [x, y, z]}} (metres in that segment's "
                      f"frame), got {value!r}")  # fmt: skip


@dataclass(frozen=True, eq=False)
class SegmentTrial:
    """One file's segment poses.

    Times [s] (T,), labels (S,), positions [m] (T, S, 3) and rotations (T, S, 3, 3) in the
    file's lab frame, NaN where a segment is not seen.
    """

    time_s: FloatArray
    labels: tuple[str, ...]
    pos_m: FloatArray
    rot: FloatArray

    def select(self, keep: NDArray[np.bool_]) -> SegmentTrial:
        """The frames where ``keep`` (T,) is True."""
        return SegmentTrial(self.time_s[keep], self.labels, self.pos_m[keep], self.rot[keep])

    def index(self, label: str) -> int:
        """Position of a segment label."""
        if label not in self.labels:
            raise MarkerError(f"segment {label!r} is not in the file's ROTATION group"
                              f"{spelt_otherwise([label], self.labels)}; it has "
                              f"{', '.join(self.labels)}")  # fmt: skip
        return self.labels.index(label)


def read_segment_file(path: Path, unit_if_absent: str = "mm") -> SegmentTrial:
    """A C3D file's ROTATION group (ezc3d): 4x4 segment poses per frame.

    ``unit_if_absent``: the translations' unit where POINT:UNITS is empty
    (``[segments].point_units``).

    Raises:
        MarkerError: not a readable C3D file, or no ROTATION group.
    """
    try:
        content = read_c3d(path, rotations=True, unit_if_absent=unit_if_absent)
    except C3DError as exc:
        raise MarkerError(str(exc)) from None
    data = content.rotations
    if data is None:
        raise MarkerError("the C3D file has no ROTATION group (segment poses); markers are the "
                          "c3d-markers kind")  # fmt: skip
    labels = [str(v).removesuffix("_4X4").strip() for v in content.rotation_labels]
    rot = np.transpose(data[:3, :3], (3, 2, 0, 1))
    pos = np.transpose(data[:3, 3], (2, 1, 0))
    return SegmentTrial(np.arange(data.shape[3]) / content.rotation_rate_hz,
                        tuple(labels[: data.shape[2]]), np.ascontiguousarray(pos),
                        np.ascontiguousarray(rot))  # fmt: skip


@dataclass(frozen=True, eq=False)
class SegmentModel:
    """One subject's reference: each landmark in its bird's frame, where HPT is put.

    Attributes:
        spec: the [segments] table.
        birds: bird number -> our segment.
        landmark_table: (bird index or -1, offset [m]) per landmark, as landmarks.csv gives.
        hip_target_m: HPT's place in the lab frame [m], or None (the seat gives it).
        zero_posture_m: the landmarks in ``L`` at the zero posture [m], (11, 3), from the
            segment frames (:func:`zero_posture_from_frames`), for the calibration.
        birds_zero: the birds' poses there, (B, 12): origin [m], rotation rows (identity).
        heading_rad: the pelvis's heading at the reference posture, when it is followed
            (:mod:`mocapik.ingest.heading`), else None.
        up_lab: the vertical (``L``'s z) in the lab frame, (3,).
    """

    spec: SegmentSpec
    birds: dict[int, str]
    landmark_table: tuple[NDArray[np.int64], FloatArray]
    hip_target_m: FloatArray | None = None
    zero_posture_m: FloatArray | None = None
    birds_zero: FloatArray | None = None
    heading_rad: float | None = None
    up_lab: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))

    def records(self, path: Path) -> tuple[FloatArray, list[str]]:
        """Records (time, bird, x, y, z [m], qx, qy, qz, qw) of one file, lab frame."""
        return segment_records(read_segment_file(path, self.spec.point_units), self)


def segment_reference(trial: SegmentTrial, spec: SegmentSpec, birds: dict[int, str],
                      hip_point_lab_m: FloatArray, hip_point_l_m: FloatArray,
                      static: bool,
                      lab_to_l: FloatArray | None = None) -> SegmentModel:  # fmt: skip
    """The subject's reference from one trial: its median (``static``) or its first full frame.

    ``hip_point_lab_m``: [seat].hip_point in the file's lab frame; ``hip_point_l_m`` in ``L``;
    ``lab_to_l``: the rotation from the lab frame to ``L`` ([transmitter].rotation; default
    the identity).
    """
    to_l = np.eye(3) if lab_to_l is None else np.asarray(lab_to_l, dtype=np.float64)
    up = to_l.T @ np.array([0.0, 0.0, 1.0])  # L's z, in the lab frame
    pelvis = spec.pelvis if spec.pelvis in trial.labels else ""
    labels = [label for label in spec.used() if label != spec.pelvis] + ([pelvis] if pelvis else [])
    used = [trial.index(label) for label in labels]
    seen = np.all(np.isfinite(trial.rot[:, used].reshape(len(trial.time_s), -1)), axis=1)
    if not seen.any():
        raise MarkerError("no frame sees every segment the birds and landmarks use "
                          f"({', '.join(spec.used())})")  # fmt: skip
    if static:
        pos, rot = np.nanmedian(trial.pos_m, axis=0), mean_rotation(trial.rot)
    else:
        first = int(np.flatnonzero(seen)[0])
        pos, rot = trial.pos_m[first], trial.rot[first]
    shift = hip_point_lab_m - pos[trial.index(pelvis)] if pelvis else np.zeros(3)
    index = np.full(len(LANDMARKS), -1, dtype=np.int64)
    offset = np.zeros((len(LANDMARKS), 3))
    offset[LANDMARKS.index("HPT")] = hip_point_l_m
    order = list(birds)
    for name, (label, local) in spec.landmarks.items():
        k = trial.index(label)
        x = pos[k] + shift + rot[k] @ np.asarray(local)
        ours = LANDMARK_SEGMENT[name]
        b = next(n for n, s in birds.items() if s == ours)
        kb = trial.index(spec.segments[ours])
        index[LANDMARKS.index(name)] = order.index(b)
        offset[LANDMARKS.index(name)] = rot[kb].T @ (x - pos[kb] - shift)
    zero = zero_posture_from_frames(trial, spec, pos + shift, rot, hip_point_lab_m,
                                    hip_point_l_m)  # fmt: skip
    # At the zero posture each segment's frame is our axes: the bird (the file's segment
    # frame) is turned by ``axes`` there; a landmark on it gives its origin.
    axes = np.asarray(spec.axes)
    birds_zero = np.zeros((len(birds), 12))
    for k in range(len(birds)):
        i = int(np.flatnonzero(index == k)[0])
        birds_zero[k, :3] = zero[i] - axes @ offset[i]
        birds_zero[k, 3:] = axes.reshape(-1)
    heading = None
    if pelvis and spec.follow_pelvis == "heading":
        forward = rot[trial.index(pelvis)] @ axes[0]  # our forward, in the lab frame
        heading = float(heading_rad(forward[None], up)[0])
    return SegmentModel(spec, birds, (index, offset), hip_point_lab_m if pelvis else None,
                        zero, birds_zero, heading, up)  # fmt: skip


# The vector to each landmark from the one it hangs from, and our segment whose frame holds it.
VECTOR_FRAME = {"T1": "torso", "SC": "torso", "GH": "clavicle", "EJC": "upper_arm",
                "WJC": "forearm", "FT": "hand", "HNJ": "neck", "EYE": "head", "TRL": "head",
                "TRR": "head"}  # fmt: skip


def zero_posture_from_frames(trial: SegmentTrial, spec: SegmentSpec, pos: FloatArray,
                             rot: FloatArray, hip_point_lab_m: FloatArray,
                             hip_point_l_m: FloatArray) -> FloatArray:  # fmt: skip
    """The landmarks in ``L`` at the zero posture, from one frame's segment poses [m], (11, 3).

    Segment poses give each segment's own frame, anatomical in the systems that export them
    (``spec.axes`` names them: forward, left, up in the neutral posture): every vector between joint
    centres, expressed in the frame of the segment that carries it, is that vector at the
    zero posture, where every segment frame is parallel to ``L``. So any frame calibrates.

    Args:
        trial: for the labels.
        spec: the [segments] table.
        pos: (S, 3) the frame's segment origins [m] (lab), translated to put HPT at the hip
            point.
        rot: (S, 3, 3) the frame's segment rotations (lab).
        hip_point_lab_m: HPT in the lab frame [m].
        hip_point_l_m: HPT in ``L`` [m].
    """
    from mocapik.ingest.calibration import REFERENCE

    at = {}
    for name, (label, local) in spec.landmarks.items():
        k = trial.index(label)
        at[name] = pos[k] + rot[k] @ np.asarray(local)
    frame_label = {**spec.segments, "clavicle": spec.clavicle or spec.segments["torso"],
                   "neck": spec.neck or spec.segments["torso"]}  # fmt: skip
    zero = np.zeros((len(LANDMARKS), 3))
    zero[LANDMARKS.index("HPT")] = hip_point_l_m
    at["HPT"] = hip_point_lab_m
    for name, ref in REFERENCE.items():  # in chain order: each from one already placed
        k = trial.index(frame_label[VECTOR_FRAME[name]])
        vec = np.asarray(spec.axes) @ (rot[k].T @ (at[name] - at[ref]))
        zero[LANDMARKS.index(name)] = zero[LANDMARKS.index(ref)] + vec
    return zero


def segment_records(trial: SegmentTrial, model: SegmentModel) -> tuple[FloatArray, list[str]]:
    """Records of the birds (the tracked segments' poses), translated to put HPT in place."""
    from mocapik.ingest.records import quaternions_of

    shift = np.zeros((len(trial.time_s), 3))
    notes: list[str] = []
    turn = None
    if model.hip_target_m is not None:
        k = trial.index(model.spec.pelvis)
        shift = model.hip_target_m - trial.pos_m[:, k]
        if model.heading_rad is not None:
            forward = trial.rot[:, k] @ np.asarray(model.spec.axes)[0]
            heading = heading_rad(forward, model.up_lab)
            turn = turns_back(heading, model.heading_rad, model.up_lab)
            notes.append(turned_note(heading, model.heading_rad))
    rows = []
    for b, ours in model.birds.items():
        k = trial.index(model.spec.segments[ours])
        pos, rot = trial.pos_m[:, k] + shift, trial.rot[:, k]
        if turn is not None:  # about the vertical through HPT
            target = np.asarray(model.hip_target_m)
            pos = np.einsum("tij,tj->ti", turn, pos - target) + target
            rot = turn @ rot
        block = np.empty((len(trial.time_s), 9))
        block[:, 0] = trial.time_s
        block[:, 1] = b
        block[:, 2:5] = pos
        block[:, 5:] = quaternions_of(rot)
        rows.append(block[np.all(np.isfinite(block), axis=1)])
    out = np.concatenate(rows)
    return out[np.lexsort((out[:, 1], out[:, 0]))], notes
