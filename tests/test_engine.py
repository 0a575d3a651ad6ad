"""Properties of the differential-IK engine (issue 2: properties 1-6, limits, flags)."""

import numpy as np
import pytest

from mocapik.engine.integrate import simulate
from mocapik.engine.kernel import MODEL_COORDINATED, _law
from mocapik.engine.laws import coordinated_law, coordinated_law_eq8, task_law
from mocapik.engine.params import EngineError, EngineParams, Flag, SimulationBatch
from mocapik.engine.pinv import null_space_projector, weighted_pinv
from mocapik.engine.reference import simulate_reference
from mocapik.engine.scenarios import reach_batch
from mocapik.jacobians import task_jacobians
from mocapik.joints import MANUAL, MANUAL_ONLY, VISUAL_ONLY, landmark_index
from mocapik.linkage import Geometry, Linkage, build_linkage, forward_kinematics
from mocapik.trajectories import minimum_jerk

from .conftest import random_q

EXACT_TOL = 1e-10  # identities of linear algebra on well-conditioned 3x3 / 2x2 systems
SAME_MATH_TOL = 1e-12  # the same algorithm in another order of operations
# Out of reach the damped 3x3 systems have condition numbers near 1e8 and speeds are clamped:
# rounding differences between LAPACK's inverse and the kernel's adjugate grow to about 1e-8.
ILL_CONDITIONED_TOL = 1e-6
TRACK_TOL_M = 1e-3  # issue 2, property 4
GAZE_TOL = 1e-3
UNDAMPED = EngineParams(manip_threshold_manual=0.0, manip_threshold_visual=0.0)


