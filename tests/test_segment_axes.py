"""Joint axes that follow the subject's segments (issue 31, item 5).

Each test here failed on the main of 2026-12-24 (080ce35): every subject turned about the
template's axes, so a 20 degree upper-arm axial rotation of a departing subject moved EJC by
several mm.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mocapik.ingest.load import ingest
from mocapik.joints import LANDMARKS, joint_index
from mocapik.linkage import (
    TEMPLATE_AXES,
    Linkage,
    LinkageError,
    build_linkage,
    forward_kinematics,
    segment_axes,
    zero_posture,
)
from mocapik.synth import SynthOptions, generate, write_dataset

from .conftest import departing_linkage

AXIAL = joint_index("upperarm_axial_rotation")
ELBOW = joint_index("elbow_flexion")


def _moved_mm(lk: Linkage, landmark: str, joint: int, angle_deg: float,
              base: np.ndarray | None = None) -> float:  # fmt: skip
    q0 = np.zeros(14) if base is None else base
    q1 = q0.copy()
    q1[joint] += np.radians(angle_deg)
    i = LANDMARKS.index(landmark)
    return float(np.linalg.norm(forward_kinematics(lk, q1)[0][i]
                                - forward_kinematics(lk, q0)[0][i]) * 1000.0)  # fmt: skip


def test_a_departing_subjects_upper_arm_turns_about_its_own_long_axis() -> None:
    lk = departing_linkage()
    # With the template's axes (main before this change) the elbow centre swings.
    assert _moved_mm(dataclasses.replace(lk, joint_axis=TEMPLATE_AXES.copy()), "EJC", AXIAL,
                     20.0) > 1.0  # fmt: skip
    bent = np.zeros(14)
    bent[ELBOW] = np.radians(90.0)
    for base in (None, bent):
        assert _moved_mm(lk, "EJC", AXIAL, 20.0, base) < 1e-9
    # A flexed forearm swings: the wrist moves by about forearm x 2 sin(10 deg).
    forearm_mm = float(np.linalg.norm(lk.landmark_offset_m[LANDMARKS.index("WJC")])) * 1000.0
    assert _moved_mm(lk, "WJC", AXIAL, 20.0, bent) == pytest.approx(
        forearm_mm * 2 * np.sin(np.radians(10.0)), rel=0.1)
    # The trunk turns about HPT-T1: T1 stays put.
    assert _moved_mm(lk, "T1", joint_index("torso_axial_rotation"), 20.0) < 1e-9


def test_the_template_keeps_its_coordinate_axes() -> None:
    for stature in (1.5, 1.75, 1.95):
        lk = build_linkage(stature_m=stature)
        np.testing.assert_array_equal(lk.joint_axis, TEMPLATE_AXES)
        np.testing.assert_array_equal(segment_axes(zero_posture(lk)), TEMPLATE_AXES)


def test_a_segment_of_no_length_has_no_axis() -> None:
    x = zero_posture(build_linkage())
    x[LANDMARKS.index("EJC")] = x[LANDMARKS.index("GH")]
    with pytest.raises(LinkageError, match="upperarm_axial_rotation: EJC and GH coincide"):
        segment_axes(x)
    with pytest.raises(LinkageError, match="unit vectors"):
        dataclasses.replace(build_linkage(), joint_axis=2.0 * TEMPLATE_AXES)


def test_a_static_trial_gives_the_subjects_own_axes(tmp_path: Path) -> None:
    """Calibrated from a static trial with tracker noise: each axis within 1 degree of the
    subject's own, and the calibrated arm's axial rotation leaves EJC where it was."""
    options = SynthOptions(subjects=2, repetitions=1, geometry="departing", static=True, seed=8)
    ds = generate(options)
    write_dataset(ds, tmp_path / "ds")
    res = ingest(tmp_path / "ds")
    for subject in ds.subjects:
        calibrated = build_linkage(res.anthropometry[subject.subject_id])
        true_axes = subject.linkage.joint_axis
        off_deg = np.degrees(np.arccos(np.clip(np.sum(calibrated.joint_axis * true_axes, 1),
                                               -1.0, 1.0)))  # fmt: skip
        template_off = np.degrees(np.arccos(np.clip(np.sum(TEMPLATE_AXES * true_axes, 1),
                                                    -1.0, 1.0)))  # fmt: skip
        assert template_off[AXIAL] > 1.0  # the subject's arm does hang off vertical
        assert off_deg.max() < 1.0, off_deg.round(2)
        assert _moved_mm(calibrated, "EJC", AXIAL, 20.0) < 1e-9
