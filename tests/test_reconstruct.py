"""Reconstruction: accuracy against the synthetic truth, residuals, and the table (issue 4)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mocapik.ingest.load import ingest
from mocapik.joints import JOINT_NAMES, joint_index
from mocapik.reconstruct.params import ReconstructParams
from mocapik.reconstruct.solve import joint_angle_frame, reconstruct

NECK_TURN = joint_index("neck_horizontal")
HEAD_TURN = joint_index("head_axial_rotation")


def _rms_error_deg(
    root: Path, params: ReconstructParams | None = None
) -> tuple[np.ndarray, np.ndarray, pd.DataFrame]:
    res = ingest(root)
    rec = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds, params)
    frame = joint_angle_frame(res.trials, rec)
    truth = pd.read_parquet(root / "truth" / "joint_angles.parquet")
    errs = []
    for (sid, tid), g in frame.groupby(["subject_id", "trial_id"], sort=False):
        tr = truth[(truth.subject_id == sid) & (truth.trial_id == tid)]
        ref = np.stack([np.interp(g.time_s, tr.time_s, tr[c]) for c in JOINT_NAMES], 1)
        errs.append(g[list(JOINT_NAMES)].to_numpy() - ref)
    e = np.concatenate(errs)
    turn = np.rad2deg(np.sqrt(np.mean((e[:, NECK_TURN] + e[:, HEAD_TURN]) ** 2)))
    return np.rad2deg(np.sqrt(np.mean(e**2, axis=0))), np.asarray(turn), frame


def test_noise_free_reconstruction_recovers_the_truth(tiny_clean: Path) -> None:
    rms, turn, frame = _rms_error_deg(tiny_clean)
    # The redundant direction of the neck-head chain (below) also moves head_extension and
    # head_tilt a little when they are not zero: they are excluded with it.
    observable = [j for j in range(14) if j not in (NECK_TURN, HEAD_TURN, 11, 12)]
    assert rms[observable].max() < 0.1, dict(zip(JOINT_NAMES, rms.round(3), strict=True))
    # neck_horizontal turns about T1's vertical, on which HNJ lies: with head_axial_rotation
    # only their sum is observable (the prior splits it evenly); the sum is recovered.
    assert turn < 0.1
    assert frame["residual_rms_mm"].median() < 0.05
    assert list(frame.columns[:3]) == ["subject_id", "trial_id", "time_s"]
    assert list(frame.columns[3:17]) == list(JOINT_NAMES)
    assert {"residual_rms_mm", "residual_max_mm"} <= set(frame.columns)


def test_noisy_reconstruction_accuracy(tiny_realistic: Path) -> None:
    """Regression guard at the accuracy measured (issue 4's 1.5 degree target is not met yet:
    the 2 mm landmark digitising error biases each subject's segment frames; see the note)."""
    rms, _, frame = _rms_error_deg(tiny_realistic)
    assert rms.max() < 5.0, dict(zip(JOINT_NAMES, rms.round(2), strict=True))
    assert rms[[0, 1, 8]].max() < 1.0  # torso flexion, lateral bend, elbow
    assert frame["residual_rms_mm"].median() < 4.0


def test_orientations_help_upper_arm_rotation(tiny_realistic: Path) -> None:
    """Landmark positions leave upper-arm axial rotation weakly determined when the elbow is
    nearly straight; the bird orientations improve it (measured: 1.77 vs 1.88 degrees RMS on
    this fixture, 1.82 vs 2.35 on seed 0)."""
    with_o, _, _ = _rms_error_deg(tiny_realistic)
    without, _, _ = _rms_error_deg(tiny_realistic, ReconstructParams(orientation_weight=0.0))
    j = joint_index("upperarm_axial_rotation")
    assert with_o[j] < without[j]


def test_reconstruction_is_deterministic(tiny_clean: Path) -> None:
    res = ingest(tiny_clean)
    a = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds)
    b = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds)
    assert np.array_equal(a.q_rad, b.q_rad)


@pytest.mark.parametrize("stride", [1, 8])
def test_calibration_stride_barely_matters(tiny_clean: Path, stride: int) -> None:
    rms, _, _ = _rms_error_deg(tiny_clean, ReconstructParams(calibration_stride=stride))
    assert rms[[0, 1, 2, 5, 8]].max() < 0.1


