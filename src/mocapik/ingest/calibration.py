"""A subject's linkage from that subject: calibration from a static trial, or the template.

In a static trial (``kind = static`` in trials.csv) the subject holds the zero posture (or,
``posture = held``, another still posture: :mod:`mocapik.ingest.held_posture`): upright,
arm hanging, looking straight ahead. There every joint frame is parallel to ``L``, so the
landmarks' positions (the median over the trial's samples, robust to a twitch) give every
segment's vectors directly, directions and lengths (but for the elbow, whose zero is the
straight arm: a static trial held with the elbow bent reconstructs at that flexion): the joint
offsets and the head's landmark offsets of the linkage
(:func:`mocapik.linkage.offsets_from_zero_posture`), as OpenSim's scaling and marker placement
fit a model to a static pose. The birds' poses held there place each bird on its segment.

Without a static trial, segment lengths come from the median landmark distances over the
subject's reaches, and directions from the stature template. Directions cannot be estimated
from the reaches themselves: a vector's direction in its segment's frame (SC to GH in the
clavicle, say) is indistinguishable from a constant offset of the joint angles that turn it,
so a subject whose GH sits 5 cm behind the template's gets angles off by a constant instead.

Pure functions on arrays; the ingest shell (:mod:`mocapik.ingest.load`) reads the trials.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mocapik.anthropometry import (
    Anthropometry,
    from_stature,
    from_zero_posture,
    straight_elbow,
)
from mocapik.ingest.held_posture import solve_held_posture, turned_to_zero, with_reach_neck
from mocapik.joints import JOINT_NAMES, LANDMARKS
from mocapik.linkage import build_linkage, mean_rotation, vector_angle_rad, zero_posture

FloatArray = NDArray[np.float64]

ELBOW = JOINT_NAMES.index("elbow_flexion")
MIN_STATIC_S = 0.5  # a static trial shorter than this is set aside [s]
TEMPLATE_WARNING_M = 0.03  # a landmark farther than this from the template's is named [m]
STILL_WARNING_M = 0.01  # a static trial whose landmarks wander more than this is named [m]
NOT_ZERO_POSTURE_DEG = 15.0  # a zero-posture static's torso or upper arm turned further: named
# A held posture is solved with the template's axes, then again with the axes of the geometry
# that gives (:func:`mocapik.linkage.segment_axes`): each pass turns an axis by the last's
# change of the segment's direction, a few degrees at first.
AXIS_PASSES = 3
# The landmark each landmark's vector is measured from (the joint centre it hangs from).
REFERENCE = {"T1": "HPT", "SC": "T1", "GH": "SC", "EJC": "GH", "WJC": "EJC", "FT": "WJC",
             "HNJ": "T1", "EYE": "HNJ", "TRL": "HNJ", "TRR": "HNJ"}  # fmt: skip
CALIBRATION_COLUMNS = (
    "subject_id", "landmark", "relative_to", "source", "x_mm", "y_mm", "z_mm",
    "template_x_mm", "template_y_mm", "template_z_mm", "departure_mm", "static_residual_mm",
    "warning", "static_posture",
)  # fmt: skip


@dataclass(frozen=True, eq=False)
class Calibration:
    """One subject's calibrated geometry and its summary.

    Attributes:
        anthropometry: the geometry the linkage is built from (``zero_posture_m`` set when
            calibrated from a static trial).
        source: ``"static"`` or ``"template"``.
        rows: the subject's rows of tables/calibration.csv (:data:`CALIBRATION_COLUMNS`).
        warnings: each landmark departing more than :data:`TEMPLATE_WARNING_M` from the
            template, and a static trial in which the subject did not hold still.
    """

    anthropometry: Anthropometry
    source: str
    rows: list[tuple[object, ...]] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def static_posture(paths_m: list[FloatArray]) -> tuple[FloatArray, FloatArray]:
    """The held posture of static trials: landmark medians [m], (11, 3), and spread [m], (11,).

    ``paths_m``: each static trial's landmark paths (T_i, 11, 3) in ``L``. The spread is each
    landmark's median distance from its median position (how still the subject held).
    """
    stacked = np.concatenate(paths_m, axis=0)
    held = np.median(stacked, axis=0)
    spread = np.median(np.linalg.norm(stacked - held, axis=2), axis=0)
    return held, spread


def held_bird_frames(pos_m: list[FloatArray], rot: list[FloatArray]) -> FloatArray:
    """Each bird's held pose over static trials: (B, 12), origin [m] then rotation rows.

    ``pos_m`` (T_i, B, 3) and ``rot`` (T_i, B, 3, 3) per trial, in ``L``. The origin is the
    median; the rotation the chordal mean (the mean matrix projected onto the rotations).
    """
    p = np.median(np.concatenate(pos_m), axis=0)
    r = mean_rotation(np.concatenate(rot))
    return np.concatenate([p, r.reshape(len(p), 9)], axis=1)


def calibrate(subject_id: str, measured: Anthropometry, static_paths_m: list[FloatArray],
              birds_zero: FloatArray | None = None, source_name: str = "static", *,
              posture: str = "zero", known_rad: dict[int, float] | None = None,
              elbow_axis_L: FloatArray | None = None) -> Calibration:  # fmt: skip
    """A subject's geometry: from its static trials if any, else ``measured``.

    ``measured`` is the template's directions with the lengths measured in the reaches.
    A static trial ``posture = "held"`` (not the zero posture) is solved first, with the
    angles ``known_rad`` declares fixed, and its geometry turned back to the zero posture
    (:mod:`mocapik.ingest.held_posture`).

    Args:
        subject_id: for the table and the warnings.
        measured: the subject's anthropometry from its reaches (stature and lengths).
        static_paths_m: the landmark paths (T_i, 11, 3) in ``L`` [m] of its static trials.
        birds_zero: its birds' held poses in them (:func:`held_bird_frames`), or None.
        source_name: what the zero posture comes from, for the table (``static``, or
            ``segment frames`` for segment poses, :mod:`mocapik.ingest.segments`).
        posture: what the static trials held: ``"zero"`` or ``"held"`` (any other).
        known_rad: the held angles declared, joint index -> [rad] (``"held"`` only).
        elbow_axis_L: the elbow's axis in ``L`` at the held posture, from the reaches
            (:func:`mocapik.ingest.held_posture.hinge_axis`), or None (``"held"`` only).
    """
    template = zero_posture(build_linkage(from_stature(measured.stature_m)))
    spread = np.full(len(LANDMARKS), np.nan)
    if static_paths_m:
        held, spread = static_posture(static_paths_m)
        # A landmark no sensor carries (the head's, without a head sensor): the template's,
        # placed from T1.
        t1 = LANDMARKS.index("T1")
        untracked = ~np.all(np.isfinite(held), axis=1)
        held[untracked] = held[t1] + template[untracked] - template[t1]
        held_q: tuple[float, ...] | None = None
        if posture == "held":
            lengths_only = build_linkage(measured)  # the template's directions
            q = solve_held_posture(lengths_only, held, known_rad, elbow_axis_L=elbow_axis_L)
            straight = turned_to_zero(lengths_only, held, q)
            for _ in range(AXIS_PASSES):  # the subject's axes follow its segments: refine
                own = build_linkage(from_zero_posture(measured.stature_m, straight))
                q = solve_held_posture(own, held, known_rad, start_rad=q,
                                       elbow_axis_L=elbow_axis_L)  # fmt: skip
                straight = turned_to_zero(own, held, q)
            straight = with_reach_neck(straight, measured.neck_m)
            elbow = float(q[ELBOW])
            held_q = tuple(float(v) for v in q)
        else:
            straight, elbow = straight_elbow(held)
        anthropometry = from_zero_posture(measured.stature_m, straight)
        source = source_name
        anthropometry = dataclasses.replace(anthropometry, static_elbow_rad=elbow, birds_zero=(
            None if birds_zero is None else tuple(tuple(float(v) for v in row)
                                                  for row in birds_zero)),
            static_q_rad=held_q)  # fmt: skip
    else:
        anthropometry, source = measured, "template"
    held_as = _posture_note(posture, known_rad, elbow_axis_L is not None) if static_paths_m else ""
    subject = zero_posture(build_linkage(anthropometry))
    rows: list[tuple[object, ...]] = []
    warnings: list[str] = []
    for name, ref in REFERENCE.items():
        i, r = LANDMARKS.index(name), LANDMARKS.index(ref)
        vec, tvec = subject[i] - subject[r], template[i] - template[r]
        departure = float(np.linalg.norm(vec - tvec))
        warning = ""
        if not np.isfinite(spread[i]) and source != "template":
            warning = "not tracked (no sensor on its segment): the template's"
        elif departure > TEMPLATE_WARNING_M:
            warning = (f"{name} is {departure * 100:.1f} cm from where the stature template puts "
                       f"it relative to {ref}")  # fmt: skip
            warnings.append(f"subject {subject_id}: {warning}")
        posture_warning = _not_zero_posture(name, vec, tvec) if (
            posture == "zero" and source == "static") else ""  # fmt: skip
        if posture_warning:
            warnings.append(f"subject {subject_id}: {posture_warning}")
            warning = f"{warning}; {posture_warning}" if warning else posture_warning
        if spread[i] > STILL_WARNING_M:
            still = (f"{name} wandered {spread[i] * 1000:.0f} mm (median) during the static "
                     "trial: the subject did not hold still")  # fmt: skip
            warnings.append(f"subject {subject_id}: {still}")
            warning = f"{warning}; {still}" if warning else still
        rows.append((subject_id, name, ref, source, *np.round(vec * 1000, 2),
                     *np.round(tvec * 1000, 2), round(departure * 1000, 2),
                     round(float(spread[i]) * 1000, 2), warning, held_as))  # fmt: skip
    return Calibration(anthropometry, source, rows, warnings)


def _not_zero_posture(name: str, vec: FloatArray, template_vec: FloatArray) -> str:
    """Why a static trial taken as the zero posture may not hold it, or "".

    ``vec``, ``template_vec`` (3,) [m]: the torso's (T1 from HPT) or the upper arm's (EJC from
    GH) vector there and in the template's zero posture. A subject's own geometry turns them
    by up to about 8 degrees (10 synthetic departing subjects); one turned past
    :data:`NOT_ZERO_POSTURE_DEG` is likely held otherwise.
    """
    segment = {"T1": "the torso", "EJC": "the upper arm"}.get(name)
    if segment is None:
        return ""
    turned = float(np.degrees(vector_angle_rad(vec, template_vec)))
    if not turned > NOT_ZERO_POSTURE_DEG:
        return ""
    return (f"the static trial holds {segment} {turned:.0f} degrees from the zero posture's "
            f"(upright, arm hanging): if it is held in another posture, say posture = held on "
            "its row of trials.csv, and it is solved as held")  # fmt: skip


def _posture_note(posture: str, known_rad: dict[int, float] | None, axis: bool = False) -> str:
    """calibration.csv's static_posture: what the static trial held, and where its zero is."""
    if posture != "held":
        return "zero"
    known = sorted(known_rad or {})
    if len(known) == len(JOINT_NAMES):
        return "held: every angle declared (the zero is the lab's)"
    solved = "solved segment by segment against the template's directions" + (
        ", the upper arm's axial rotation by the elbow's axis in the reaches" if axis else "")
    if not known:
        return f"held: {solved} (the zero is the template's)"
    names = ", ".join(JOINT_NAMES[j] for j in known)
    return f"held: {names} declared, the others {solved} (their zero is the template's)"
