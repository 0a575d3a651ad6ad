"""A subject's calibration at ingest: its reaches and static trials to its measured geometry.

The I/O shell's step after cleaning (:mod:`mocapik.ingest.load`): segment lengths from the
reaches' landmarks, the static trial's posture, and, for a static held in another posture than
the zero one, the elbow's axis from the reaches and the markers' offsets turned with their
segments (:mod:`mocapik.ingest.held_posture`).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.anthropometry import Anthropometry
from mocapik.body import SEGMENT_JOINT
from mocapik.ingest.calibration import Calibration, calibrate, held_bird_frames
from mocapik.ingest.cleaning import TrialPoses
from mocapik.ingest.head_pivot import steadiest_neck_turn
from mocapik.ingest.held_posture import (
    acromions_at_zero_m,
    hinge_axis,
    landmark_flexion,
    shifted_paths,
    static_declaration,
    turned_offsets,
)
from mocapik.ingest.landmarks import measured_anthropometry
from mocapik.ingest.spec import DatasetSpec
from mocapik.ingest.trial import IngestedTrial
from mocapik.joints import LANDMARKS
from mocapik.linkage import axis_rotation, build_linkage, joint_frames

FloatArray = NDArray[np.float64]

HEAD_JOINT = SEGMENT_JOINT["head"]  # the joint frame the head moves with
OFFSET_PASSES = 3  # held static: the markers' offsets turned, the subject calibrated again


def calibrated_subject(spec: DatasetSpec, sid: str, stature_m: float,
                       static_rows: pd.DataFrame, markers: Any, lm_table: tuple[Any, Any],
                       kept: list[IngestedTrial], static: list[FloatArray],
                       held: list[TrialPoses],
                       ) -> tuple[list[IngestedTrial], Calibration]:  # fmt: skip
    """Subject ``sid``'s calibration from its reaches and static trials, and the reaches it used.

    ``static_rows``: its static trials' rows of trials.csv; ``markers``: its marker or segment
    model (None for trackers); ``lm_table``: where each landmark is (its bird and offset);
    ``static``, ``held``: the static trials' landmark paths and bird poses.

    Raises:
        TrialError, AnthropometryError: the subject cannot be calibrated.
    """
    birds_zero = held_bird_frames([h.pos_m for h in held],
                                  [h.rot_bird_to_L for h in held]) if held else None
    source = "static"
    zero = getattr(markers, "zero_posture_m", None)
    if not static and zero is not None:
        # Segment poses: every frame holds the zero posture's vectors (segments.py).
        static, birds_zero = [zero[None]], getattr(markers, "birds_zero", None)
        source = "segment frames"
    posture, known = (static_declaration(static_rows) if source == "static"
                      and len(static_rows) else ("zero", {}))  # fmt: skip

    def calibrated_from(kept: list[IngestedTrial], static: list[FloatArray]) -> Calibration:
        measured = measured_anthropometry(
            stature_m, [t.landmarks_m for t in kept], spec.length_unit,
            hip_from_seat=bool(lm_table[0][LANDMARKS.index("HPT")] < 0))  # fmt: skip
        return calibrate(sid, measured, static, birds_zero, source, posture=posture,
                         known_rad=known,
                         elbow_axis_L=_elbow_axis(spec, kept, birds_zero, posture))

    calibrated = calibrated_from(kept, static)
    placed = kept
    offsets = getattr(markers, "offsets_L", None)  # [markers] only: segment poses have none
    head_deg = 0.0
    for _ in range(OFFSET_PASSES if posture == "held" and source == "static"
                   and offsets is not None else 0):  # fmt: skip
        turned = _offsets_turned(markers, calibrated.anthropometry, kept, static, held,
                                 birds_zero)  # fmt: skip
        if turned is None:
            break
        placed, static_placed, head_deg = turned  # placed again, calibrated again
        calibrated = calibrated_from(placed, static_placed)
    if head_deg:
        calibrated = _noted(calibrated, f"; the head's offsets turned {head_deg:+.1f} degrees "
                            "about its left-right axis past the head solved, where HNJ keeps "
                            "its distance from T1 steadiest over the reaches")  # fmt: skip
    return placed, calibrated


def _noted(calibrated: Calibration, note: str) -> Calibration:
    """``calibrated`` with ``note`` added to its rows' static_posture (their last column)."""
    rows = [(*row[:-1], f"{row[-1]}{note}") for row in calibrated.rows]
    return replace(calibrated, rows=rows)


