"""Pinocchio, loading mocapik's URDF, is the oracle for forward kinematics and Jacobians."""

import numpy as np
import pinocchio as pin
import pytest

from mocapik.jacobians import manual_jacobian, visual_task
from mocapik.joints import JOINT_NAMES, LANDMARKS
from mocapik.linkage import Linkage, forward_kinematics
from mocapik.urdf import to_urdf
from mocapik.vision import image_derivative

from .conftest import random_q

N_CONFIGS = 1000  # per stature; 4 statures
# FK and Jacobians are the same products of rotations in both codes: only rounding differs.
POS_TOL_M = 1e-9
JAC_TOL = 1e-9


def _pin_model(linkage: Linkage) -> tuple[pin.Model, pin.Data]:
    model = pin.buildModelFromXML(to_urdf(linkage))
    return model, model.createData()


def _pin_q(model: pin.Model, q: np.ndarray) -> np.ndarray:
    # Map by name, never by position: Pinocchio orders joints its own way.
    out = pin.neutral(model)
    for i, name in enumerate(JOINT_NAMES):
        out[model.idx_qs[model.getJointId(name)]] = q[i]
    return out


def _pin_columns(model: pin.Model) -> list[int]:
    return [model.idx_vs[model.getJointId(name)] for name in JOINT_NAMES]


def test_urdf_has_contract_names(linkage: Linkage) -> None:
    model, _ = _pin_model(linkage)
    assert model.nq == 14
    for name in JOINT_NAMES:
        assert model.existJointName(name)
        jid = model.getJointId(name)
        assert (
            model.lowerPositionLimit[model.idx_qs[jid]]
            == linkage.limits_rad[JOINT_NAMES.index(name), 0]
        )
    for name in LANDMARKS:
        assert model.existFrame(name)


def test_forward_kinematics_matches_pinocchio(linkage: Linkage) -> None:
    model, data = _pin_model(linkage)
    qs = random_q(linkage, N_CONFIGS, seed=1)
    pos, rot = forward_kinematics(linkage, qs)
    frame_ids = [model.getFrameId(name) for name in LANDMARKS]
    worst_pos = worst_rot = 0.0
    for n in range(N_CONFIGS):
        pin.framesForwardKinematics(model, data, _pin_q(model, qs[n]))
        for i, fid in enumerate(frame_ids):
            pose = pin.SE3(data.oMf[fid])
            worst_pos = max(worst_pos, np.abs(pose.translation - pos[n, i]).max())
            worst_rot = max(worst_rot, np.abs(pose.rotation - rot[n, i]).max())
    assert worst_pos < POS_TOL_M
    assert worst_rot < POS_TOL_M


@pytest.mark.parametrize("projection", ["angular", "pinhole"])
def test_jacobians_match_pinocchio(linkage: Linkage, projection: str) -> None:
    model, data = _pin_model(linkage)
    cols = _pin_columns(model)
    ft, eye = model.getFrameId("FT"), model.getFrameId("EYE")
    qs = random_q(linkage, N_CONFIGS, seed=2)
    rng = np.random.default_rng(3)
    pos, _ = forward_kinematics(linkage, qs)
    # A target in front of each configuration's eye, so that Eq. 2 is defined there too.
    gaze = pos[:, LANDMARKS.index("EYE")] - pos[:, LANDMARKS.index("HNJ")]
    targets = pos[:, LANDMARKS.index("EYE")] + 8.0 * gaze + rng.normal(0, 0.1, (N_CONFIGS, 3))
    jm = manual_jacobian(linkage, qs)
    _, jv = visual_task(linkage, qs, targets, k=1.7, projection=projection)  # type: ignore[arg-type]
    worst_m = worst_v = 0.0
    checked_v = 0
    for n in range(N_CONFIGS):
        pq = _pin_q(model, qs[n])
        pin.computeJointJacobians(model, data, pq)
        pin.updateFramePlacements(model, data)
        jm_pin = pin.getFrameJacobian(model, data, ft, pin.LOCAL_WORLD_ALIGNED)[:3, cols]
        worst_m = max(worst_m, np.abs(jm_pin - jm[n]).max())
        # Visual task by the chain rule: p = R^T (t - e); dp = R^T (-v_e - w x (t - e)).
        oMe = pin.SE3(data.oMf[eye])
        j6 = pin.getFrameJacobian(model, data, eye, pin.LOCAL_WORLD_ALIGNED)[:, cols]
        rel = targets[n] - oMe.translation
        p_eye = oMe.rotation.T @ rel
        skew = pin.skew(rel)
        dp_dq = oMe.rotation.T @ (-j6[:3] + skew @ j6[3:])
        d_img = image_derivative(p_eye, k=1.7, projection=projection)  # type: ignore[arg-type]
        if not np.all(np.isfinite(d_img)):
            continue  # Eq. 2 undefined behind the eye plane: mocapik must say nan there too
        checked_v += 1
        worst_v = max(worst_v, np.abs(d_img @ dp_dq - jv[n]).max())
    assert worst_m < JAC_TOL
    assert worst_v < JAC_TOL
    assert checked_v > 0.9 * N_CONFIGS
