"""The 14 joints and 11 landmarks of the visuo-manual linkage (the data contract, v1).

Joint order is the contract's: ``q[..., i]`` is joint ``JOINT_IDS[i]``. Angles are in [rad].
Signs follow the data contract; the geometric meaning of each sign is tested in ``test_linkage.py``.

Default limits are human ranges of motion, split between the paper's joints. Sources:
American Academy of Orthopaedic Surgeons (1965), *Joint Motion: Method of Measuring and
Recording*; Kapandji (2008), *The Physiology of the Joints*; for the clavicle, Ludewig et al.
(2009), J Bone Joint Surg Am 91(2):378-389 (sternoclavicular elevation about 0-45 degrees,
protraction/retraction about +-30 degrees). The cervical ranges (flexion 50, extension 60,
rotation 80, lateral bend 45 degrees, AAOS) are split between the neck (at T1) and head (at the
head-neck joint) joints, so each alone stays physiological while their sum covers the whole.
"""

from __future__ import annotations

from typing import Final

import numpy as np

JOINT_IDS: Final = (
    "q1", "q2", "q3",
    "qm4", "qm5", "qm6", "qm7", "qm8", "qm9",
    "qv4", "qv5", "qv6", "qv7", "qv8",
)  # fmt: skip
JOINT_NAMES: Final = (
    "torso_extension",
    "torso_lateral_bend",
    "torso_axial_rotation",
    "clavicle_horizontal",
    "clavicle_vertical",
    "shoulder_flexion",
    "shoulder_abduction",
    "upperarm_axial_rotation",
    "elbow_flexion",
    "neck_vertical",
    "neck_horizontal",
    "head_extension",
    "head_tilt",
    "head_axial_rotation",
)
N_JOINTS: Final = 14

SHARED: Final = (0, 1, 2)
MANUAL_ONLY: Final = (3, 4, 5, 6, 7, 8)
VISUAL_ONLY: Final = (9, 10, 11, 12, 13)
MANUAL: Final = SHARED + MANUAL_ONLY  # 9 DOF, end effector FT
VISUAL: Final = SHARED + VISUAL_ONLY  # 8 DOF, end effector: the target's image coordinates

LANDMARKS: Final = ("HPT", "T1", "SC", "GH", "EJC", "WJC", "FT", "HNJ", "EYE", "TRL", "TRR")
N_LANDMARKS: Final = 11

# (lower, upper) in [deg]; converted once below.
_LIMITS_DEG: Final = (
    (-50.0, 30.0),  # torso_extension: seated trunk flexion (-) including the hip, extension (+)
    (-35.0, 35.0),  # torso_lateral_bend
    (-45.0, 45.0),  # torso_axial_rotation
    (-25.0, 30.0),  # clavicle_horizontal: retraction (-), protraction (+)
    (-10.0, 45.0),  # clavicle_vertical: depression (-), elevation (+)
    (-50.0, 180.0),  # shoulder_flexion: extension (-), flexion (+)
    (-40.0, 150.0),  # shoulder_abduction: adduction across the body (-), abduction (+)
    (-90.0, 90.0),  # upperarm_axial_rotation
    (0.0, 150.0),  # elbow_flexion: straight at 0, no hyperextension
    (-35.0, 35.0),  # neck_vertical
    (-60.0, 60.0),  # neck_horizontal
    (-35.0, 35.0),  # head_extension
    (-35.0, 35.0),  # head_tilt
    (-60.0, 60.0),  # head_axial_rotation
)
LIMITS_RAD: Final = np.deg2rad(np.array(_LIMITS_DEG))  # shape (14, 2): lower, upper
LIMITS_RAD.setflags(write=False)


def joint_index(name_or_id: str) -> int:
    """Position in ``q`` of a joint given by its id (``"qm6"``) or name (``"shoulder_flexion"``).

    Raises:
        KeyError: with the list of valid ids and names.
    """
    if name_or_id in JOINT_IDS:
        return JOINT_IDS.index(name_or_id)
    if name_or_id in JOINT_NAMES:
        return JOINT_NAMES.index(name_or_id)
    raise KeyError(
        f"unknown joint {name_or_id!r}; expected one of the ids {', '.join(JOINT_IDS)} "
        f"or the names {', '.join(JOINT_NAMES)}"
    )


def landmark_index(name: str) -> int:
    """Position of a landmark along axis -2 of forward-kinematics output."""
    if name not in LANDMARKS:
        raise KeyError(f"unknown landmark {name!r}; expected one of {', '.join(LANDMARKS)}")
    return LANDMARKS.index(name)
