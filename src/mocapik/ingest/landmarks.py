"""Landmark paths in ``L`` from bird poses, movement onset/offset, and segment lengths.

Pure functions on arrays. A landmark digitised in its bird's frame moves as
``x_L = p_bird + R_bird x_bird``; HPT is the seat's hip point when no bird carries it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.anthropometry import Anthropometry, from_stature
from mocapik.ingest.cleaning import TrialError, TrialPoses
from mocapik.ingest.spec import METRES_PER_UNIT
from mocapik.joints import LANDMARKS
from mocapik.linkage import vector_angle_rad

FloatArray = NDArray[np.float64]
FT = LANDMARKS.index("FT")
T1 = LANDMARKS.index("T1")
GH = LANDMARKS.index("GH")
HPT = LANDMARKS.index("HPT")

# Lengths measured between landmark pairs, and the anthropometry field each one sets. Vectors
# (clavicle, eye, tragion) keep the stature template's direction, scaled to the measured length.
LENGTH_PAIRS: dict[str, tuple[str, str]] = {
    "torso_m": ("HPT", "T1"),
    "upper_arm_m": ("GH", "EJC"),
    "forearm_m": ("EJC", "WJC"),
    "hand_m": ("WJC", "FT"),
    "neck_m": ("T1", "HNJ"),
    "sc_from_t1_m": ("T1", "SC"),
    "gh_from_sc_m": ("SC", "GH"),
    "eye_from_hnj_m": ("HNJ", "EYE"),
    "tragion_from_hnj_m": ("HNJ", "TRL"),
}
FOREARM_RANGE_M = (0.15, 0.45)


def landmark_table_arrays(
    table: pd.DataFrame, birds: tuple[int, ...], hip_point_m: FloatArray,
    tracks: dict[int, str] | None = None,
) -> tuple[NDArray[np.int64], FloatArray]:
    """Per landmark (order :data:`LANDMARKS`): index into the sensors (-1 = seat), offset [m].

    ``table`` is one subject's rows of landmarks.csv (with ``x_m, y_m, z_m``). The sensors are
    ``birds`` and then ``tracks`` (sensor -> landmark, position-only: offset 0 from the
    track's origin), as :attr:`mocapik.ingest.metadata.DatasetSpec.sensors`; a track takes
    precedence over a row of landmarks.csv.
    """
    index = np.full(len(LANDMARKS), -1, dtype=np.int64)
    offset = np.zeros((len(LANDMARKS), 3))
    # Plain arrays, not a .loc lookup per landmark: that was 12 ms a subject, most of the
    # ingest stage's set-up, which runs before the workers start.
    names = [str(n) for n in table["landmark"]]
    if len(set(names)) != len(names):
        raise ValueError("a landmark is given twice in this subject's rows")
    row = {name: k for k, name in enumerate(names)}
    bird = table["bird"].to_numpy(dtype=np.float64, na_value=np.nan)
    xyz = table[["x_m", "y_m", "z_m"]].to_numpy(np.float64)
    for i, name in enumerate(LANDMARKS):
        k = row.get(name)
        if k is None or np.isnan(bird[k]):
            offset[i] = hip_point_m if name == "HPT" else np.nan
            continue
        index[i] = birds.index(int(bird[k]))
        offset[i] = xyz[k]
    for k, sensor in enumerate(sorted(tracks or {})):
        i = LANDMARKS.index((tracks or {})[sensor])
        index[i], offset[i] = len(birds) + k, 0.0
    return index, offset


def landmark_paths(
    poses: TrialPoses, bird_index: NDArray[np.int64], offset_m: FloatArray
) -> FloatArray:
    """Landmark positions in ``L`` [m], (T, 11, 3)."""
    n = len(poses.time_s)
    out = np.empty((n, len(LANDMARKS), 3))
    for i in range(len(LANDMARKS)):
        b = int(bird_index[i])
        if b < 0:
            out[:, i] = offset_m[i]
        else:
            out[:, i] = poses.pos_m[:, b] + poses.rot_bird_to_L[:, b] @ offset_m[i]
    return out


def path_speed(time_s: FloatArray, path_m: FloatArray) -> FloatArray:
    """Speed [m/s] (T,) along a path (T, 3) [m] sampled at ``time_s`` (T,) [s]."""
    return np.asarray(np.linalg.norm(np.gradient(path_m, time_s, axis=0), axis=1))


def implausible_scale(paths_m: FloatArray, length_unit: str | None) -> str | None:
    """Why landmark paths (T, 11, 3) [m] cannot be a person's at their scale, or None.

    The fingertip lies 0.3-1 m from T1 in any seated posture; a recording whose lengths are
    read in the wrong unit puts it 10 or 1000 times nearer or farther, and every later check
    (a reach that never moves, a target missed) would blame something else. ``length_unit``:
    dataset.toml's [units].length where it gives the unit, None where each file does.
    """
    span = float(np.nanmedian(np.linalg.norm(paths_m[:, FT] - paths_m[:, T1], axis=1)))
    if not np.isfinite(span) or SPAN_RANGE_M[0] <= span <= SPAN_RANGE_M[1]:
        return None
    said = (f"the fingertip lies {span * 1000:.3g} mm from T1 (median over the trial; a seated "
            "arm puts it 300-1000 mm away)")
    if length_unit is None:
        return (f"{said}: check the file's own length unit (a C3D's POINT:UNITS, a TRC's "
                "Units); a C3D whose POINT:UNITS is empty is read in dataset.toml's "
                "[markers].point_units, mm unless it says otherwise")  # fmt: skip
    hint = _unit_hint(span, SPAN_RANGE_M, length_unit, "check dataset.toml [units].length")
    return f"{said}: {hint}"


SPAN_RANGE_M = (0.1, 3.0)  # FT from T1: wide, so that only a unit's factor falls outside


def misturned_frame(paths_m: FloatArray) -> str | None:
    """Why landmark paths (T, 11, 3) [m] cannot be in ``L`` (x forward, z up), or None.

    From the trial's median vectors: T1 within 120 degrees of straight above HPT (the synthetic
    reaches lean up to 36; a torso bent far over the table, 75 more, reaches 98), and GH on
    the subject's right (-y; T1 to GH turns up to 61 degrees from it in the synthetic reaches,
    the shoulder being forward of T1 and the torso turning). Only a frame turned further than a
    seated body can be, a transmitter rotation that leaves z down or x backward, is named.
    """
    vectors = (paths_m[:, [T1, GH]] - paths_m[:, [HPT, T1]]).reshape(len(paths_m), 6)
    seen = vectors[np.isfinite(vectors).all(axis=1)]
    if not len(seen):  # no sample sees the four landmarks: nothing to say
        return None
    torso, shoulder = np.median(seen, axis=0).reshape(2, 3)
    tilt = float(np.degrees(vector_angle_rad(torso, np.array([0.0, 0.0, 1.0]))))
    turn = float(np.degrees(np.arctan2(shoulder[0], -shoulder[1])))  # 0: GH due right of T1
    where = (": the recording is not in L (x ahead, y left, z up, the seat's hip point under "
             "the torso); check dataset.toml [transmitter].rotation (p_L = R p_lab), its "
             "translation and [seat].hip_point")  # fmt: skip
    if np.isfinite(tilt) and tilt > MAX_TILT_DEG:
        return (f"T1 lies {tilt:.0f} degrees from straight above HPT (median over "
                f"the trial; a seated torso leans under {MAX_TILT_DEG:.0f}){where}")
    if np.isfinite(turn) and abs(turn) > MAX_TURN_DEG:
        left = ("; or the arm recorded is the left one: mocapik models the right arm, so a "
                "left arm's recording is mirrored first (its y negated, left for right)"
                if abs(turn) > LEFT_ARM_DEG and tilt < UPRIGHT_DEG and _faces_ahead(paths_m)
                else "")  # fmt: skip
        return (f"the right shoulder (GH) lies {abs(turn):.0f} degrees from the "
                f"subject's right, -y in L (median over the trial){where}{left}")
    return None


def _faces_ahead(paths_m: FloatArray) -> bool:
    """The subject faces +x in L: the eye ahead of HNJ, else the fingertip ahead of T1.

    Medians over the trial (no head sensor: the fingertip). A frame turned half round faces -x;
    a left arm's recording in L, +x.
    """
    for a, b in ((LANDMARKS.index("EYE"), LANDMARKS.index("HNJ")), (FT, T1)):
        ahead = paths_m[:, a, 0] - paths_m[:, b, 0]
        if np.isfinite(ahead).any():
            return bool(np.nanmedian(ahead) > 0.0)
    return False


LEFT_ARM_DEG = 150.0  # GH this far round from the right: on the left, as a left arm's is
UPRIGHT_DEG = 45.0  # ... with the torso upright: L is right, the arm the left (not z down)


MAX_TILT_DEG = 120.0
MAX_TURN_DEG = 120.0


def movement_window(
    time_s: FloatArray, fingertip_m: FloatArray, fraction: float, edge_s: float = 0.0
) -> tuple[float, float]:
    """Onset and offset [s] where fingertip speed crosses ``fraction`` of its peak.

    The peak is sought at least ``edge_s`` [s] from either end of the trial (where that
    leaves any sample): a zero-phase low-pass passes through each end's own noisy sample,
    so the filtered path's first and last samples can move faster than a short reach does.
    A recording of a reach and the return home: the reach is the movement away from where the
    fingertip started (the return may be the faster), and it ends where the fingertip turns
    back, at the latest (a return without a pause at the target never slows below
    ``fraction`` of the peak there).

    Raises:
        TrialError: the fingertip does not move (peak speed under 5 cm/s).
    """
    speed = path_speed(time_s, fingertip_m)
    inner = (time_s >= time_s[0] + edge_s) & (time_s <= time_s[-1] - edge_s)
    if not inner.any():
        inner[:] = True
    away = _from_start(time_s, fingertip_m, edge_s)
    outward = np.gradient(away, time_s) > 0.0
    peak = int(np.argmax(np.where(inner, speed, -1.0)))
    if not outward[peak] and (inner & outward)[:peak].any():  # the return home is the faster
        peak = int(np.argmax(np.where(inner & outward & (np.arange(len(speed)) < peak),
                                      speed, -1.0)))  # fmt: skip
    if speed[peak] < 0.05:
        raise TrialError(f"the fingertip never moves faster than {speed[peak] * 100:.1f} cm/s: "
                         "no reach to detect")  # fmt: skip
    slow = speed < fraction * speed[peak]
    before = np.flatnonzero(slow[:peak])
    after = np.flatnonzero(slow[peak:])
    onset = int(before[-1]) if before.size else 0
    offset = peak + int(after[0]) if after.size else len(time_s) - 1
    farthest = peak + int(np.argmax(away[peak:offset + 1]))
    if away[offset] < RETURNED * away[farthest]:  # turned back home within the window
        offset = farthest
    return float(time_s[onset]), float(time_s[offset])


def _from_start(time_s: FloatArray, fingertip_m: FloatArray, edge_s: float = 0.0) -> FloatArray:
    """The fingertip's distance (T,) [m] from where it started.

    The start: its median over the trial's first ``edge_s`` [s], or 0.1 s if longer (one
    noisy first sample is no start).
    """
    start = np.median(fingertip_m[time_s <= time_s[0] + max(edge_s, 0.1)], axis=0)
    return np.asarray(np.linalg.norm(fingertip_m - start, axis=1))


RETURNED = 0.5  # a fingertip this near its start again (of its farthest) has turned back


def other_reaches(time_s: FloatArray, fingertip_m: FloatArray, onset_s: float,
                  offset_s: float) -> list[float]:  # fmt: skip
    """The peak times [s] of reaches outside the movement window (onset_s, offset_s).

    ``time_s`` (T,), ``fingertip_m`` (T, 3) [m]. A reach: a movement faster than
    :data:`OTHER_SPEED` of the window's peak, away from where the fingertip started by at
    least :data:`OTHER_TRAVEL` of the window's travel (a return home moves back: not one).
    """
    speed = path_speed(time_s, fingertip_m)
    inside = (time_s >= onset_s) & (time_s <= offset_s)
    if inside.sum() < 2:
        return []
    peak = float(speed[inside].max())
    travel = float(np.linalg.norm(fingertip_m[inside][-1] - fingertip_m[inside][0]))
    away = _from_start(time_s, fingertip_m)
    fast = (speed > OTHER_SPEED * peak) & ~inside
    edges = np.diff(np.concatenate([[0], fast.astype(np.int64), [0]]))
    found = []
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True):
        if away[b] - away[a] > OTHER_TRAVEL * travel:
            found.append(float(time_s[a + int(np.argmax(speed[a:b + 1]))]))
    return found


OTHER_SPEED = 0.3  # another movement this fast (of the reach's peak) may be another reach
OTHER_TRAVEL = 0.4  # ... if it takes the fingertip this much of the reach's travel farther out


def measured_anthropometry(
    stature_m: float, paths_m: list[FloatArray], length_unit: str = "m", *,
    hip_from_seat: bool = False,
) -> Anthropometry:
    """A subject's anthropometry with lengths from the median landmark distances [m].

    Args:
        stature_m: standing height [m] (the template for what is not measured).
        paths_m: landmark paths (T_i, 11, 3) of the subject's trials.
        length_unit: the unit dataset.toml declares (to suggest the right one when wrong).
        hip_from_seat: HPT is the seat's hip point (for :func:`impossible_geometry`).

    Raises:
        TrialError: the forearm length is implausible (most often a wrong length unit), or
            the landmarks cannot be a body (:func:`impossible_geometry`).
    """
    template = from_stature(stature_m)
    stacked = np.concatenate(paths_m, axis=0)
    overrides: dict[str, object] = {}
    for name, (a, b) in LENGTH_PAIRS.items():
        d = np.linalg.norm(stacked[:, LANDMARKS.index(a)] - stacked[:, LANDMARKS.index(b)], axis=1)
        length = float(np.median(d))
        if not np.isfinite(length):  # a landmark not tracked (no head sensor): the template's
            continue
        current = getattr(template, name)
        if np.ndim(current):
            vec = np.asarray(current)
            overrides[name] = tuple(vec * (length / np.linalg.norm(vec)))
        else:
            overrides[name] = length
    forearm = float(overrides["forearm_m"])  # type: ignore[arg-type]
    if not FOREARM_RANGE_M[0] <= forearm <= FOREARM_RANGE_M[1]:
        raise TrialError(f"the elbow-to-wrist distance is {forearm:.3f} m, outside the human "
                         f"{FOREARM_RANGE_M[0]}-{FOREARM_RANGE_M[1]} m: "
                         f"{_forearm_hint(forearm, stacked, length_unit)}")  # fmt: skip
    why = impossible_geometry(stacked, hip_from_seat=hip_from_seat)
    if why is not None:
        raise TrialError(why)
    return from_stature(stature_m, **overrides)


def _forearm_hint(forearm_m: float, paths_m: FloatArray, length_unit: str) -> str:
    """What an implausible forearm (EJC to WJC) points to: the length unit, or those landmarks.

    A wrong unit scales every length alike, so where the lengths that involve neither EJC nor
    WJC (``paths_m`` (T, 11, 3) [m]: the torso, the head's breadth) are a body's, the unit is
    right and one of the two landmarks is misplaced.
    """
    witnesses = []
    for label, (a, b), (low, high) in UNIT_WITNESSES:
        d = np.linalg.norm(paths_m[:, LANDMARKS.index(a)] - paths_m[:, LANDMARKS.index(b)], axis=1)
        length = float(np.median(d))
        if np.isfinite(length):
            witnesses.append((f"{label} ({a} to {b}) is {length:.2f} m", low <= length <= high))
    if witnesses and all(ok for _, ok in witnesses):
        return (f"{' and '.join(w for w, _ in witnesses)}, a body's in [units].length "
                f"{length_unit!r}, so EJC or WJC is misplaced: check where they are digitised "
                "(their birds and coordinates) or placed")  # fmt: skip
    return _unit_hint(forearm_m, FOREARM_RANGE_M, length_unit,
                      "check [units].length in dataset.toml and the raw positions")


def _unit_hint(length_m: float, plausible_m: tuple[float, float], length_unit: str,
               otherwise: str) -> str:  # fmt: skip
    """The units that would make ``length_m`` (read in ``length_unit``) plausible, as a hint.

    ``the positions look like X, not 'unit' as dataset.toml [units].length says``; where no
    other unit does, ``otherwise``.
    """
    declared = METRES_PER_UNIT.get(length_unit, 1.0)
    fits = [u for u, m in METRES_PER_UNIT.items() if u != length_unit
            and plausible_m[0] <= length_m / declared * m <= plausible_m[1]]  # fmt: skip
    if not fits:
        return otherwise
    return (f"the positions look like {' or '.join(fits)}, not {length_unit!r} as dataset.toml "
            "[units].length says")


TORSO_RANGE_M = (0.2, 1.0)  # HPT to T1: seated adults 0.45-0.65 m, children from about 0.3
TRAGION_RANGE_M = (0.06, 0.25)  # the head's breadth at the tragions: adults 0.13-0.16 m
# Lengths no unit mistake leaves a body's (a factor of 2.54 or more off): [m].
UNIT_WITNESSES = (("the torso", ("HPT", "T1"), (0.3, 0.9)),
                  ("the head's breadth", ("TRL", "TRR"), (0.1, 0.2)))  # fmt: skip
MIN_EYE_FROM_EARS_M = 0.03  # the eyes lie 7-10 cm in front of the line through the tragions
MIN_SEGMENT_M = 0.02
LIMB_SEGMENTS = ("upper_arm_m", "forearm_m", "hand_m")


def impossible_geometry(paths_m: FloatArray, *, hip_from_seat: bool = False) -> str | None:
    """Why landmark paths (T, 11, 3) [m] in ``L`` cannot be a seated body, or None.

    Medians over the samples, of what no posture changes: the torso's length (HPT to T1), the
    head's breadth at the tragions, the eye in front of the tragions' line, the left tragion
    on the left (the head frame right-handed, its up axis upward), and each arm segment 2 cm or
    longer. A landmark not tracked (NaN) is not judged. ``hip_from_seat``: HPT is dataset.toml's
    [seat].hip_point (the message names it, not landmarks.csv).
    """
    def at(name: str) -> FloatArray:
        return np.asarray(paths_m[:, LANDMARKS.index(name)])

    def median_norm(v: FloatArray) -> float:
        return float(np.median(np.linalg.norm(v, axis=-1)))

    torso = median_norm(at("T1") - at("HPT"))
    if np.isfinite(torso) and not TORSO_RANGE_M[0] <= torso <= TORSO_RANGE_M[1]:
        where = ("dataset.toml [seat].hip_point is not where this subject sits (or "
                 "[transmitter] is off)" if hip_from_seat else
                 "check HPT and T1 in landmarks.csv")  # fmt: skip
        return (f"HPT lies {torso:.2f} m from T1, outside a torso's {TORSO_RANGE_M[0]}-"
                f"{TORSO_RANGE_M[1]} m: {where}")
    for name in LIMB_SEGMENTS:  # not the offsets a kind may collapse (SC on T1: no clavicle)
        a, b = LENGTH_PAIRS[name]
        length = median_norm(at(b) - at(a))
        if np.isfinite(length) and length < MIN_SEGMENT_M:
            return (f"{a} and {b} lie {length * 100:.1f} cm apart ({name[:-2]}): no body "
                    f"segment is shorter than {MIN_SEGMENT_M * 100:.0f} cm; one of them is "
                    "digitised at the other's place")
    left, right, eye = at("TRL"), at("TRR"), at("EYE")
    if not np.all(np.isfinite(left) & np.isfinite(right) & np.isfinite(eye)):
        return None
    breadth = median_norm(left - right)
    if not TRAGION_RANGE_M[0] <= breadth <= TRAGION_RANGE_M[1]:
        return (f"TRL and TRR lie {breadth * 100:.1f} cm apart, outside a head's "
                f"{TRAGION_RANGE_M[0] * 100:.0f}-{TRAGION_RANGE_M[1] * 100:.0f} cm at the "
                "tragions: one of them is digitised at the other's place, or on another head")
    across = (left - right) / np.linalg.norm(left - right, axis=-1, keepdims=True)
    ahead = eye - 0.5 * (left + right)
    ahead -= np.sum(ahead * across, axis=-1, keepdims=True) * across
    if median_norm(ahead) < MIN_EYE_FROM_EARS_M:
        return (f"EYE lies {median_norm(ahead) * 100:.1f} cm from the line through TRL and "
                f"TRR: the eyes are {MIN_EYE_FROM_EARS_M * 100:.0f} cm or more in front of the "
                "tragions; check EYE, TRL and TRR")
    up = np.cross(ahead, across)[..., 2]
    if float(np.median(up)) < 0.0:
        return _mirrored_head(across, at("GH") - at("T1"))
    return None


def _mirrored_head(across: FloatArray, shoulder: FloatArray) -> str:
    """Which landmark turns a head frame left-handed: the ears swapped, or the eye behind them.

    ``across`` (T, 3): unit, TRR to TRL; ``shoulder`` (T, 3): T1 to the right shoulder's GH,
    which lies on the head's right (TRR's side) in any posture a seated reach takes. Either
    mistake alone points the head's up axis down; the shoulder tells them apart.
    """
    side = np.sum(across * shoulder, axis=-1)
    seen = np.isfinite(side)
    if not np.any(seen):
        return ("the head frame is left-handed (seen from EYE, its up axis points down): left "
                "and right are swapped in TRL, TRR, or EYE lies behind them")
    if float(np.median(side[seen])) > 0.0:
        return ("TRL lies to the right of the head and TRR to its left (TRR is on the side "
                "away from the right shoulder's GH): left and right are swapped in TRL, TRR")
    return ("EYE lies behind the line through TRL and TRR (TRR is on the right shoulder's "
            "side, so the head would face backward): check EYE, digitised at the back of the "
            "head or at another landmark's place")