def test_prepare_loads_what_the_solver_calls_and_residuals_are_numpys(tiny_realistic: Path) -> None:
    from mocapik.linkage import LANDMARK_PARENT
    from mocapik.reconstruct import kernel
    from mocapik.reconstruct.solve import IK_LANDMARKS

    kernel.prepare()
    funcs = (kernel.solve_trials, kernel.segment_points, kernel.marker_residuals)
    before = [list(f.signatures) for f in funcs]
    res = ingest(tiny_realistic)
    rec = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds)
    # The warm-up's argument types are the solver's: no second specialisation was made.
    assert [list(f.signatures) for f in funcs] == before
    assert all(len(f.signatures) == 1 for f in funcs)
    # The in-kernel residuals against numpy on the model markers.
    subjects = sorted(rec.linkages)
    geom = np.repeat([subjects.index(t.subject_id) for t in res.trials],
                     np.diff(rec.trial_start))  # fmt: skip
    lm = list(IK_LANDMARKS)
    joff = np.stack([rec.linkages[s].joint_offset_m for s in subjects])
    jax = np.stack([rec.linkages[s].joint_axis for s in subjects])
    offset = np.stack([rec.linkages[s].landmark_offset_m[lm] for s in subjects])
    model = np.empty((len(rec.q_rad), len(lm), 3))
    kernel.marker_positions(rec.q_rad, geom, joff, jax, LANDMARK_PARENT[lm].astype(np.int64),
                            offset, model)  # fmt: skip
    meas = np.concatenate([t.landmarks_m[:, lm] for t in res.trials])
    err_mm = np.linalg.norm(model - meas, axis=-1) * 1000.0
    np.testing.assert_allclose(rec.residual_rms_mm, np.sqrt(np.mean(err_mm**2, axis=1)),
                               rtol=1e-12)  # fmt: skip
    np.testing.assert_array_equal(rec.residual_max_mm, err_mm.max(axis=1))


