"""The zero posture and joint signs of the contract, batching, and finite-difference Jacobians."""

import dataclasses

import numpy as np
import pytest

from mocapik.anthropometry import AnthropometryError, from_stature
from mocapik.jacobians import manual_jacobian, visual_task
from mocapik.joints import JOINT_IDS, JOINT_NAMES, LANDMARKS, joint_index, landmark_index
from mocapik.linkage import Linkage, LinkageError, build_linkage, forward_kinematics, joint_frames

from .conftest import STATURES_M, random_q

SMALL_RAD = 1e-3
FD_STEP_RAD = 1e-6  # central differences: error O(h^2) ~ 1e-12, rounding ~ 1e-16 / h = 1e-10
FD_TOL = 1e-7


def _pos(linkage: Linkage, q: np.ndarray, name: str) -> np.ndarray:
    return forward_kinematics(linkage, q)[0][landmark_index(name)]


def _gaze(linkage: Linkage, q: np.ndarray) -> np.ndarray:
    return forward_kinematics(linkage, q)[1][landmark_index("EYE")][:, 2]


@pytest.mark.parametrize("stature_m", STATURES_M)
def test_zero_posture(stature_m: float) -> None:
    # The template's zero posture; a calibrated subject's is its own (test_calibration.py).
    linkage = build_linkage(stature_m=stature_m)
    pos = dict(zip(LANDMARKS, forward_kinematics(linkage, np.zeros(14))[0], strict=True))
    t1, hpt, gh, ft = pos["T1"], pos["HPT"], pos["GH"], pos["FT"]
    assert np.allclose(t1[:2], hpt[:2]) and t1[2] > hpt[2] + 0.3
    assert ft[2] < gh[2] - 0.5 and np.allclose(ft[:2], gh[:2])
    assert gh[1] < t1[1] - 0.1
    assert np.allclose(pos["EYE"][1], t1[1]) and pos["EYE"][2] > t1[2]
    assert np.allclose(_gaze(linkage, np.zeros(14)), [1.0, 0.0, 0.0])
    assert pos["TRL"][1] > pos["TRR"][1]


# joint, landmark, axis of L along which it must move, sign
POINT_SIGNS = [
    ("torso_extension", "T1", 0, -1),
    ("torso_lateral_bend", "T1", 1, +1),
    ("torso_axial_rotation", "GH", 0, +1),
    ("clavicle_horizontal", "GH", 0, +1),
    ("clavicle_vertical", "GH", 2, +1),
    ("shoulder_flexion", "EJC", 0, +1),
    ("shoulder_abduction", "EJC", 1, -1),
    ("elbow_flexion", "WJC", 0, +1),
    ("head_tilt", "TRL", 2, -1),
]


@pytest.mark.parametrize(("joint", "landmark", "axis", "sign"), POINT_SIGNS)
def test_joint_sign_moves_landmark(
    linkage: Linkage, joint: str, landmark: str, axis: int, sign: int
) -> None:
    q = np.zeros(14)
    q[joint_index(joint)] = SMALL_RAD
    moved = _pos(linkage, q, landmark) - _pos(linkage, np.zeros(14), landmark)
    assert sign * moved[axis] > 0.5 * np.abs(moved).max() > 0


@pytest.mark.parametrize(
    ("joint", "axis", "sign"),
    [
        ("neck_vertical", 2, +1),
        ("head_extension", 2, +1),
        ("neck_horizontal", 1, +1),
        ("head_axial_rotation", 1, +1),
    ],
)
def test_joint_sign_moves_gaze(linkage: Linkage, joint: str, axis: int, sign: int) -> None:
    q = np.zeros(14)
    q[joint_index(joint)] = SMALL_RAD
    assert sign * _gaze(linkage, q)[axis] > 0.5 * SMALL_RAD


