"""Segment lengths and landmark offsets of a subject, in [m].

Defaults scale with stature by the segment proportions of Drillis & Contini (1966), as
tabulated by Winter (2009), *Biomechanics and Motor Control of Human Movement*, 4th ed.,
Fig. 4.1: upper arm 0.186 H, forearm 0.146 H, hand 0.108 H, biacromial breadth 0.259 H,
shoulder height 0.818 H, hip (greater trochanter) height 0.530 H, chin height 0.870 H, eye
height 0.936 H. Seated, the H-point to T1 distance is taken as shoulder minus hip height. Smaller
offsets (sternoclavicular joint below and in front of T1, eye and tragion from the head-neck
joint) are our estimates from the same figure, stated here so that they can be replaced by
measured values: every field may be overridden (``from_stature(1.75, upper_arm_m=0.33)``).

All vectors are in the segment's frame at the zero posture, which is parallel to the lab frame
``L`` (x forward, y left, z up).

A subject calibrated from a static trial (:mod:`mocapik.ingest.calibration`) carries its own
geometry instead: ``zero_posture_m``, every landmark's position in ``L`` at the zero posture.
The linkage then takes each segment's vectors (directions and lengths) from it, and the length
fields hold the lengths of those vectors.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapik.errors import MocapikError
from mocapik.joints import N_LANDMARKS

# Fractions of stature H. Vectors are (x forward, y left, z up).
TORSO_FRACTION = 0.288  # HPT -> T1 along z: 0.818 H - 0.530 H
SC_FROM_T1_FRACTION = (0.030, -0.012, -0.025)
GH_FROM_SC_FRACTION = (-0.015, -0.092, 0.012)  # |.| = 0.094 H, GH at y = -0.104 H ~ 0.259 H / 2.5
UPPER_ARM_FRACTION = 0.186
FOREARM_FRACTION = 0.146
HAND_FRACTION = 0.108  # wrist joint centre to index fingertip
NECK_FRACTION = 0.065  # T1 -> head-neck joint along z
EYE_FROM_HNJ_FRACTION = (0.050, 0.0, 0.040)  # eye height above HPT 0.393 H
TRAGION_FROM_HNJ_FRACTION = (-0.005, 0.042, 0.028)  # left tragion; the right one mirrors y

MIN_STATURE_M = 1.0
MAX_STATURE_M = 2.5


class AnthropometryError(MocapikError):
    """An anthropometric value is missing, non-finite or outside human range."""


@dataclass(frozen=True)
class Anthropometry:
    """Lengths [m] and offsets [m] that define one subject's linkage.

    Attributes:
        stature_m: standing height.
        torso_m: H-point to T1, vertical at the zero posture.
        sc_from_t1_m: sternoclavicular joint relative to T1, torso frame, shape (3,).
        gh_from_sc_m: glenohumeral centre relative to SC, clavicle frame, shape (3,).
        upper_arm_m: GH to elbow joint centre.
        forearm_m: elbow to wrist joint centre.
        hand_m: wrist joint centre to index fingertip.
        neck_m: T1 to the head-neck joint, vertical at the zero posture.
        eye_from_hnj_m: cyclopean eye relative to HNJ, head frame, shape (3,).
        tragion_from_hnj_m: left tragion relative to HNJ, head frame, shape (3,); the right
            tragion is its mirror image in y.
        zero_posture_m: the 11 landmarks (order :data:`mocapik.joints.LANDMARKS`) in ``L`` at
            the zero posture [m], or None for the template's geometry built from the fields
            above. When given, it defines the linkage (right tragion included).
        birds_zero: each bird's pose in ``L`` at the zero posture, (B, 12) per bird in bird
            number order: origin [m] then the rotation's rows, or None. From a static trial:
            it places each bird on its segment (at the zero posture a segment's frame is
            parallel to ``L``), where the reconstruction would otherwise estimate it.
        static_elbow_rad: the elbow flexion the static trial held [rad] (its other joints are
            at zero by definition; the elbow's zero is the straight arm).
        static_q_rad: the whole posture a static trial held [rad], (14,), where it was not the
            zero posture (:mod:`mocapik.ingest.held_posture`); None: the zero posture, but for
            ``static_elbow_rad``.
    """

    stature_m: float
    torso_m: float
    sc_from_t1_m: tuple[float, float, float]
    gh_from_sc_m: tuple[float, float, float]
    upper_arm_m: float
    forearm_m: float
    hand_m: float
    neck_m: float
    eye_from_hnj_m: tuple[float, float, float]
    tragion_from_hnj_m: tuple[float, float, float]
    zero_posture_m: tuple[tuple[float, float, float], ...] | None = None
    birds_zero: tuple[tuple[float, ...], ...] | None = None
    static_elbow_rad: float = 0.0
    static_q_rad: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.zero_posture_m is not None and np.shape(self.zero_posture_m) != (N_LANDMARKS, 3):
            raise AnthropometryError(f"zero_posture_m must have shape ({N_LANDMARKS}, 3), got "
                                     f"{np.shape(self.zero_posture_m)}")  # fmt: skip
        for field in dataclasses.fields(self):
            if getattr(self, field.name) is None:
                continue
            value = np.asarray(getattr(self, field.name), dtype=float)
            if not np.all(np.isfinite(value)):
                raise AnthropometryError(f"{field.name} must be finite, got {value.tolist()}")
        if not MIN_STATURE_M <= self.stature_m <= MAX_STATURE_M:
            raise AnthropometryError(
                f"stature_m must be within [{MIN_STATURE_M}, {MAX_STATURE_M}] m, got "
                f"{self.stature_m} (a stature in cm or inches passed as metres?)"
            )
        for name in ("torso_m", "upper_arm_m", "forearm_m", "hand_m", "neck_m"):
            length = getattr(self, name)
            if not 0.0 < length < self.stature_m:
                raise AnthropometryError(
                    f"{name} must be positive and shorter than the stature "
                    f"({self.stature_m} m), got {length}"
                )
        if self.gh_from_sc_m[1] >= 0.0:
            raise AnthropometryError(
                "gh_from_sc_m[1] must be negative (the right shoulder lies to the right, -y, "
                f"of the sternoclavicular joint), got {self.gh_from_sc_m[1]}"
            )
        if self.tragion_from_hnj_m[1] <= 0.0:
            raise AnthropometryError(
                "tragion_from_hnj_m[1] must be positive (it is the left tragion), got "
                f"{self.tragion_from_hnj_m[1]}"
            )
        if self.eye_from_hnj_m[0] <= 0.0:
            raise AnthropometryError(
                f"eye_from_hnj_m[0] must be positive (the eye is in front of the head-neck "
                f"joint), got {self.eye_from_hnj_m[0]}"
            )


def _scaled(fraction: tuple[float, float, float], stature_m: float) -> tuple[float, float, float]:
    x, y, z = (float(f * stature_m) for f in fraction)
    return (x, y, z)


def from_stature(stature_m: float, **overrides: Any) -> Anthropometry:
    """Anthropometry scaled from stature [m], with any field replaced by a measured value.

    Args:
        stature_m: standing height in [m].
        **overrides: field names of :class:`Anthropometry` and values in [m].

    Raises:
        AnthropometryError: an unknown field, or a value outside human range.
    """
    values: dict[str, Any] = {
        "stature_m": float(stature_m),
        "torso_m": TORSO_FRACTION * stature_m,
        "sc_from_t1_m": _scaled(SC_FROM_T1_FRACTION, stature_m),
        "gh_from_sc_m": _scaled(GH_FROM_SC_FRACTION, stature_m),
        "upper_arm_m": UPPER_ARM_FRACTION * stature_m,
        "forearm_m": FOREARM_FRACTION * stature_m,
        "hand_m": HAND_FRACTION * stature_m,
        "neck_m": NECK_FRACTION * stature_m,
        "eye_from_hnj_m": _scaled(EYE_FROM_HNJ_FRACTION, stature_m),
        "tragion_from_hnj_m": _scaled(TRAGION_FROM_HNJ_FRACTION, stature_m),
        "zero_posture_m": None,
    }
    unknown = sorted(set(overrides) - set(values))
    if unknown:
        raise AnthropometryError(
            f"unknown anthropometry field(s) {', '.join(unknown)}; expected any of "
            f"{', '.join(values)}"
        )
    for name, value in overrides.items():
        if name == "zero_posture_m":
            values[name] = None if value is None else tuple(
                (float(x), float(y), float(z)) for x, y, z in np.asarray(value, dtype=float))
        else:
            values[name] = tuple(float(v) for v in value) if np.ndim(value) else float(value)
    return Anthropometry(**values)


def from_zero_posture(stature_m: float, landmarks_m: Any) -> Anthropometry:
    """A subject's anthropometry from its landmarks in ``L`` at the zero posture [m], (11, 3).

    The geometry is the landmarks' (``zero_posture_m``); every other field is filled from it
    (lengths are the norms of the vectors between joint centres), so code that reads the
    fields sees the same subject.
    """
    from mocapik.joints import LANDMARKS

    x = np.asarray(landmarks_m, dtype=np.float64)
    if x.shape != (N_LANDMARKS, 3):
        raise AnthropometryError(f"zero-posture landmarks must have shape ({N_LANDMARKS}, 3), "
                                 f"got {x.shape}")  # fmt: skip
    at = {name: x[i] for i, name in enumerate(LANDMARKS)}

    def vec(a: str, b: str) -> tuple[float, float, float]:
        d = at[b] - at[a]
        return (float(d[0]), float(d[1]), float(d[2]))

    def length(a: str, b: str) -> float:
        return float(np.linalg.norm(at[b] - at[a]))

    return Anthropometry(
        stature_m=float(stature_m),
        torso_m=length("HPT", "T1"),
        sc_from_t1_m=vec("T1", "SC"),
        gh_from_sc_m=vec("SC", "GH"),
        upper_arm_m=length("GH", "EJC"),
        forearm_m=length("EJC", "WJC"),
        hand_m=length("WJC", "FT"),
        neck_m=length("T1", "HNJ"),
        eye_from_hnj_m=vec("HNJ", "EYE"),
        tragion_from_hnj_m=vec("HNJ", "TRL"),
        zero_posture_m=tuple((float(a), float(b), float(c)) for a, b, c in x),
    )


def straight_elbow(landmarks_m: Any) -> tuple[NDArray[np.float64], float]:
    """Zero-posture landmarks with the elbow straight, and the elbow flexion they held [rad].

    The elbow's zero is anatomical (GH, EJC and WJC in line, seen along the elbow axis, which
    is ``L``'s y at the zero posture), not whatever a static trial holds: WJC and FT are turned
    about EJC, about that axis, by the held flexion (forward positive), so a static trial held
    with the elbow bent reconstructs at that flexion.

    Args:
        landmarks_m: (11, 3) landmarks in ``L`` [m], order :data:`mocapik.joints.LANDMARKS`.
    """
    from mocapik.joints import LANDMARKS

    x = np.array(landmarks_m, dtype=np.float64)
    gh, ejc, wjc = (x[LANDMARKS.index(n)] for n in ("GH", "EJC", "WJC"))
    up, fore = ejc - gh, wjc - ejc
    # Angles in the x-z plane from straight down (-z), forward (+x) positive.
    flexion = float(np.arctan2(fore[0], -fore[2]) - np.arctan2(up[0], -up[2]))
    c, s = np.cos(flexion), np.sin(flexion)
    back = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # turns forward by -flexion
    for name in ("WJC", "FT"):
        i = LANDMARKS.index(name)
        x[i] = ejc + back @ (x[i] - ejc)
    return x, flexion