def _random_tasks(linkage: Linkage, n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    q = random_q(linkage, n, seed)
    target = np.array([0.6, -0.3, 0.6])
    _, jm, _, jv = task_jacobians(linkage, q, target)
    w_inv = rng.uniform(0.2, 5.0, (n, 14))
    return jm, jv, w_inv, rng.normal(size=(n, 3)), rng.normal(size=(n, 2))


def test_property1_coordinated_tracks_manual_task_exactly(linkage: Linkage) -> None:
    jm, jv, w_inv, pm, pv = _random_tasks(linkage, 500, seed=11)
    full_rank = np.linalg.svd(jm, compute_uv=False)[:, -1] > 1e-3
    assert full_rank.mean() > 0.95
    for alpha in (0.0, 0.5, 1.0, 3.0):
        qdot, _, _ = coordinated_law(jm, jv, w_inv, pm, pv, alpha=alpha)
        residual = np.einsum("nij,nj->ni", jm, qdot) - pm
        assert np.abs(residual[full_rank]).max() < EXACT_TOL
    # the compiled law, one configuration at a time
    qdot_k = np.empty(14)
    for n in np.flatnonzero(full_rank)[:50]:
        _law(MODEL_COORDINATED, jm[n][:, :9].copy(), jv[n][:, [0, 1, 2, 9, 10, 11, 12, 13]].copy(),
             w_inv[n], pm[n], pv[n], 1.0, 0.0, 0.0, 0.0, 0.0, qdot_k)  # fmt: skip
        assert np.abs(jm[n] @ qdot_k - pm[n]).max() < EXACT_TOL
        expected, _, _ = coordinated_law(jm[n], jv[n], w_inv[n], pm[n], pv[n], alpha=1.0)
        np.testing.assert_allclose(qdot_k, expected, atol=SAME_MATH_TOL, rtol=0)


def test_property2_eq8_equals_eq9(linkage: Linkage) -> None:
    jm, jv, w_inv, pm, pv = _random_tasks(linkage, 300, seed=12)
    for weights in (np.ones_like(w_inv), w_inv):
        eq9, _, _ = coordinated_law(jm, jv, weights, pm, pv, alpha=1.0)
        eq8 = coordinated_law_eq8(jm, jv, weights, pm, pv)
        np.testing.assert_allclose(eq9, eq8, atol=EXACT_TOL, rtol=0)


def test_property3_penrose_conditions_in_w_metric(linkage: Linkage) -> None:
    jm, jv, w_inv, _, _ = _random_tasks(linkage, 300, seed=13)
    for jac in (jm, jv):
        x, _ = weighted_pinv(jac, w_inv)
        w = 1.0 / w_inv
        jx = jac @ x
        xj = x @ jac
        np.testing.assert_allclose(jx @ jac, jac, atol=EXACT_TOL)
        np.testing.assert_allclose(xj @ x, x, atol=EXACT_TOL)
        np.testing.assert_allclose(jx, np.swapaxes(jx, -1, -2), atol=EXACT_TOL)
        wxj = w[..., :, None] * xj
        np.testing.assert_allclose(wxj, np.swapaxes(wxj, -1, -2), atol=EXACT_TOL)
        proj = null_space_projector(jac, x)
        np.testing.assert_allclose(jac @ proj, 0.0, atol=EXACT_TOL)
        np.testing.assert_allclose(proj @ proj, proj, atol=EXACT_TOL)


def test_alpha_zero_is_the_manual_law(linkage: Linkage) -> None:
    jm, jv, w_inv, pm, pv = _random_tasks(linkage, 100, seed=14)
    coordinated, _, _ = coordinated_law(jm, jv, w_inv, pm, pv, alpha=0.0)
    manual, _ = task_law(jm, w_inv, pm)
    np.testing.assert_allclose(coordinated, manual, atol=EXACT_TOL, rtol=0)


@pytest.mark.parametrize("model", ["manual", "coordinated"])
def test_property4_minimum_jerk_tracked_under_1mm(model: str) -> None:
    batch, linkages = reach_batch(40, seed=3)
    result = simulate(batch, model)  # type: ignore[arg-type]
    ft = landmark_index("FT")
    for i, lk in enumerate(linkages):
        reached = forward_kinematics(lk, result.q_rad[i])[0][:, ft]
        assert np.linalg.norm(reached - batch.ft_des_m[i], axis=-1).max() < TRACK_TOL_M
    # Between samples too, except where a joint hit its limit: the clip there costs a
    # transient sub-step error that the feedback removes before the next sample.
    free = (result.flags & Flag.AT_LIMIT) == 0
    assert free.sum() >= 20
    assert result.max_error_m[free].max() < TRACK_TOL_M
    assert not np.any(result.flags & Flag.failures())


@pytest.mark.parametrize("model", ["visual", "coordinated"])
def test_property4_gaze_converges(model: str) -> None:
    batch, linkages = reach_batch(40, seed=4)
    result = simulate(batch, model)  # type: ignore[arg-type]
    for i, lk in enumerate(linkages):
        _, _, image, _ = task_jacobians(lk, result.q_rad[i, -1], batch.target_m[i])
        assert np.linalg.norm(image) < GAZE_TOL
    assert result.max_error_image.max() < 0.01


def test_subsystem_laws_move_only_their_joints() -> None:
    batch, _ = reach_batch(10, seed=5)
    manual = simulate(batch, "manual").q_rad
    visual = simulate(batch, "visual").q_rad
    assert np.all(manual[:, :, list(VISUAL_ONLY)] == batch.q0_rad[:, None, list(VISUAL_ONLY)])
    assert np.all(visual[:, :, list(MANUAL_ONLY)] == batch.q0_rad[:, None, list(MANUAL_ONLY)])
    assert np.ptp(manual[:, :, list(MANUAL)], axis=1).min() > 0
    assert np.ptp(visual[:, :, 9:], axis=1).max() > 0.05


def _out_of_reach(batch: SimulationBatch, distance_m: float) -> SimulationBatch:
    far = batch.target_m * np.array([1.0, 1.0, 0.0]) + np.array([distance_m, 0.0, 0.6])
    ft0 = batch.ft_des_m[:, 0]
    tau = np.linspace(0, 1, batch.ft_des_m.shape[1])[None, :, None]
    return SimulationBatch(
        **{
            **batch.__dict__,
            "ft_des_m": ft0[:, None] + tau * (far - ft0)[:, None],
            "target_m": far,
        }
    )


@pytest.mark.parametrize("model", ["manual", "coordinated"])
def test_property5_singularity_is_bounded_and_flagged(model: str) -> None:
    batch, _ = reach_batch(8, seed=6)
    far = _out_of_reach(batch, distance_m=2.5)
    params = EngineParams()
    result = simulate(far, model, params)  # type: ignore[arg-type]
    assert np.all(np.isfinite(result.q_rad))
    speed = np.abs(np.diff(result.q_rad, axis=1)).max() / far.dt_s[0]
    assert speed <= params.max_joint_speed_rad_s * (1 + 1e-9)
    assert np.all(result.flags & Flag.TASK_ERROR)
    assert np.all(result.flags & (Flag.DAMPED | Flag.AT_LIMIT))
    lo, hi = far.limits_rad[:, None, :, 0], far.limits_rad[:, None, :, 1]
    assert np.all((result.q_rad >= lo) & (result.q_rad <= hi))
    ref = simulate_reference(far, model, params)  # type: ignore[arg-type]
    np.testing.assert_allclose(result.q_rad, ref.q_rad, atol=ILL_CONDITIONED_TOL, rtol=0)
    np.testing.assert_array_equal(result.flags, ref.flags)


def test_pinhole_behind_the_eye_is_flagged_not_crashed() -> None:
    batch, _ = reach_batch(4, seed=7)
    behind = SimulationBatch(**{**batch.__dict__, "target_m": np.tile([0.0, -0.9, 0.7], (4, 1))})
    result = simulate(behind, "visual", EngineParams(projection="pinhole"))
    assert np.all(result.flags & Flag.NONFINITE)
    assert np.all(np.isfinite(result.q_rad))
    angular = simulate(behind, "visual", EngineParams(projection="angular"))
    assert not np.any(angular.flags & Flag.NONFINITE)


@pytest.mark.parametrize("model", ["manual", "visual", "coordinated"])
def test_property6_batched_equals_per_trial(model: str) -> None:
    batch, _ = reach_batch(12, seed=8)
    # uneven lengths: the batch pads, each trial alone does not
    lengths = np.array([101, 60, 75, 101, 30, 90, 101, 45, 101, 80, 66, 101])
    batch = SimulationBatch(**{**batch.__dict__, "n_samples": lengths})
    batched = simulate(batch, model)  # type: ignore[arg-type]
    ref = simulate_reference(batch, model)  # type: ignore[arg-type]
    np.testing.assert_allclose(batched.q_rad, ref.q_rad, atol=SAME_MATH_TOL, rtol=0)
    np.testing.assert_array_equal(batched.flags, ref.flags)
    for i in range(batch.n_trials):
        one = SimulationBatch(
            **{
                name: (value[i : i + 1, : lengths[i]] if name in ("ft_des_m", "image_des")
                       else value[i : i + 1])
                for name, value in batch.__dict__.items()
            }
        )  # fmt: skip
        alone = simulate(one, model)  # type: ignore[arg-type]
        alone_ref = simulate_reference(one, model)  # type: ignore[arg-type]
        np.testing.assert_allclose(
            alone.q_rad[0], batched.q_rad[i, : lengths[i]], atol=SAME_MATH_TOL, rtol=0
        )
        np.testing.assert_allclose(
            alone_ref.q_rad[0], ref.q_rad[i, : lengths[i]], atol=SAME_MATH_TOL, rtol=0
        )
        assert np.all(batched.q_rad[i, lengths[i] :] == batched.q_rad[i, lengths[i] - 1])
        assert alone.flags[0] == batched.flags[i]


def test_joint_limits_hold_and_others_take_over() -> None:
    batch, _ = reach_batch(10, seed=9)
    limits = batch.limits_rad.copy()
    limits[:, 2, :] = [-0.02, 0.02]  # torso axial rotation nearly locked
    q0 = batch.q0_rad.copy()
    q0[:, 2] = 0.0  # start inside the new limits, and the path from where the hand now is
    geom = Geometry(batch.joint_offset_m, batch.landmark_offset_m,
                    build_linkage().landmark_rot_to_parent, batch.joint_axis)  # fmt: skip
    ft0, _, _, _ = task_jacobians(geom, q0, batch.target_m)
    ft_des = minimum_jerk(ft0, batch.target_m, batch.ft_des_m.shape[1])
    limited = SimulationBatch(
        **{**batch.__dict__, "limits_rad": limits, "q0_rad": q0, "ft_des_m": ft_des}
    )
    result = simulate(limited, "coordinated")
    assert np.all(np.abs(result.q_rad[:, :, 2]) <= 0.02)
    assert np.any(result.flags & Flag.AT_LIMIT)
    assert result.max_error_m.max() < TRACK_TOL_M


def test_engine_input_errors() -> None:
    batch, _ = reach_batch(2, seed=10)
    with pytest.raises(EngineError, match=r"weights must have shape \(2, 14\)"):
        SimulationBatch(**{**batch.__dict__, "weights": np.ones((2, 13))})
    with pytest.raises(EngineError, match="weights must be finite and positive"):
        SimulationBatch(**{**batch.__dict__, "weights": -np.ones((2, 14))})
    with pytest.raises(EngineError, match="unknown model 'hand'"):
        simulate(batch, "hand")  # type: ignore[arg-type]
    with pytest.raises(EngineError, match="substeps must be >= 1"):
        EngineParams(substeps=0)


def test_undamped_engine_still_matches_reference() -> None:
    batch, _ = reach_batch(6, seed=11)
    result = simulate(batch, "coordinated", UNDAMPED)
    ref = simulate_reference(batch, "coordinated", UNDAMPED)
    np.testing.assert_allclose(result.q_rad, ref.q_rad, atol=SAME_MATH_TOL, rtol=0)


def test_default_linkage_is_used_by_scenarios() -> None:
    assert build_linkage().joint_offset_m.shape == (14, 3)


def test_sequential_law_is_manual_arm_plus_head_tracking() -> None:
    batch, linkages = reach_batch(10, seed=12)
    sequential = simulate(batch, "sequential", UNDAMPED)
    manual = simulate(batch, "manual", UNDAMPED)
    # torso and arm move by the manual law alone ...
    np.testing.assert_allclose(
        sequential.q_rad[:, :, list(MANUAL)], manual.q_rad[:, :, list(MANUAL)], atol=1e-12
    )
    # ... and the neck and head bring the gaze onto the target
    for i, lk in enumerate(linkages):
        _, _, image, _ = task_jacobians(lk, sequential.q_rad[i, -1], batch.target_m[i])
        assert np.linalg.norm(image) < GAZE_TOL
    ref = simulate_reference(batch, "sequential")
    np.testing.assert_allclose(
        simulate(batch, "sequential").q_rad, ref.q_rad, atol=SAME_MATH_TOL, rtol=0
    )
