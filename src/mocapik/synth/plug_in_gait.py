"""Plug-in Gait's upper-body markers on a synthetic subject (``mocapik synth --marker-set``).

A lab that records with Vicon's Plug-in Gait labels its markers by the model's names and
places them on bony landmarks; mocapik's ``preset = "plug-in-gait"``
(:data:`mocapik.ingest.markers.PLUG_IN_GAIT`) turns them into clusters and landmarks. Here each
marker is placed on the subject's zero posture where that preset's rules give back the
subject's own landmark, where a rule can:

- C7 at T1 and CLAV at SC; T10 on the back and STRN on the sternum below them; RBAK on the
  right scapula (a marker the preset does not use); LSHO mirrors RSHO about T1's sagittal
  plane. All ride on the torso.
- RSHO above GH by Rab's 17 % of the acromion distance, RELB 3.5 cm lateral of EJC, RUPA
  lateral on the upper arm's middle (off the RSHO-RELB line, as Plug-in Gait asks).
- RWRA and RWRB either side of WJC (radial in front, ulnar behind), RFRM lateral on the
  forearm; RFIN at FT (the hand is rigid on the forearm in the linkage).
- The four head markers 3.5 cm above EYE (the front pair's midpoint), each side's pair 4 cm
  above its tragion, as wide as the tragia. Their centre then lies where it lies: the
  preset's HNJ (9 cm below it) is an estimate, as it is on a real head.
- With ``pelvis``, LASI, RASI, LPSI and RPSI fixed to the seat where Harrington's regression
  (:func:`mocapik.ingest.markers.hip_point`) gives HPT: a pelvis 24 cm wide at the ASIS and
  15 cm deep, tilted back 10 degrees as a seated pelvis is.

Positions are in metres; a bird's markers in its own frame, the pelvis's in ``L``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapik.body import SEGMENT_JOINT
from mocapik.ingest.markers import PLUG_IN_GAIT
from mocapik.joints import LANDMARKS
from mocapik.linkage import Linkage, joint_frames, landmark_frames_from_joints
from mocapik.synth.sensors import BIRDS, Mounting

FloatArray = NDArray[np.float64]
OnBirds = dict[int, tuple[list[str], list[FloatArray]]]  # bird -> its markers' labels, places
FORWARD, LEFT, UP = np.eye(3)
# The preset's own rules, read from it, so that the markers follow it where it changes.
RAB_GH_FRACTION = PLUG_IN_GAIT.landmarks["GH"].below_acromions  # GH below RSHO, per LSHO-RSHO
ELBOW_HALF_WIDTH_M = PLUG_IN_GAIT.landmarks["EJC"].offset_m[1]  # RELB lateral of EJC
EYE_BELOW_FRONT_M = -PLUG_IN_GAIT.landmarks["EYE"].offset_m[2]  # EYE below LFHD-RFHD's middle
TRAGION_BELOW_SIDE_M = -PLUG_IN_GAIT.landmarks["TRL"].offset_m[2]  # below each side's pair
PELVIS_WIDTH_M = 0.24  # ASIS to ASIS
PELVIS_DEPTH_M = 0.15  # the ASIS midpoint to the PSIS midpoint
PSIS_WIDTH_M = 0.09
PELVIS_TILT_DEG = 10.0  # a seated pelvis rolls back


def _unit(v: FloatArray) -> FloatArray:
    return np.asarray(v / np.linalg.norm(v))


def markers_in_l(linkage: Linkage) -> dict[str, tuple[str, FloatArray]]:
    """Each Plug-in Gait marker's segment and position in ``L`` [m] at the zero posture."""
    pos_j, rot_j = joint_frames(linkage, np.zeros(14))
    pos_l, _ = landmark_frames_from_joints(linkage, pos_j, rot_j)
    at = {name: np.asarray(pos_l[k]) for k, name in enumerate(LANDMARKS)}
    torso_m = float(np.linalg.norm(at["T1"] - at["HPT"]))
    mid_y = at["T1"][1]
    half_span = abs(mid_y - at["GH"][1])
    rsho = at["GH"] + 2.0 * RAB_GH_FRACTION * half_span * UP
    lsho = rsho + 2.0 * (mid_y - rsho[1]) * LEFT
    arm = at["EJC"] - at["GH"]
    lateral_arm = _unit(np.cross(_unit(arm), FORWARD))  # -y for an arm hanging down
    fore = _unit(at["WJC"] - at["EJC"])
    radial = _unit(FORWARD - fore * float(fore @ FORWARD))
    lateral_fore = _unit(np.cross(fore, radial))
    half_head = (at["TRL"] - at["TRR"]) / 2.0
    front = at["EYE"] + EYE_BELOW_FRONT_M * UP
    lfhd, rfhd = front + half_head, front - half_head
    out = {
        "C7": ("torso", at["T1"]), "CLAV": ("torso", at["SC"]),
        "T10": ("torso", at["T1"] + torso_m * np.array([-0.03, 0.0, -0.4])),
        "STRN": ("torso", at["SC"] + torso_m * np.array([0.03, 0.0, -0.3])),
        "RBAK": ("torso", at["T1"] + torso_m * np.array([-0.06, -0.15, -0.22])),
        "LSHO": ("torso", lsho),
        "RSHO": ("upper_arm", rsho),
        "RUPA": ("upper_arm", at["GH"] + 0.55 * arm + 0.045 * lateral_arm + 0.02 * FORWARD),
        "RELB": ("upper_arm", at["EJC"] + ELBOW_HALF_WIDTH_M * lateral_arm),
        "RFRM": ("forearm", at["EJC"] + 0.6 * (at["WJC"] - at["EJC"]) + 0.03 * lateral_fore),
        "RWRA": ("forearm", at["WJC"] + 0.025 * radial),
        "RWRB": ("forearm", at["WJC"] - 0.025 * radial),
        "RFIN": ("hand", at["FT"]),
        "LFHD": ("head", lfhd), "RFHD": ("head", rfhd),
        "LBHD": ("head", 2.0 * (at["TRL"] + TRAGION_BELOW_SIDE_M * UP) - lfhd),
        "RBHD": ("head", 2.0 * (at["TRR"] + TRAGION_BELOW_SIDE_M * UP) - rfhd),
    }  # fmt: skip
    return out


