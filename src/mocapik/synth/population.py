"""Synthetic subjects: anthropometry, start posture, joint weights and alpha.

Statures are drawn per sex from normal distributions close to adult US civilians
(men 175.6 +- 7.1 cm, women 162.5 +- 6.5 cm; ANSUR II-like values), segment proportions vary
by 3 % (SD) around the Drillis & Contini fractions, ages 19-35 years.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mocapik.anthropometry import Anthropometry, from_stature
from mocapik.engine.scenarios import seated_start_posture
from mocapik.joints import N_JOINTS, joint_index
from mocapik.linkage import Linkage, build_linkage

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


def draw_subjects(
    n: int, rng: np.random.Generator, *, coordinated: bool, exact: bool = False
) -> list[Subject]:
    """``n`` subjects, alternating sexes, everything drawn from ``rng``.

    ``exact``: every subject's weights are the population means and alpha is 1 (the random
    draws still happen, so the rest of the dataset is the same as without it).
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
                log_weight_offset=rng.normal(0.0, LOG_WEIGHT_SUBJECT_SD, N_JOINTS) * (not exact),
                alpha=(1.0 if exact else float(rng.normal(ALPHA_MEAN, ALPHA_SD)))
                if coordinated else 0.0,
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
    trial_noise = rng.normal(0, LOG_WEIGHT_TRIAL_SD, N_JOINTS)
    if exact:
        return np.asarray(np.exp(LOG_WEIGHT_MEAN), dtype=np.float64)
    log_w = LOG_WEIGHT_MEAN + subject.log_weight_offset + LOG_WEIGHT_LOW * float(low)
    log_w = log_w + LOG_WEIGHT_ECC * eccentricity + trial_noise
    return np.asarray(np.exp(log_w), dtype=np.float64)
