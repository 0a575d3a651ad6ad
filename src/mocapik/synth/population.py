"""Synthetic subjects: anthropometry, start posture, joint weights and alpha.

Statures are drawn per sex from normal distributions close to adult US civilians
(men 175.6 +- 7.1 cm, women 162.5 +- 6.5 cm; ANSUR II-like values), segment proportions vary
by 3 % (SD) around the Drillis & Contini fractions, ages 19-35 years.

With ``geometry="departing"`` each subject's joint centres and head landmarks also depart from
where the stature template puts them, by amounts seen in real subjects (:data:`DEPARTURE_M`:
mean and SD per axis, x forward, y left, z up, each vector relative to the joint centre it
hangs from): GH behind and below SC (the template puts it level), a forward head posture
(HNJ ahead of T1), a trunk that sits slumped or upright (T1 ahead of or behind HPT), an arm
that hangs off vertical and a carrying angle at the elbow, head landmarks several cm from the
template. A subject's zero posture is then its own (as a static trial records it), and its
linkage and truth URDF carry that geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapik.anthropometry import (
    Anthropometry,
    from_stature,
    from_zero_posture,
    straight_elbow,
)
from mocapik.engine.scenarios import seated_start_posture
from mocapik.joints import LANDMARKS, N_JOINTS, joint_index
from mocapik.linkage import Linkage, build_linkage, zero_posture
from mocapik.synth.options import Geometry

FloatArray = NDArray[np.float64]

STATURE_CM = {"m": (175.6, 7.1), "f": (162.5, 6.5)}
PROPORTION_SD = 0.03
# Population log-weights (W_ii = exp): the torso and clavicle are expensive, the shoulder and
# elbow cheap (Zhang, Kuo & Chaffin 1998 found the torso contributing least to seated reaches);
# the neck and head cost about as much as the torso, so that under coordination the gaze
# recruits the torso through the null space (measured: 11 degrees more torso axial rotation at
# low targets 60-90 degrees out than the non-coordinated truth; with neck and head 4x cheaper
# the two truths differed by under 2 degrees).
LOG_WEIGHT_MEAN = np.log(
    np.array([8.0, 10.0, 6.0, 4.0, 5.0, 1.0, 1.5, 2.0, 1.0, 8.0, 6.0, 4.0, 12.0, 4.0])
)
# How the log-weights change with a low target (1 = 50 cm below eye level) and with
# eccentricity (azimuth / 90 degrees): low targets recruit torso flexion, eccentric ones
# torso axial rotation and the neck's turn.
LOG_WEIGHT_LOW = np.zeros(N_JOINTS)
LOG_WEIGHT_LOW[joint_index("torso_extension")] = -0.8
LOG_WEIGHT_LOW[joint_index("neck_vertical")] = -0.3
LOG_WEIGHT_ECC = np.zeros(N_JOINTS)
LOG_WEIGHT_ECC[joint_index("torso_axial_rotation")] = -1.2
LOG_WEIGHT_ECC[joint_index("neck_horizontal")] = -0.4
LOG_WEIGHT_SUBJECT_SD = 0.25
LOG_WEIGHT_TRIAL_SD = 0.10
ALPHA_MEAN, ALPHA_SD = 1.0, 0.1
START_SUBJECT_SD_DEG = 3.0
# Departures from the template [m]: landmark -> (the landmark it is measured from, mean (3,),
# SD (3,)). TRR mirrors TRL and then departs by its own asymmetry.
DEPARTURE_M: dict[str, tuple[str, tuple[float, float, float], tuple[float, float, float]]] = {
    "T1": ("HPT", (0.0, 0.0, 0.0), (0.03, 0.0, 0.0)),
    "SC": ("T1", (0.0, 0.0, 0.0), (0.01, 0.005, 0.01)),
    "GH": ("SC", (-0.03, 0.0, -0.02), (0.02, 0.01, 0.02)),
    "EJC": ("GH", (0.0, 0.0, 0.0), (0.015, 0.015, 0.0)),
    "WJC": ("EJC", (0.0, -0.02, 0.0), (0.015, 0.01, 0.0)),
    "FT": ("WJC", (0.0, 0.0, 0.0), (0.01, 0.01, 0.0)),
    "HNJ": ("T1", (0.025, 0.0, 0.0), (0.015, 0.0, 0.01)),
    "EYE": ("HNJ", (0.0, 0.0, 0.0), (0.015, 0.005, 0.015)),
    "TRL": ("HNJ", (0.0, 0.0, 0.0), (0.015, 0.005, 0.015)),
    "TRR": ("TRL", (0.0, 0.0, 0.0), (0.005, 0.005, 0.005)),
}


def departing_anthropometry(base: Anthropometry, rng: np.random.Generator) -> Anthropometry:
    """``base`` with its joint centres and head landmarks moved by :data:`DEPARTURE_M` draws."""
    template = zero_posture(build_linkage(base))
    x = template.copy()
    for name, (origin, mean, sd) in DEPARTURE_M.items():
        i, o = LANDMARKS.index(name), LANDMARKS.index(origin)
        if name == "TRR":  # the mirror of the departed left tragion about HNJ's sagittal plane
            hnj = x[LANDMARKS.index("HNJ")]
            mirrored = x[o] - hnj
            mirrored[1] = -mirrored[1]
            x[i] = hnj + mirrored + rng.normal(mean, sd)
            continue
        # The vector from its origin departs; everything that hangs from it moves with it.
        x[_distal(name)] += rng.normal(mean, sd)
    # The elbow's zero is anatomical (the arm straight), as the calibration takes it.
    return from_zero_posture(base.stature_m, straight_elbow(x)[0])


def _distal(name: str) -> list[int]:
    """The landmark and every landmark that hangs from it (they move with it)."""
    chain = {"T1": ["T1", "SC", "GH", "EJC", "WJC", "FT", "HNJ", "EYE", "TRL", "TRR"],
             "SC": ["SC", "GH", "EJC", "WJC", "FT"], "GH": ["GH", "EJC", "WJC", "FT"],
             "EJC": ["EJC", "WJC", "FT"], "WJC": ["WJC", "FT"], "FT": ["FT"],
             "HNJ": ["HNJ", "EYE", "TRL", "TRR"], "EYE": ["EYE"], "TRL": ["TRL"]}  # fmt: skip
    return [LANDMARKS.index(n) for n in chain[name]]


@dataclass(frozen=True, eq=False)
class Subject:
    """One synthetic subject and the parameters of its motion."""

    subject_id: str
    sex: str
    age_years: int
    anthropometry: Anthropometry
    linkage: Linkage
    start_q_rad: FloatArray  # (14,)
    log_weight_offset: FloatArray  # (14,), added to the population means
    alpha: float
    variability: float = 1.0  # the weights' and alpha's spread, a multiple of the defaults


def draw_subjects(
    n: int, rng: np.random.Generator, *, coordinated: bool, exact: bool = False,
    geometry: Geometry = "template", variability: float = 1.0,
) -> list[Subject]:  # fmt: skip
    """``n`` subjects, alternating sexes, everything drawn from ``rng``.

    ``exact``: every subject's weights are the population means and alpha is 1 (the random
    draws still happen, so the rest of the dataset is the same as without it).
    ``geometry``: the stature template's, or departing from it (see the module docstring).
    ``variability``: the spread of the weights (between subjects and between trials) and of
    alpha, a multiple of :data:`LOG_WEIGHT_SUBJECT_SD`, :data:`LOG_WEIGHT_TRIAL_SD` and
    :data:`ALPHA_SD`.
    """
    subjects = []
    for i in range(n):
        sex = "f" if i % 2 else "m"
        mean, sd = STATURE_CM[sex]
        stature_m = float(np.clip(rng.normal(mean, sd), mean - 2.5 * sd, mean + 2.5 * sd)) / 100
        base = from_stature(stature_m)

        def scale() -> float:
            return float(np.clip(rng.normal(1.0, PROPORTION_SD), 0.92, 1.08))

        anthro = from_stature(
            stature_m,
            torso_m=base.torso_m * scale(),
            upper_arm_m=base.upper_arm_m * scale(),
            forearm_m=base.forearm_m * scale(),
            hand_m=base.hand_m * scale(),
            neck_m=base.neck_m * scale(),
        )
        if geometry == "departing":
            anthro = departing_anthropometry(anthro, rng)
        start = seated_start_posture() + np.deg2rad(rng.normal(0, START_SUBJECT_SD_DEG, N_JOINTS))
        # The head starts level, looking at the home target straight ahead.
        start[joint_index("neck_vertical")] = -start[joint_index("torso_extension")]
        start[joint_index("head_extension")] = 0.0
        start[[joint_index("neck_horizontal"), joint_index("head_axial_rotation")]] = 0.0
        start[joint_index("head_tilt")] = 0.0
        start[joint_index("torso_axial_rotation")] = 0.0
        start[joint_index("torso_lateral_bend")] = 0.0
        subjects.append(
            Subject(
                subject_id=f"S{i + 1:02d}",
                sex=sex,
                age_years=int(rng.integers(19, 36)),
                anthropometry=anthro,
                linkage=build_linkage(anthro),
                start_q_rad=start,
                log_weight_offset=rng.normal(0.0, LOG_WEIGHT_SUBJECT_SD * variability, N_JOINTS)
                * (not exact),
                alpha=(1.0 if exact else float(rng.normal(ALPHA_MEAN, ALPHA_SD * variability)))
                if coordinated else 0.0,
                variability=variability,
            )
        )
    return subjects


def trial_weights(
    subject: Subject,
    *,
    low: bool,
    eccentricity: float,
    rng: np.random.Generator,
    exact: bool = False,
) -> FloatArray:
    """Joint weights (diagonal of W) of one trial, (14,); ``exact``: the population means."""
    trial_noise = rng.normal(0, LOG_WEIGHT_TRIAL_SD * subject.variability, N_JOINTS)
    if exact:
        return np.asarray(np.exp(LOG_WEIGHT_MEAN), dtype=np.float64)
    log_w = LOG_WEIGHT_MEAN + subject.log_weight_offset + LOG_WEIGHT_LOW * float(low)
    log_w = log_w + LOG_WEIGHT_ECC * eccentricity + trial_noise
    return np.asarray(np.exp(log_w), dtype=np.float64)