def markers_on_birds(linkage: Linkage, mounting: Mounting) -> OnBirds:
    """Per bird, its Plug-in Gait markers' labels and positions in the bird's frame [m]."""
    pos_j, rot_j = joint_frames(linkage, np.zeros(14))
    out: OnBirds = {b: ([], []) for b in BIRDS}
    bird_of = {seg: b for b, seg in BIRDS.items()}
    for label, (segment, p_l) in markers_in_l(linkage).items():
        b = bird_of[segment]
        j = SEGMENT_JOINT[segment]
        rot = rot_j[j] @ mounting.rot_bird_to_segment[b]  # the bird's axes in L at zero
        origin = pos_j[j] + rot_j[j] @ mounting.pos_in_segment_m[b]
        out[b][0].append(label)
        out[b][1].append(np.asarray(rot.T @ (p_l - origin)))
    return out


def pelvis_in_l(hip_point_m: FloatArray) -> FloatArray:
    """LASI, RASI, LPSI, RPSI (4, 3) in ``L`` [m], seated, with HPT (Harrington) at the hip point.

    Inverts :func:`mocapik.ingest.markers.hip_point`: the ASIS midpoint lies 0.24 PD + 9.9 mm
    in front of HPT and 0.30 PW + 10.9 mm above it, in the pelvis's own axes.
    """
    tilt = np.radians(PELVIS_TILT_DEG)
    forward = np.array([np.cos(tilt), 0.0, np.sin(tilt)])  # the ASIS rise as the pelvis rolls
    up = np.cross(-LEFT, forward)
    mid_asis = (np.asarray(hip_point_m) + (0.24 * PELVIS_DEPTH_M + 0.0099) * forward
                + (0.30 * PELVIS_WIDTH_M + 0.0109) * up)  # fmt: skip
    mid_psis = mid_asis - PELVIS_DEPTH_M * forward
    return np.stack([mid_asis + PELVIS_WIDTH_M / 2 * LEFT, mid_asis - PELVIS_WIDTH_M / 2 * LEFT,
                     mid_psis + PSIS_WIDTH_M / 2 * LEFT, mid_psis - PSIS_WIDTH_M / 2 * LEFT])
