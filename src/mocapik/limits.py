"""Joint limits for reconstruction and simulation: named presets or a table of one's own.

``reconstruct.limits`` is ``"seated-reach"`` (the default: the paper's task, a seated subject
reaching with the right hand), ``"anatomical"`` (the full human range of motion) or the path
of a TOML file with one ``joint_name = [min, max]`` line per joint, in degrees (joints left
out keep their seated-reach limits). Limits are in the linkage's joint convention
(data_schema/contract.json: signs as the contract's joint table), as [lower, upper] degrees.

The anatomical ranges, and where each comes from (the linkage's joints do not map one to one
onto clinical motions; where a clinical range spans two of its joints the wider applies):

- torso_extension -120..40: thoracolumbar flexion 80 and extension 25 (AAOS 1965), with the
  hip's 120 of flexion (AAOS; Norkin & White 2016), since the linkage's torso pivots at the
  hip point: a seated trunk leaning far forward.
- torso_lateral_bend -35..35, torso_axial_rotation -45..45: thoracolumbar lateral flexion 35
  and rotation 45 (AAOS 1965).
- clavicle_horizontal -30..30, clavicle_vertical -15..45: sternoclavicular protraction and
  retraction about 30 each, elevation 45, depression 15 (Norkin & White 2016, ch. 3).
- shoulder_flexion -60..180, shoulder_abduction -50..180: glenohumeral flexion 180,
  extension 60, abduction 180 (AAOS 1965), horizontal adduction across the body about 50.
- upperarm_axial_rotation -90..90: internal rotation 70 and external rotation 90 (AAOS).
- elbow_flexion -10..150: flexion 150, hyperextension up to 10 (AAOS 1965).
- neck_vertical -45..45, neck_horizontal -80..80: cervical flexion and extension 45 each and
  rotation 60-80 (AAOS 1965; Norkin & White 2016); head_extension -45..45,
  head_tilt -45..45, head_axial_rotation -80..80: the same cervical ranges, since the
  linkage splits the cervical spine's motion between its neck and head joints.

Sources: American Academy of Orthopaedic Surgeons (1965), Joint Motion: Method of Measuring
and Recording; Norkin, C. C. & White, D. J. (2016), Measurement of Joint Motion: A Guide to
Goniometry, 5th ed.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mocapik.errors import MocapikError
from mocapik.joints import JOINT_NAMES, LIMITS_RAD

FloatArray = NDArray[np.float64]

SEATED_REACH_DEG: FloatArray = np.rad2deg(np.asarray(LIMITS_RAD, dtype=np.float64))
ANATOMICAL_DEG: FloatArray = np.array([
    (-120.0, 40.0), (-35.0, 35.0), (-45.0, 45.0),  # torso
    (-30.0, 30.0), (-15.0, 45.0),  # clavicle
    (-60.0, 180.0), (-50.0, 180.0), (-90.0, 90.0), (-10.0, 150.0),  # shoulder, elbow
    (-45.0, 45.0), (-80.0, 80.0),  # neck
    (-45.0, 45.0), (-45.0, 45.0), (-80.0, 80.0),  # head
])  # fmt: skip
PRESETS = {"seated-reach": SEATED_REACH_DEG, "anatomical": ANATOMICAL_DEG}


class LimitsError(MocapikError):
    """``reconstruct.limits`` names no preset and no readable table of limits."""


def limits_deg(spec: str, base: Path | None = None) -> FloatArray:
    """The (14, 2) [lower, upper] limits in [deg] that ``spec`` names.

    ``spec``: a preset name (:data:`PRESETS`) or a TOML file's path (relative to ``base``,
    the folder of the parameter file that gave it, else the working directory).

    Raises:
        LimitsError: an unknown name, an unreadable file, an unknown joint, or a pair that is
            not two finite numbers with min < max.
    """
    if spec in PRESETS:
        return np.array(PRESETS[spec], dtype=np.float64)
    path = Path(spec) if base is None or Path(spec).is_absolute() else base / spec
    if path.suffix != ".toml":
        raise LimitsError(f"reconstruct.limits = {spec!r}: expected one of "
                          f"{', '.join(PRESETS)}, or the path of a .toml file of "
                          "joint_name = [min, max] in degrees")  # fmt: skip
    try:
        table = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise LimitsError(f"{path}: cannot read the joint limits: {exc}") from None
    out = np.array(SEATED_REACH_DEG, dtype=np.float64)
    for name, pair in table.items():
        if name not in JOINT_NAMES:
            raise LimitsError(f"{path}: unknown joint {name!r}; expected one of "
                              f"{', '.join(JOINT_NAMES)}")  # fmt: skip
        ok = (isinstance(pair, list) and len(pair) == 2
              and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in pair))
        if not ok or not (np.isfinite(pair).all() and pair[0] < pair[1]):
            raise LimitsError(f"{path}: {name} must be [min, max] in degrees with min < max, "
                              f"got {pair!r}")  # fmt: skip
        out[JOINT_NAMES.index(name)] = pair
    return out