@pytest.mark.parametrize("stature_m", STATURES_M)
def test_upperarm_axial_rotation_swings_flexed_forearm(stature_m: float) -> None:
    # About the humerus when the arm hangs vertically at the zero posture (the template); a
    # calibrated arm that hangs off vertical turns about the vertical through GH instead.
    linkage = build_linkage(stature_m=stature_m)
    q = np.zeros(14)
    q[joint_index("elbow_flexion")] = np.pi / 2
    q_rot = q.copy()
    q_rot[joint_index("upperarm_axial_rotation")] = 0.2
    assert np.allclose(_pos(linkage, q, "EJC"), _pos(linkage, q_rot, "EJC"), atol=1e-12)
    swing = _pos(linkage, q_rot, "WJC") - _pos(linkage, q, "WJC")
    assert swing[1] > 0.01  # counter-clockwise seen from above: the forearm swings left


def test_batch_shapes_and_no_loop_semantics(linkage: Linkage) -> None:
    qs = random_q(linkage, 24, seed=5).reshape(2, 3, 4, 14)
    pos, rot = forward_kinematics(linkage, qs)
    assert pos.shape == (2, 3, 4, 11, 3) and rot.shape == (2, 3, 4, 11, 3, 3)
    single_pos, single_rot = forward_kinematics(linkage, qs[1, 2, 3])
    np.testing.assert_array_equal(pos[1, 2, 3], single_pos)
    np.testing.assert_array_equal(rot[1, 2, 3], single_rot)
    jm = manual_jacobian(linkage, qs)
    _, jv = visual_task(linkage, qs, np.array([0.6, -0.3, 0.6]))
    assert jm.shape == (2, 3, 4, 3, 14) and jv.shape == (2, 3, 4, 2, 14)


def test_jacobians_match_finite_differences(linkage: Linkage) -> None:
    qs = random_q(linkage, 20, seed=7)
    target = np.array([0.7, -0.4, 0.5])
    jm = manual_jacobian(linkage, qs)
    _, jv = visual_task(linkage, qs, target)
    ft = landmark_index("FT")
    for j in range(14):
        dq = np.zeros(14)
        dq[j] = FD_STEP_RAD
        fd_m = (
            forward_kinematics(linkage, qs + dq)[0][:, ft]
            - forward_kinematics(linkage, qs - dq)[0][:, ft]
        ) / (2 * FD_STEP_RAD)
        fd_v = (
            visual_task(linkage, qs + dq, target)[0] - visual_task(linkage, qs - dq, target)[0]
        ) / (2 * FD_STEP_RAD)
        np.testing.assert_allclose(jm[..., j], fd_m, atol=FD_TOL)
        np.testing.assert_allclose(jv[..., j], fd_v, atol=FD_TOL)


def test_zero_columns_of_other_subsystem(linkage: Linkage) -> None:
    qs = random_q(linkage, 50, seed=8)
    jm = manual_jacobian(linkage, qs)
    _, jv = visual_task(linkage, qs, np.array([0.7, -0.4, 0.5]))
    assert np.all(jm[..., 9:] == 0.0) and np.abs(jm[..., :9]).max(axis=(0, 1)).min() > 0
    assert np.all(jv[..., 3:9] == 0.0)
    assert np.abs(jv[..., [0, 1, 2, 9, 10, 11, 12, 13]]).max(axis=(0, 1)).min() > 0


def test_segment_lengths_scale_with_stature() -> None:
    short, tall = build_linkage(stature_m=1.5), build_linkage(stature_m=1.8)
    reach = lambda lk: np.linalg.norm(  # noqa: E731
        _pos(lk, np.zeros(14), "FT") - _pos(lk, np.zeros(14), "GH")
    )
    assert reach(tall) / reach(short) == pytest.approx(1.8 / 1.5)


def test_measured_values_override_proportions() -> None:
    a = from_stature(1.75, upper_arm_m=0.40)
    lk = build_linkage(a)
    ejc = _pos(lk, np.zeros(14), "EJC") - _pos(lk, np.zeros(14), "GH")
    assert ejc[2] == pytest.approx(-0.40)