def _offsets_turned(markers: Any, anthropometry: Anthropometry, kept: list[IngestedTrial],
                    static: list[FloatArray], held: list[TrialPoses],
                    birds_zero: FloatArray | None,
                    ) -> tuple[list[IngestedTrial], list[FloatArray], float] | None:  # fmt: skip
    """The reaches and static paths with the markers' landmark offsets turned at the held posture.

    And the turn [deg] the head's offsets took past the head solved (:func:`_head_turn_rad`).

    A [markers] landmark's offset from its markers (EJC medial of the epicondyle, GH below the
    acromion, the head's landmarks below its markers) is given in the segments' axes at the
    zero posture, and was placed in ``L``'s axes at the static trial. Where the static holds
    another posture, each offset turns with its segment there
    (:func:`mocapik.ingest.held_posture.turned_offsets`). None where nothing moves by 0.1 mm.
    """
    q_held = anthropometry.static_q_rad
    if q_held is None or birds_zero is None or len(static) != len(held):
        return None
    linkage = build_linkage(anthropometry)
    q = np.asarray(q_held)
    _, frames = joint_frames(linkage, q)  # each joint frame's rotation at the held posture
    offsets = _offsets_at_zero(frames, markers)
    rescaled = offsets - markers.offsets_L  # placed at the static: the distance held
    moved = turned_offsets(frames, offsets, markers.offset_frames) + rescaled
    if not np.abs(moved).max() >= 1e-4:
        return None
    bird_of = np.asarray(markers.landmark_table[0])
    rot_held = birds_zero[:, 3:].reshape(-1, 3, 3)
    angle = _head_turn_rad(frames[HEAD_JOINT], markers, kept, moved, bird_of, rot_held)
    if angle:  # the head's frame turned as far as its pivot in the reaches says
        frames = frames.copy()
        frames[HEAD_JOINT] = axis_rotation(frames[HEAD_JOINT][:, 1],
                                           np.asarray(angle)) @ frames[HEAD_JOINT]
        moved = turned_offsets(frames, offsets, markers.offset_frames) + rescaled
    kept = [replace(t, landmarks_m=shifted_paths(t.landmarks_m, t.poses.rot_bird_to_L, bird_of,
                                                 moved, rot_held)) for t in kept]  # fmt: skip
    static = [shifted_paths(path, h.rot_bird_to_L, bird_of, moved, rot_held)
              for path, h in zip(static, held, strict=True)]  # fmt: skip
    return kept, static, float(np.degrees(angle))


def _offsets_at_zero(frames: FloatArray, markers: Any) -> FloatArray:
    """The markers' landmark offsets (11, 3) [m], in ``L``, with the acromion distance at zero.

    ``frames`` (14, 3, 3): the joint frames' rotations at the held posture. A landmark placed
    below the acromions has the distance from the static (:attr:`MarkerModel.acromions_L`);
    held otherwise than at zero, it is taken back to zero
    (:func:`mocapik.ingest.held_posture.acromions_at_zero_m`).
    """
    offsets = np.array(markers.offsets_L, dtype=np.float64)
    acromions = getattr(markers, "acromions_L", None)
    if acromions is None:
        return offsets
    for name, d in markers.spec.landmarks.items():
        if d.below_acromions and not d.pointer:
            i = LANDMARKS.index(name)
            held = np.asarray(acromions, dtype=np.float64)
            zero = acromions_at_zero_m(held, d.below_acromions,
                                       frames[int(markers.offset_frames[i])])  # fmt: skip
            # placed with the distance held (reference_model): that share, zero's instead
            offsets[i, 2] += d.below_acromions * (float(np.linalg.norm(held)) - zero)
    return offsets


def _head_turn_rad(head: FloatArray, markers: Any, kept: list[IngestedTrial],
                   moved: FloatArray, bird_of: NDArray[np.int64],
                   rot_held: FloatArray) -> float:  # fmt: skip
    """The head's turn [rad] past its solved frame at the static that its offsets take, or 0.0.

    About the head's left-right axis there; ``head`` (3, 3): that frame's rotation.

    Where HNJ is placed at an offset from the head's markers and the reaches show where the
    head turns on the neck (:func:`mocapik.ingest.head_pivot.steadiest_neck_turn`); T1 as the
    other offsets (``moved``, (11, 3) [m]) place it.
    """
    h, t1 = LANDMARKS.index("HNJ"), LANDMARKS.index("T1")
    offset = np.asarray(markers.offsets_L[h], dtype=np.float64)
    b = int(bird_of[h])
    if b < 0 or int(markers.offset_frames[h]) != HEAD_JOINT or not (
            np.linalg.norm(offset) >= 1e-3):  # fmt: skip
        return 0.0
    hnj = np.concatenate([t.landmarks_m[:, h] for t in kept])
    t1_m = np.concatenate([t.landmarks_m[:, t1] for t in kept])
    if bird_of[t1] >= 0:
        t1_m = t1_m + _carried(kept, int(bird_of[t1]), rot_held) @ moved[t1]
    return steadiest_neck_turn(hnj, t1_m, _carried(kept, b, rot_held), offset, head)


def _carried(kept: list[IngestedTrial], bird: int, rot_held: FloatArray) -> FloatArray:
    """(N, 3, 3) how a displacement at the static moves with ``bird`` over the reaches' samples."""
    rot = np.concatenate([t.poses.rot_bird_to_L[:, bird] for t in kept])
    return np.asarray(rot @ rot_held[bird].T, dtype=np.float64)


def _elbow_axis(spec: DatasetSpec, kept: list[IngestedTrial], birds_zero: FloatArray | None,
                posture: str) -> FloatArray | None:  # fmt: skip
    """The elbow's axis in ``L`` at a held static trial, from the reaches' sensors.

    Those on the upper arm and on the forearm (or the hand); None for a zero-posture static,
    without both sensors placed by the static, or if the reaches do not show it.
    """
    if posture != "held" or birds_zero is None:
        return None
    order = kept[0].poses.birds
    by_segment = {spec.birds.get(b): k for k, b in enumerate(order)}
    upper = by_segment.get("upper_arm")
    fore = by_segment.get("forearm", by_segment.get("hand"))
    if upper is None or fore is None:
        return None
    same = [t for t in kept if t.poses.birds == order]
    rot = np.concatenate([t.poses.rot_bird_to_L for t in same])
    bend = np.concatenate([landmark_flexion(t.landmarks_m) for t in same])
    axis = hinge_axis(rot[:, upper], rot[:, fore], bend)
    if axis is None:
        return None
    return np.asarray(birds_zero[upper, 3:].reshape(3, 3) @ axis, dtype=np.float64)
