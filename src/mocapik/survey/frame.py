"""The lab-to-L rotation ([transmitter].rotation) from the markers: up, then forward.

L has x forward, y left, z up. Rows of the rotation are L's axes in the lab frame, so that
``p_L = R @ p_lab``. Pure functions on marker positions [m] in the lab frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.heading import heading_rad
from mocapik.ingest.markers import PELVIS_MARKERS as PELVIS
from mocapik.ingest.markers import pelvis_forward
from mocapik.ingest.reach_heading import horizontal_axis
from mocapik.survey.pivot import Pivot

FloatArray = NDArray[np.float64]
AXES = ("x", "y", "z")
HIGH = ("C7", "LFHD", "RFHD", "LBHD", "RBHD", "T1", "CLAV")
HEAD_WORDS = ("HEAD", "FHD", "BHD", "HAT")
# The thorax's midline markers (ISB's IJ, PX, C7, T8; Plug-in Gait's CLAV, STRN, C7, T10): the
# sternum's ahead of the spine's, the upper ones above the lower.
CHEST = ("CLAV", "STRN", "IJ", "PX", "XIPH", "SJN")
SPINE = ("C7", "T10", "T8", "T2")
UPPER_TRUNK = ("C7", "IJ", "CLAV", "SJN", "T2")
LOWER_TRUNK = ("T10", "T8", "PX", "XIPH", "STRN")
TURNING_DEG = 20.0  # a pelvis whose heading ranges wider turns: follow it


@dataclass(frozen=True)
class LabFrame:
    """The rotation (3, 3) and how each of its axes was found."""

    rotation: FloatArray
    up_how: str
    forward_how: str
    pelvis_turns_deg: float = 0.0  # how far the pelvis turned, if more than TURNING_DEG
    hip_pivot: Pivot | None = None  # the torso cluster's pivot, in the lab frame


def _signed_axis(v: FloatArray) -> tuple[FloatArray, str]:
    """The lab axis (+-x, y or z) nearest the direction ``v``."""
    k = int(np.argmax(np.abs(v)))
    axis = np.zeros(3)
    axis[k] = np.sign(v[k]) or 1.0
    return axis, f"{'+' if axis[k] > 0 else '-'}{AXES[k]}"


def up_axis(labels: tuple[str, ...], rest: FloatArray,
            default_up: str) -> tuple[FloatArray, str]:  # fmt: skip
    """Up in the lab frame, and how: from markers at rest ``rest`` (T, M, 3).

    From the pelvis markers to the highest body markers (C7, the head's, CLAV); else from all
    markers' centroid to those whose labels name the head; else from the lower trunk's markers
    to the upper's (T8 to C7, PX to IJ); each snapped to the nearest lab axis. Without these,
    ``default_up`` (the format's convention), marked CHECK (:data:`ASSUMED_UP`):
    :func:`up_from_pivot` may then tell.
    """
    index = {n: i for i, n in enumerate(labels)}
    pelvis, high = _present(index, PELVIS), _present(index, HIGH)
    upper, lower = _present(index, UPPER_TRUNK), _present(index, LOWER_TRUNK)
    head = [i for n, i in index.items() if any(w in n.upper() for w in HEAD_WORDS)]
    if len(pelvis) == 4 and high:
        up, name = _signed_axis(_from_to(rest, pelvis, high))
        return up, f"{name}: the lab axis nearest the pelvis-to-{labels[high[0]]} direction"
    if head and len(head) < len(labels):
        up, name = _signed_axis(_from_to(rest, list(range(len(labels))), head))
        return up, (f"{name}: the lab axis nearest the direction from all markers' centroid to "
                    f"the head's ({', '.join(labels[i] for i in head[:4])})")  # fmt: skip
    if upper and lower:
        up, name = _signed_axis(_from_to(rest, lower, upper))
        return up, (f"{name}: the lab axis nearest the direction from the lower trunk's markers "
                    f"({', '.join(labels[i] for i in lower)}) to the upper's "
                    f"({', '.join(labels[i] for i in upper)})")  # fmt: skip
    k = AXES.index(default_up)
    return np.eye(3)[k], (f"+{default_up}: {ASSUMED_UP}, the format's convention (no pelvis, "
                          "C7, trunk or head markers show it): CHECK")  # fmt: skip


def _present(index: dict[str, int], names: tuple[str, ...]) -> list[int]:
    """The columns of those of ``names`` that ``index`` has."""
    return [index[m] for m in names if m in index]


def _from_to(rest: FloatArray, start: list[int], end: list[int]) -> FloatArray:
    """From the ``start`` markers' centroid to the ``end`` ones', median over ``rest``."""
    return np.asarray(np.nanmedian(np.nanmean(rest[:, end], axis=1)
                                   - np.nanmean(rest[:, start], axis=1), axis=0))  # fmt: skip


ASSUMED_UP = "assumed"  # in how the up axis was found, where nothing showed it


def up_from_pivot(torso_rest_m: FloatArray, pivot: Pivot) -> tuple[FloatArray, str]:
    """Up as the lab axis nearest the direction from the torso's pivot to its cluster.

    ``torso_rest_m`` (T, K, 3): the torso cluster at rest; ``pivot``: the point it turns about
    in the reaches (the hip, :mod:`mocapik.survey.pivot`). A trunk's cluster sits on the chest
    or the back, above the hip it turns about, seated or standing: no label is needed.
    """
    body = np.nanmedian(np.nanmean(torso_rest_m, axis=1), axis=0) - pivot.point_m
    up, name = _signed_axis(body)
    return up, (f"{name}: the lab axis nearest the direction from the point the torso cluster "
                f"turns about (the hip) to the cluster, {100 * np.linalg.norm(body):.0f} cm")


def forward_axis(labels: tuple[str, ...], rest: FloatArray, up: FloatArray,
                 torso: tuple[str, ...], hands: tuple[str, ...],
                 reach_starts: FloatArray | None = None) -> tuple[FloatArray, str]:  # fmt: skip
    """Forward (horizontal, unit) in the lab frame, and how (not its heading: heading_words).

    The pelvis's heading (its PSIS midpoint to its ASIS midpoint) at rest; else where the head
    faces (:func:`head_forward`); else the sternum's markers ahead of the spine's; else the
    horizontal direction from the ``torso`` markers' centroid to the first of ``hands`` seen at
    the reaches' starts (``reach_starts``, (T, M, 3): a seated reach starts with the hand
    resting in front of the trunk; a static trial may hang the arm at the side), marked CHECK;
    else the first lab axis across ``up``, marked CHECK.
    """
    index = {n: i for i, n in enumerate(labels)}
    forward, how = None, ""
    if all(m in index for m in PELVIS):
        forward = np.nanmedian(pelvis_forward(rest[:, [index[m] for m in PELVIS]]), axis=0)
        how = "the pelvis's heading (PSIS to ASIS midpoints) at rest"
    elif (faces := head_forward(index, rest, up)) is not None:
        forward, how = faces
    elif (chest := _chest_ahead(index, rest)) is not None:
        forward, how = chest
    elif (ahead := _hand_ahead(index, rest if reach_starts is None else reach_starts, torso,
                               hands)) is not None:  # fmt: skip
        forward, how = ahead
    first = horizontal_axis(up)
    if forward is not None:
        forward = forward - (forward @ up) * up
    if forward is None or not np.isfinite(forward).all() or np.linalg.norm(forward) < 1e-6:
        forward, how = first, "assumed (nothing shows the heading): CHECK"
    return forward / np.linalg.norm(forward), how


def heading_words(forward: FloatArray, up: FloatArray) -> str:
    """``forward``'s heading (unit, horizontal) from the first lab axis across ``up``, in words."""
    first = horizontal_axis(up)
    heading = float(np.degrees(np.arctan2(forward @ np.cross(up, first), forward @ first)))
    return f"{heading:.1f} degrees from +{AXES[int(np.argmax(first))]}"


def mean_rotation(rotations: list[FloatArray]) -> FloatArray:
    """The rotation (3, 3) nearest, in the Frobenius norm, the mean of ``rotations``.

    For rotations sharing one up axis (each subject's L, up snapped to a lab axis) that is the
    rotation whose forward is the subjects' headings' circular mean.
    """
    u, _, vt = np.linalg.svd(np.sum(rotations, axis=0))
    return np.asarray(u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt)


def _chest_ahead(index: dict[str, int], rest: FloatArray) -> tuple[FloatArray, str] | None:
    """From the spine's markers to the sternum's (:data:`CHEST`, :data:`SPINE`) at rest."""
    front, back = _present(index, CHEST), _present(index, SPINE)
    if not front or not back:
        return None
    names = {i: n for n, i in index.items()}
    return _from_to(rest, back, front), (
        f"the sternum's markers ({', '.join(names[i] for i in front)}) ahead of the spine's "
        f"({', '.join(names[i] for i in back)}) at rest")


def _hand_ahead(index: dict[str, int], starts: FloatArray, torso: tuple[str, ...],
                hands: tuple[str, ...]) -> tuple[FloatArray, str] | None:  # fmt: skip
    """From the torso's centroid to the first of ``hands`` seen in ``starts``; None if none is."""
    hand = next((m for m in hands if m in index
                 and np.isfinite(starts[:, index[m]]).all(axis=-1).any()), None)  # fmt: skip
    if hand is None or not torso or not all(m in index for m in torso):
        return None
    trunk = np.nanmean(starts[:, [index[m] for m in torso]], axis=1)
    return np.nanmedian(starts[:, index[hand]] - trunk, axis=0), (
        f"from the torso's markers to {hand} at the reaches' starts (the hand rests in front of "
        "the trunk; CHECK: a right hand on the thigh sits 10-20 degrees to the right of ahead)")


# (front, back) or, "across", (left, right): the head faces ahead of the back, or square to
# the left-right line (the ear canals' line is 15 cm long and nearly symmetric; the eye sits
# only 8 cm ahead of them and a cm or two to one side in real heads). A head band's four
# markers give both: their mean direction.
HEAD_PAIRS = ((("LFHD", "RFHD"), ("LBHD", "RBHD"), "ahead and across", "the head's front "
               "markers (LFHD, RFHD) ahead of its back ones, and square to its left ones' "
               "line to its right ones'"),
              (("TRL",), ("TRR",), "across", "square to the line from the right ear canal to the "
               "left (TRR to TRL)"),
              (("EYE",), ("HNJ",), "ahead",
               "the eye ahead of the head-neck joint (HNJ)"))  # fmt: skip


def head_forward(index: dict[str, int], rest: FloatArray,
                 up: FloatArray) -> tuple[FloatArray, str] | None:  # fmt: skip
    """Where the head faces at rest, from the first pair of :data:`HEAD_PAIRS` it has.

    For an "across" pair forward is left x ``up`` (the lab's up, unit).
    """
    for first, second, how, words in HEAD_PAIRS:
        if not all(m in index for m in first + second):
            continue
        line = (np.nanmean(rest[:, [index[m] for m in first]], axis=1)
                - np.nanmean(rest[:, [index[m] for m in second]], axis=1))  # fmt: skip
        if how == "across":
            line = np.cross(line, up)
        if how == "ahead and across":  # left (LFHD, LBHD) to right (RFHD, RBHD), crossed
            pairs: tuple[str, ...] = first + second  # LFHD, RFHD, LBHD, RBHD
            left = rest[:, [index[pairs[0]], index[pairs[2]]]]
            right = rest[:, [index[pairs[1]], index[pairs[3]]]]
            across = np.cross(np.nanmean(left - right, axis=1), up)
            line = _unit_rows(line) + _unit_rows(across)
        return np.nanmedian(line, axis=0), f"where the head faces at rest: {words}"
    return None


def _unit_rows(v: FloatArray) -> FloatArray:
    """Each row of ``v`` (T, 3) made unit (a zero row left zero, NaN left NaN)."""
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    return np.asarray(v / np.where(norm > 0.0, norm, 1.0))


def lab_frame(up: tuple[FloatArray, str], forward: tuple[FloatArray, str],
              turns_deg: float = 0.0) -> LabFrame:  # fmt: skip
    """The rotation whose rows are forward, left and up."""
    left = np.cross(up[0], forward[0])
    return LabFrame(np.stack([forward[0], left, up[0]]), up[1], forward[1],
                    turns_deg if turns_deg > TURNING_DEG else 0.0)  # fmt: skip


def heading_range_deg(labels: tuple[str, ...], xyz: FloatArray, up: FloatArray) -> float:
    """How far [deg] the pelvis's heading ranges over ``xyz`` (T, M, 3); NaN without a pelvis."""
    index = {n: i for i, n in enumerate(labels)}
    if not all(m in index for m in PELVIS):
        return float("nan")
    angle = heading_rad(pelvis_forward(xyz[:, [index[m] for m in PELVIS]]), up)
    angle = angle[np.isfinite(angle)]
    return float(np.degrees(angle.max() - angle.min())) if len(angle) else float("nan")
