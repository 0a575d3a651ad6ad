"""A static trial held in any still posture: the posture solved, the geometry turned back to zero.

Labs hold the static trial in the zero posture where they can (upright, arm hanging, looking
ahead); where the task or the subject does not allow it (seated in a wheelchair, elbow bent)
trials.csv says ``posture = held`` on the static row, and may give any of the held angles it
knows as ``<joint name>_deg`` columns (``elbow_flexion_deg = 75``).

As OpenSim's MarkerPlacer does, the held posture is solved first, by least squares of the
subject's landmarks against a linkage of the template's directions and the subject's measured
lengths, with every declared angle fixed at its value: the joints a seated posture varies
(:data:`SEGMENT_GROUPS`), the others held at zero unless declared. The angles' zero is then the
template's (a vector's direction in its segment and a constant offset of the angles that turn
it cannot be told apart from one posture, :mod:`mocapik.ingest.calibration`), except where
angles are declared: all 14 declared make it the lab's own. Each landmark's vector from the
joint centre it hangs from is then turned back from its segment's frame at the held posture to
the zero posture (where every joint frame is parallel to ``L``): the subject's own geometry,
whatever posture was held. The birds stay where they were held; the reconstruction places
them from the held posture (``Anthropometry.static_q_rad``).

Pure functions on arrays.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.joints import JOINT_NAMES, LANDMARKS
from mocapik.linkage import (
    LANDMARK_PARENT,
    Linkage,
    ancestors,
    joint_frames,
    landmark_frames_from_joints,
    turns_from_mean,
    vector_angle_rad,
)

FloatArray = NDArray[np.float64]

# The landmark each landmark's vector is measured from: the joint centre it hangs from, fixed
# in the same joint frame as it (LANDMARK_PARENT).
HANGS_FROM = {"T1": "HPT", "SC": "T1", "GH": "SC", "EJC": "GH", "WJC": "EJC", "FT": "WJC",
              "HNJ": "T1", "EYE": "HNJ", "TRL": "HNJ", "TRR": "HNJ"}  # fmt: skip
PRIOR_WEIGHT = 1e-3  # pulls the angles no landmark decides (the neck-head split) toward zero
ELBOW, EJC = JOINT_NAMES.index("elbow_flexion"), LANDMARKS.index("EJC")
SHOULDER_FLEXION = JOINT_NAMES.index("shoulder_flexion")
FLEXION_STARTS_DEG = (-90.0, -45.0, 45.0, 90.0)  # the shoulder's other starts (:func:`_starts`)
# The elbow's axis from the reaches (:func:`hinge_axis`) weighs as a landmark this far along it
# [m]: one degree off it costs as much as 17 mm of a landmark.
AXIS_LEVER_M = 1.0
HINGE_MIN_RANGE_DEG = 20.0  # the reaches must flex the elbow this far to show its axis
HINGE_MAX_WOBBLE = 0.25  # the turns off the axis, as a share of those about it (SD ratio)
HINGE_MIN_AGREEMENT = 0.8  # |correlation| of the turns about it with the landmarks' bend


# The joints a still seated posture varies, per segment, solved in turn from the segment's own
# landmarks with its parents' held fixed (so that a segment departing from the template turns
# its own angles, not its parents'). The others (torso lateral bend and axial rotation, the
# clavicle, neck_horizontal, head tilt and axial rotation) are held at zero, as a zero-posture
# static holds every joint: the subject sits square and looks ahead. Solving them too turned
# each subject's departures from the template into angles (the clavicle by 15 degrees, where GH
# sits behind SC) that no constant offset undoes in the reaches: landmark residuals doubled.
SEGMENT_GROUPS: tuple[tuple[tuple[int, ...], tuple[str, ...]], ...] = (
    ((0,), ("T1", "SC")),  # torso_extension
    # shoulder and elbow (axial rotation with it bent); not FT: the hand's angle on the forearm
    # is the subject's own geometry (kept when turned back), and it bent the elbow's solve.
    ((5, 6, 7, 8), ("EJC", "WJC")),
    ((9,), ("HNJ",)),  # neck_vertical
    ((11,), ("EYE", "TRL", "TRR")),  # head_extension
)


def hinge_axis(rot_upper: FloatArray, rot_fore: FloatArray,
               flexion_rad: FloatArray) -> FloatArray | None:  # fmt: skip
    """The elbow's axis (3,) in the upper-arm sensor's frame, from the reaches; or None.

    ``rot_upper``, ``rot_fore`` (N, 3, 3): the upper-arm and forearm (or hand) sensors'
    rotations to ``L`` over the reaches' samples; ``flexion_rad`` (N,): the elbow's bend at
    each, from the landmarks (:func:`landmark_flexion`). A hinge turns the forearm's sensor,
    seen from the upper arm's, about one axis fixed in both: ``R_u^T R_f = Rot(a, theta) A``,
    so each sample's rotation from their mean turns about ``a`` alone (the functional axis of
    the mean helical axis methods, Woltring 1990). The axis is signed so that turning about
    it bends the elbow, as the linkage's elbow axis does: a straight elbow's forearm lies on
    the upper arm's line, and the sign is what tells an upper arm turned half a turn about
    that line apart. None unless the reaches flex the elbow through
    :data:`HINGE_MIN_RANGE_DEG`, the turns keep to one axis (:data:`HINGE_MAX_WOBBLE`) and
    follow the landmarks' bend (correlation :data:`HINGE_MIN_AGREEMENT` either way).
    """
    relative = np.einsum("nji,njk->nik", rot_upper, rot_fore)
    usable = np.all(np.isfinite(relative), axis=(1, 2)) & np.isfinite(flexion_rad)
    if int(usable.sum()) < 10:
        return None
    turns = turns_from_mean(relative[usable])
    centred = turns - turns.mean(axis=0)
    _, sd, vt = np.linalg.svd(centred, full_matrices=False)
    if np.degrees(4.0 * sd[0] / np.sqrt(len(turns) - 1)) < HINGE_MIN_RANGE_DEG or (
            sd[1] > HINGE_MAX_WOBBLE * sd[0]):  # fmt: skip
        return None
    agreement = float(np.corrcoef(centred @ vt[0], flexion_rad[usable])[0, 1])
    if not abs(agreement) >= HINGE_MIN_AGREEMENT:
        return None
    return np.asarray(np.sign(agreement) * vt[0], dtype=np.float64)


def landmark_flexion(paths_m: FloatArray) -> FloatArray:
    """The elbow's bend (T,) [rad] in landmark paths (T, 11, 3), NaN where one is not seen.

    The angle between GH to EJC and EJC to WJC: 0 straight.
    """
    gh, ejc, wjc = (paths_m[:, LANDMARKS.index(n)] for n in ("GH", "EJC", "WJC"))
    return vector_angle_rad(ejc - gh, wjc - ejc)


def solve_held_posture(linkage: Linkage, held_m: FloatArray,
                       known_rad: dict[int, float] | None = None,
                       start_rad: FloatArray | None = None,
                       elbow_axis_L: FloatArray | None = None) -> FloatArray:  # fmt: skip
    """The posture (14,) [rad] at which ``linkage`` places the held landmarks, segment by segment.

    Args:
        linkage: the template's directions with the subject's lengths (or, refining, the
            subject's own geometry).
        held_m: (11, 3) landmarks held in ``L`` [m]; a row of NaN is not measured.
        known_rad: joint index -> its declared angle [rad], held fixed.
        start_rad: (14,) where the search starts (zero by default).
        elbow_axis_L: (3,) the elbow's axis in ``L`` at the held posture, signed as the
            linkage's (turning about it bends the elbow; from the reaches, :func:`hinge_axis`),
            or None. A bent elbow's forearm alone cannot tell the upper arm's axial rotation
            from a carrying angle (the template has none), nor a straight one's from a half
            turn about its line; the signed axis can.
    """
    from scipy.optimize import least_squares  # slow to load; only a held static needs it

    known = dict(known_rad or {})
    q = np.zeros(len(JOINT_NAMES)) if start_rad is None else np.array(start_rad, dtype=float)
    for j, v in known.items():
        q[j] = v
    for joints, names in SEGMENT_GROUPS:
        free = [j for j in joints if j not in known]
        seen = [i for i in map(LANDMARKS.index, names) if np.all(np.isfinite(held_m[i]))]
        if not free or not seen:
            continue

        # The axis turns with the upper arm: it decides the shoulder's angles (a straight arm's
        # axial rotation) whether or not the elbow's own angle is declared.
        axis = None if elbow_axis_L is None or ELBOW not in joints else (
            np.asarray(elbow_axis_L, dtype=np.float64) / np.linalg.norm(elbow_axis_L))

        ref, has_ref = _references(held_m, seen)
        fit = _SegmentFit(linkage, q, free, seen, ref, has_ref, axis,
                          held_m[seen] - np.where(has_ref, held_m[ref], 0.0))  # fmt: skip
        lo, hi = linkage.limits_rad[free, 0], linkage.limits_rad[free, 1]
        fits = [least_squares(fit.residual, np.clip(start, lo, hi), jac=fit.jacobian,
                              bounds=(lo, hi), xtol=1e-12, ftol=1e-12)
                for start in _starts(q, free)]  # fmt: skip
        q[free] = min(fits, key=lambda f: f.cost).x
    return q


class _SegmentFit:
    """One segment group's least squares in its free angles: the residual and its Jacobian.

    The residual: each seen landmark's vector from its reference (or its place, where the
    reference is not measured) against the held one [m], the prior's pull, and the elbow's
    axis turned by the upper arm against ``axis`` (if given). The Jacobian is exact: a
    point's column for joint j is ``a_j x (p - o_j)`` where j carries it, 0 where not (``a_j``
    the joint's axis in ``L``, ``o_j`` its origin); a numerical one took four residuals per
    step, most of a held static's calibration time.
    """

    def __init__(self, linkage: Linkage, q: FloatArray, free: list[int], seen: list[int],
                 ref: list[int], has_ref: NDArray[np.bool_], axis: FloatArray | None,
                 measured: FloatArray) -> None:  # fmt: skip
        self.linkage, self.q, self.free, self.seen, self.ref = linkage, q, free, seen, ref
        self.has_ref, self.axis, self.measured = has_ref, axis, measured
        self._at: tuple[bytes, tuple[FloatArray, ...]] | None = None

    def _frames(self, x: FloatArray) -> tuple[FloatArray, ...]:
        """Joint origins, joint rotations, landmark places and rotations at ``x``.

        The last ones are kept: scipy asks for the Jacobian where it has just asked for the
        residual.
        """
        key = np.asarray(x, dtype=np.float64).tobytes()
        if self._at is None or self._at[0] != key:
            trial = self.q.copy()
            trial[self.free] = x
            joints = joint_frames(self.linkage, trial)
            self._at = key, (*joints, *landmark_frames_from_joints(self.linkage, *joints))
        return self._at[1]

    def residual(self, x: FloatArray) -> FloatArray:
        _, _, pos, rot = self._frames(x)
        model = pos[self.seen] - np.where(self.has_ref, pos[self.ref], 0.0)
        parts = [(model - self.measured).ravel(), PRIOR_WEIGHT * np.asarray(x)]
        if self.axis is not None:  # the elbow's axis: joint 8's, turned by the upper arm (7)
            parts.append(AXIS_LEVER_M * (rot[EJC] @ self.linkage.joint_axis[ELBOW] - self.axis))
        return np.concatenate(parts)

    def jacobian(self, x: FloatArray) -> FloatArray:
        origin, joint_rot, pos, rot = self._frames(x)
        free = self.free
        axes = np.einsum("jab,jb->ja", joint_rot[free], self.linkage.joint_axis[free])  # (F, 3)

        def columns(points: list[int]) -> FloatArray:  # (K, F, 3): d point / d angle
            lever = pos[points][:, None, :] - origin[free][None, :, :]
            return np.cross(axes[None], lever) * CARRIES[np.ix_(points, free)][..., None]

        d = columns(self.seen) - self.has_ref[..., None] * columns(self.ref)
        rows = [np.swapaxes(d, 1, 2).reshape(-1, len(free)), PRIOR_WEIGHT * np.eye(len(free))]
        if self.axis is not None:
            turned = rot[EJC] @ self.linkage.joint_axis[ELBOW]
            rows.append(AXIS_LEVER_M * (np.cross(axes, turned) * CARRIES[EJC, free][:, None]).T)
        return np.concatenate(rows)


# (11, 14): whether joint j's rotation moves landmark i (j is its frame or an ancestor).
CARRIES: NDArray[np.bool_] = np.array([[j in ancestors(parent)
                                         for j in range(len(JOINT_NAMES))]
                                        for parent in LANDMARK_PARENT])  # fmt: skip


def _starts(q: FloatArray, free: list[int]) -> list[FloatArray]:
    """Where a segment's solve starts (its free angles): ``q``, and for the shoulder more.

    The shoulder's also start from flexion at :data:`FLEXION_STARTS_DEG` (clipped to the
    limits by the caller). With the arm held out sideways, flexion turns the upper arm about
    its own line, as axial rotation does (the Euler angles' gimbal lock): an arm a few
    degrees forward of the template's there is reached only with flexion near 90 degrees,
    and a search from zero stops in the valley between. The best fit of the starts is kept.
    """
    starts = [q[free].copy()]
    if SHOULDER_FLEXION in free:
        k = free.index(SHOULDER_FLEXION)
        for f in np.radians(FLEXION_STARTS_DEG):
            x = q[free].copy()
            x[k] = f
            starts.append(x)
    return starts


def _references(held_m: FloatArray, seen: list[int]) -> tuple[list[int], NDArray[np.bool_]]:
    """Each seen landmark's reference (:data:`HANGS_FROM`), and (k, 1) whether it is measured.

    A landmark is fitted as its vector from the joint centre it hangs from where that centre
    is measured, else where it sits. So a parent segment's departure from the template (a GH
    cm from where the template's clavicle puts it) moves no child's angles: fitted where they
    sit, the arm's landmarks followed the template's GH and bent the held elbow.
    """
    ref = [LANDMARKS.index(HANGS_FROM[LANDMARKS[i]]) for i in seen]
    measured = np.all(np.isfinite(held_m[ref]), axis=1)[:, None]
    return ref, measured


def turned_to_zero(linkage: Linkage, held_m: FloatArray, q_held_rad: FloatArray) -> FloatArray:
    """The landmarks (11, 3) [m] at zero of the geometry holding ``held_m`` at ``q_held_rad``.

    Each vector from the joint centre a landmark hangs from (:data:`HANGS_FROM`) is turned
    from its joint frame at the held posture to that frame at zero (parallel to ``L``). The
    frames' rotations depend on the angles and on ``linkage``'s joint axes. HPT stays.
    """
    _, rot = joint_frames(linkage, np.asarray(q_held_rad, dtype=np.float64))
    zero = np.array(held_m, dtype=np.float64)
    for name, ref in HANGS_FROM.items():  # in chain order: each reference is placed first
        i, r = LANDMARKS.index(name), LANDMARKS.index(ref)
        frame = int(LANDMARK_PARENT[i])
        zero[i] = zero[r] + rot[frame].T @ (held_m[i] - held_m[r])
    return zero


def with_reach_neck(zero_m: FloatArray, neck_m: float) -> FloatArray:
    """The landmarks (11, 3) [m] ``zero_m`` with HNJ ``neck_m`` from T1, the head moved with it.

    For a static held in another posture; ``neck_m``: the median T1-HNJ distance over the
    subject's reaches. HNJ is carried by the head, and seldom exactly on the head-neck joint
    (Plug-in Gait's, 9 cm below the head markers, is 2-3 cm off it), so its distance from T1
    changes with the head's angle on the neck, and that angle held seated is not the reaches':
    held 15 degrees down, the neck came out 4-6 mm longer than the reaches' median, and the
    reaches fitted at 2.65 mm median residual against 0.98 with a zero-posture static (every
    angle declared). The direction stays the static's. Only the neck: GH (carried by the upper
    arm, off the shoulder's centre) taken at its reaches' distance from SC too made T-poses
    fit worse (2.64 to 2.85 mm, 1.45 to 1.60); a zero-posture static keeps its own lengths.
    """
    out = np.array(zero_m, dtype=np.float64)
    t1, hnj = LANDMARKS.index("T1"), LANDMARKS.index("HNJ")
    neck = out[hnj] - out[t1]
    if not np.linalg.norm(neck) > 1e-6 or not np.isfinite(neck_m):  # no direction to keep
        return out
    moved = out[t1] + neck * (neck_m / np.linalg.norm(neck)) - out[hnj]
    head = [LANDMARKS.index(n) for n, ref in HANGS_FROM.items() if ref == "HNJ"]
    out[[hnj, *head]] += moved
    return out


def static_declaration(static_rows: pd.DataFrame) -> tuple[str, dict[int, float]]:
    """What a subject's static trial declares: posture and the angles it gives.

    The posture is ``"zero"`` or ``"held"``; the angles joint index -> [rad]; from the first
    static row of trials.csv.
    """
    row = static_rows.iloc[0]
    posture = str(row.get("posture", "") or "").strip() or "zero"
    known: dict[int, float] = {}
    for j, name in enumerate(JOINT_NAMES):
        value = row.get(f"{name}_deg")
        if value is not None and np.isfinite(float(value)):
            known[j] = float(np.radians(float(value)))
    return posture, known


def turned_offsets(rot_held: FloatArray, offsets_L: FloatArray,
                   frames: NDArray[np.int64]) -> FloatArray:  # fmt: skip
    """How far (11, 3) [m] in ``L`` each landmark moves once its offset turns with its segment.

    ``offsets_L`` (11, 3): each landmark's offset from its markers as it was placed at the
    static trial, in ``L``'s axes, and meant in the axes of its segment, which moves with
    joint frame ``frames`` (11,) (:class:`mocapik.ingest.markers.MarkerModel`). Those are the
    segment's axes at the zero posture only; at the held posture the segment is turned by its
    joint frame's rotation, ``rot_held`` (14, 3, 3) (:func:`mocapik.linkage.joint_frames`;
    EJC 3.5 cm medial of the epicondyle marker is 3.5 cm up in a T-pose, not along the arm).
    """
    turn = np.asarray(rot_held)[np.asarray(frames, dtype=np.int64)] - np.eye(3)  # (11, 3, 3)
    return np.asarray(np.einsum("lij,lj->li", turn, offsets_L), dtype=np.float64)


def acromions_at_zero_m(acromions_L: FloatArray, fraction: float, rot_held: FloatArray) -> float:
    """The acromion distance [m] at the zero posture of a static whose RSHO turned with the arm.

    Plug-in Gait's GH sits ``fraction`` of the LSHO-RSHO distance below RSHO, in the axes of the
    upper arm, whose cluster carries RSHO; ``acromions_L`` (3,) [m]: LSHO - RSHO held, in
    ``L``; ``rot_held`` (3, 3): the upper arm's frame there. Held otherwise than at zero, RSHO
    has turned about GH with the arm (abducted 90 degrees, in toward the neck by ``fraction``
    of the distance), so the distance held is not the one the fraction is of: at zero, RSHO is
    back above GH, ``d = |acromions_L + fraction d (R - I) z|``, solved by iteration (it
    contracts by about ``fraction``). A T-pose placed GH 1 cm too high that way.
    """
    lift = (np.asarray(rot_held, dtype=np.float64) - np.eye(3))[:, 2] * fraction
    d = float(np.linalg.norm(acromions_L))
    for _ in range(50):
        d_next = float(np.linalg.norm(acromions_L + d * lift))
        if abs(d_next - d) < 1e-9:
            return d_next
        d = d_next
    return d


def shifted_paths(paths_m: FloatArray, rot_bird_to_L: FloatArray, bird_of: NDArray[np.int64],
                  moved_L: FloatArray, rot_held: FloatArray) -> FloatArray:  # fmt: skip
    """Landmark paths (T, 11, 3) [m] with each landmark moved by ``moved_L`` at the static.

    A landmark is fixed in its bird's frame: ``moved_L`` (11, 3), where it should have been
    placed at the static trial, is turned into that frame by the bird's held rotation
    (``rot_held`` (B, 3, 3), bird to ``L``) and back out by its rotation in each sample
    (``rot_bird_to_L`` (T, B, 3, 3)). ``bird_of`` (11,): each landmark's bird, -1 for none.
    """
    out = np.array(paths_m, dtype=np.float64)
    for i in np.flatnonzero((bird_of >= 0) & np.any(moved_L != 0.0, axis=1)):
        b = int(bird_of[i])
        out[:, i] += rot_bird_to_L[:, b] @ (rot_held[b].T @ moved_L[i])
    return out