def test_bad_anthropometry_messages() -> None:
    with pytest.raises(
        AnthropometryError, match=r"stature_m must be within \[1.0, 2.5\] m, got 175"
    ):
        from_stature(175.0)
    with pytest.raises(AnthropometryError, match=r"unknown anthropometry field.*femur_m"):
        from_stature(1.75, femur_m=0.4)
    with pytest.raises(AnthropometryError, match="upper_arm_m must be positive"):
        from_stature(1.75, upper_arm_m=-0.1)


def test_bad_q_shape_message(linkage: Linkage) -> None:
    with pytest.raises(LinkageError, match=r"q must have shape \(\.\.\., 14\), got \(3, 13\)"):
        forward_kinematics(linkage, np.zeros((3, 13)))


def test_joint_lookup() -> None:
    assert joint_index("qm6") == joint_index("shoulder_flexion") == 5
    assert len(JOINT_IDS) == len(JOINT_NAMES) == 14
    with pytest.raises(KeyError, match="unknown joint 'wrist'; expected one of the ids q1"):
        joint_index("wrist")


def test_compiled_joint_frames_equal_numpy(linkage) -> None:  # type: ignore[no-untyped-def]
    from mocapik.engine.kernel import joint_frames_nb

    rng = np.random.default_rng(4)
    tilted = rng.normal(0, 1, (14, 3))  # axes in any direction, as a subject's may be
    tilted /= np.linalg.norm(tilted, axis=1, keepdims=True)
    for lk in (linkage, dataclasses.replace(linkage, joint_axis=tilted)):
        q = random_q(lk, 20, seed=3)
        pos_ref, rot_ref = joint_frames(lk, q)
        pos, rot = np.empty((14, 3)), np.empty((14, 3, 3))
        joff = np.ascontiguousarray(lk.joint_offset_m)
        jax = np.ascontiguousarray(lk.joint_axis)
        for k in range(len(q)):
            joint_frames_nb(q[k], joff, jax, pos, rot)
            np.testing.assert_allclose(pos, pos_ref[k], atol=1e-14)
            np.testing.assert_allclose(rot, rot_ref[k], atol=1e-14)


def test_head_in_torso_as_quaternions_is_the_matrices(linkage: Linkage) -> None:
    from scipy.spatial.transform import Rotation

    from mocapik.linkage import (
        head_in_torso,
        head_in_torso_quaternion,
        quaternion_angle_rad,
        rotation_angle_rad,
    )

    rng = np.random.default_rng(12)
    q = rng.uniform(-1.5, 1.5, (300, 14))
    quat = head_in_torso_quaternion(q, linkage.joint_axis)
    np.testing.assert_allclose(np.linalg.norm(quat, axis=-1), 1.0, rtol=0, atol=1e-14)
    as_matrix = Rotation.from_quat(quat[:, [1, 2, 3, 0]]).as_matrix()  # scipy: (x, y, z, w)
    np.testing.assert_allclose(as_matrix, head_in_torso(q, linkage.joint_axis), atol=1e-14)
    other = q + rng.normal(scale=0.2, size=q.shape)
    np.testing.assert_allclose(
        quaternion_angle_rad(quat, head_in_torso_quaternion(other, linkage.joint_axis)),
        rotation_angle_rad(head_in_torso(q, linkage.joint_axis),
                           head_in_torso(other, linkage.joint_axis)), rtol=0, atol=1e-9)
    # A known small turn: the angle to the last digits, where the trace's arccos has half.
    tiny = Rotation.from_rotvec([[3e-9, -4e-9, 0.0]]).as_quat()[:, [3, 0, 1, 2]]
    np.testing.assert_allclose(quaternion_angle_rad(np.array([[1.0, 0, 0, 0]]), tiny), 5e-9,
                               rtol=1e-12)  # fmt: skip