def test_the_normal_equations_by_moments_equal_the_jacobians_columns() -> None:
    """h and g of the compiled solver against J^T W J and J^T W r built column by column in
    numpy (the columns a_j x (x_m - o_j) of each marker's chain), and g against a finite-
    difference gradient of the cost."""
    from mocapik.linkage import LANDMARK_PARENT, ancestors
    from mocapik.reconstruct import kernel
    from mocapik.reconstruct.solve import IK_LANDMARKS

    rng = np.random.default_rng(5)
    # The landmarks, then three axis points on each of four birds' joints.
    parent = np.concatenate([LANDMARK_PARENT[list(IK_LANDMARKS)], np.repeat([2, 7, 8, 13], 3)])
    n_m = len(parent)
    offset, joff = rng.normal(0, 0.1, (n_m, 3)), rng.normal(0, 0.15, (14, 3))
    jax = rng.normal(0, 1, (14, 3))  # axes in any direction, as a subject's may be
    jax /= np.linalg.norm(jax, axis=1, keepdims=True)
    weight = np.concatenate([np.ones(10), np.full(12, 0.5)])
    weight[3] = 0.0  # a marker weighted out
    prior = np.full(14, 1e-6)
    buffers = (np.empty((14, 3)), np.empty((14, 3, 3)), np.empty((n_m, 3)), np.empty((14, 16)),
               np.empty((14, 3)))  # fmt: skip

    def normal_equations(q: np.ndarray, meas: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        h, g = np.empty((14, 14)), np.empty(14)
        cost = kernel._normal_equations(q, joff, jax, meas, parent, offset, weight, prior, *buffers,
                                        h, g)  # fmt: skip
        return cost, h, g

    for _ in range(20):
        q = rng.normal(0, 0.5, 14)
        meas = rng.normal(0, 0.5, (n_m, 3))
        meas[5] = np.nan  # not seen: skipped
        cost, h, g = normal_equations(q, meas)
        pos, rot, x = buffers[0], buffers[1], buffers[2]
        jac = np.zeros((n_m, 3, 14))
        for m in range(n_m):
            for j in ancestors(int(parent[m])):
                axis = rot[j] @ jax[j]
                jac[m, :, j] = np.cross(axis, x[m] - pos[j])
        use = np.isfinite(meas[:, 0]) & (weight > 0)
        w, r = weight[use], (x - meas)[use]
        h_ref = np.einsum("m,mci,mcj->ij", w, jac[use], jac[use]) + np.diag(prior)
        g_ref = np.einsum("m,mci,mc->i", w, jac[use], r) + prior * q
        np.testing.assert_allclose(h, h_ref, rtol=0, atol=1e-13 * np.abs(h_ref).max())
        np.testing.assert_allclose(g, g_ref, rtol=0, atol=1e-13 * np.abs(g_ref).max())
        assert cost == pytest.approx(np.sum(w * np.sum(r**2, axis=1)) + np.sum(prior * q**2))
        step = 1e-6
        fd = [(normal_equations(q + step * e, meas)[0] - normal_equations(q - step * e, meas)[0])
              / (4 * step) for e in np.eye(14)]  # fmt: skip
        np.testing.assert_allclose(g, fd, rtol=0, atol=1e-7 * np.abs(g).max())



def test_each_sample_of_a_moving_trial_ends_at_the_least_squares_minimum() -> None:
    """Samples solved in sequence (each warm-started from the last) against scipy's least
    squares (to 1e-15, started at the truth) on every sample of 6 random linkages moving
    smoothly through 60 samples of 1 mm marker noise, at the solver's default step tolerance
    (1e-5 rad). Measured: all 360 samples in scipy's minimum, at most 1.5e-5 rad from it. A
    step reusing the last step's factorisation (a chord step, 15 % faster on the built-in data)
    ended up to 2.9e-3 rad away: its small step was taken for convergence."""
    from scipy.optimize import least_squares

    from mocapik.linkage import LANDMARK_PARENT
    from mocapik.reconstruct import kernel
    from mocapik.reconstruct.params import ReconstructParams
    from mocapik.reconstruct.solve import IK_LANDMARKS

    p = ReconstructParams()
    rng = np.random.default_rng(4)
    parent = np.concatenate([LANDMARK_PARENT[list(IK_LANDMARKS)],
                             np.repeat([2, 7, 8, 13], 3)]).astype(np.int64)  # fmt: skip
    weight, prior = np.ones(len(parent)), np.full(14, 1e-6)
    limits = np.stack([np.full(14, -3.0), np.full(14, 3.0)], axis=1)
    n, one = 60, np.zeros(1, dtype=np.int64)
    same, worst = 0, 0.0
    for amplitude in (1.0, 1.0, 1.0, 0.3, 0.3, 0.3):
        offset, joff = rng.normal(0, 0.1, (1, len(parent), 3)), rng.normal(0, 0.15, (1, 14, 3))
        jax = rng.normal(0, 1, (1, 14, 3))
        jax /= np.linalg.norm(jax, axis=2, keepdims=True)
        t = np.arange(n) / 100.0
        q_true = rng.normal(0, 0.4, 14) + np.outer(np.sin(2.0 * t), rng.normal(0, amplitude, 14))
        meas = np.empty((n, len(parent), 3))
        kernel.marker_positions(q_true, np.zeros(n, dtype=np.int64), joff, jax, parent, offset,
                                meas)  # fmt: skip
        meas += rng.normal(0, 0.001, meas.shape)
        q, iters = np.empty((n, 14)), np.empty(n, dtype=np.int64)
        kernel.solve_trials(meas, np.array([0, n]), one, q_true[:1].copy(), joff, jax, parent,
                            offset, weight, prior, limits, p.first_iterations, p.max_iterations,
                            p.tolerance_rad, q, iters)  # fmt: skip
        for i in range(n):
            def residual(x: np.ndarray, y: np.ndarray = meas[i], joff: np.ndarray = joff,
                         offset: np.ndarray = offset,
                         jax: np.ndarray = jax) -> np.ndarray:  # fmt: skip
                model = np.empty((1, len(parent), 3))
                kernel.marker_positions(x[None], one, joff, jax, parent, offset, model)
                return np.concatenate([(model[0] - y).ravel(), np.sqrt(prior) * x])

            ref = least_squares(residual, q_true[i], xtol=1e-15, ftol=1e-15, gtol=1e-15).x
            gap = float(np.abs(q[i] - ref).max())
            if gap < 0.1:
                same += 1
                worst = max(worst, gap)
            else:  # another local minimum: no worse than the oracle's
                assert np.sum(residual(q[i]) ** 2) <= np.sum(residual(ref) ** 2) * (1 + 1e-9)
    assert same >= 0.9 * 6 * n
    assert worst < 1e-4


def test_joints_at_their_limits_end_where_bounded_least_squares_does() -> None:
    """The projected solver's active set against scipy's bounded least squares (trust-region
    reflective, to 1e-15) on 30 random linkages and postures, about two joints of each held
    at a +-0.9 rad limit, each started 0.05 rad off the truth. Measured: 29 of 30 agree to
    1e-7 rad, and the 30th ends in another local minimum, at a lower cost than scipy's; holding
    a joint by the sign of the step alone agreed in 23 (the others but that one stopped up to
    0.07 rad away, at a higher cost than scipy's, five of them at the iteration cap)."""
    from scipy.optimize import least_squares

    from mocapik.linkage import LANDMARK_PARENT
    from mocapik.reconstruct import kernel
    from mocapik.reconstruct.solve import IK_LANDMARKS

    rng = np.random.default_rng(11)
    parent = np.concatenate([LANDMARK_PARENT[list(IK_LANDMARKS)],
                             np.repeat([2, 7, 8, 13], 3)]).astype(np.int64)  # fmt: skip
    weight, prior = np.ones(len(parent)), np.full(14, 1e-6)
    limits = np.stack([np.full(14, -0.9), np.full(14, 0.9)], axis=1)
    one = np.zeros(1, dtype=np.int64)
    agree, at_limit = 0, 0
    for _ in range(30):
        offset, joff = rng.normal(0, 0.1, (1, len(parent), 3)), rng.normal(0, 0.15, (1, 14, 3))
        jax = rng.normal(0, 1, (1, 14, 3))
        jax /= np.linalg.norm(jax, axis=2, keepdims=True)
        q_true = rng.normal(0, 0.6, 14)
        x = np.empty((1, len(parent), 3))
        kernel.marker_positions(q_true[None], one, joff, jax, parent, offset, x)
        meas = x + rng.normal(0, 0.01, x.shape)

        def residual(q: np.ndarray, meas: np.ndarray = meas, joff: np.ndarray = joff,
                     offset: np.ndarray = offset, jax: np.ndarray = jax) -> np.ndarray:  # fmt: skip
            model = np.empty((1, len(parent), 3))
            kernel.marker_positions(q[None], one, joff, jax, parent, offset, model)
            return np.concatenate([(model - meas).ravel(), np.sqrt(prior) * q])

        start = np.clip(q_true + rng.normal(0, 0.05, 14), -0.9, 0.9)
        ref = least_squares(residual, start, bounds=(limits[:, 0], limits[:, 1]), xtol=1e-15,
                            ftol=1e-15, gtol=1e-15).x  # fmt: skip
        q, iters = np.empty((1, 14)), np.empty(1, dtype=np.int64)
        kernel.solve_trials(meas, np.array([0, 1]), one, start[None].copy(), joff, jax, parent,
                            offset, weight, prior, limits, 200, 30, 1e-10, q, iters)  # fmt: skip
        at_limit += int(np.sum(np.abs(np.abs(ref) - 0.9) < 1e-9))
        if np.abs(q[0] - ref).max() < 1e-6:
            agree += 1
        else:  # another local minimum: no worse than the oracle's
            assert np.sum(residual(q[0]) ** 2) <= np.sum(residual(ref) ** 2) * (1 + 1e-9)
    assert agree >= 28
    assert at_limit >= 40  # the limits are in play


def test_a_first_run_compiles_the_simulation_beside_the_solver(tmp_path: Path) -> None:
    """With numba's cache empty, the warm-up leaves the engine's kernels (compiled by its
    helper process, while this one compiles the solver and its helpers, then works on the
    subjects) and the solver's in the cache, so the simulation starts from the cache."""
    import os
    import subprocess
    import sys

    code = ("from mocapik.pipeline.subjects import join_compiler, warm_up_reconstruction\n"
            "join_compiler(warm_up_reconstruction())\n"
            "from mocapik.engine import kernel\n"
            "assert not kernel.simulate_trials.signatures  # not compiled in this process\n")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=600)
    cached = {p.name.split("-")[0] for p in (tmp_path / "numba").rglob("*.nbi")}
    for name in ("kernel.simulate_trials", "kernel.image_paths", "kernel.solve_trials",
                 "kernel.segment_points", "kernel.marker_residuals"):  # fmt: skip
        assert name in cached, sorted(cached)
    again = ("from mocapik.engine.integrate import compile_kernels\ncompile_kernels()\n"
             "from mocapik.engine import kernel\n"
             "assert sum(kernel.simulate_trials.stats.cache_hits.values()) == 1\n"
             "assert not kernel.simulate_trials.stats.cache_misses\n")
    subprocess.run([sys.executable, "-c", again], env=env, check=True, timeout=600)


def test_the_solvers_lu_fallback_solves_what_cholesky_cannot() -> None:
    """A system that is not positive definite goes to the written-out LU with partial
    pivoting: numpy's solution to 1e-10 on indefinite 14 x 14 systems, NaN (no step) on a
    singular one; the matrix handed in is left as it was."""
    from mocapik.reconstruct import kernel

    rng = np.random.default_rng(5)
    work, out = np.empty((14, 14)), np.empty(14)
    for _ in range(50):
        m = rng.normal(size=(14, 14))
        a = m + m.T  # symmetric, indefinite
        b = rng.normal(size=14)
        kept = a.copy()
        kernel._solve_into(a, b, work, out)
        assert np.array_equal(a, kept)
        assert np.allclose(out, np.linalg.solve(kept, b), rtol=0.0, atol=1e-10)
    singular = np.zeros((14, 14))
    singular[:13, :13] = np.eye(13)
    kernel._solve_into(singular, np.ones(14), work, out)
    assert np.isnan(out).all()
