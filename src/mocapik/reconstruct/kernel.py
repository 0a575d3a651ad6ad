"""Least-squares inverse kinematics per sample, compiled: projected Levenberg-Marquardt.

For each trial and each sample (in order, each warm-started from the
previous sample's solution) it minimises ``sum_m w_m |x_m(q) - y_m|^2`` over the 14 angles,
where ``x_m(q)`` is marker m (a point fixed to a joint frame) by forward kinematics and ``y_m``
its measured position in ``L``; markers with a non-finite measurement are skipped. The normal
equations come from each joint subtree's marker moments (a point's Jacobian column for joint c
is ``a_c x (x - o_c)``, so ``J^T W J`` needs only weighted sums of ``x`` and ``x x^T``; tested
against the column-by-column products). A tiny prior ``sum_j p_j q_j^2`` makes the minimum
unique where the markers leave a direction free (see :mod:`mocapik.reconstruct.solve`); the
step is damped (Levenberg-Marquardt, the damping adapted to the cost), and angles are clamped
to the joint limits after each step (a projected method).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from mocapik.engine.kernel import joint_frames_nb
from mocapik.linkage import JOINT_PARENT, TEMPLATE_AXES

_PARENT = np.ascontiguousarray(JOINT_PARENT, dtype=np.int64)


@nb.njit(cache=True)
def _marker_positions(pos, rot, parent, offset, out):  # type: ignore[no-untyped-def]
    for m in range(parent.shape[0]):
        p = parent[m]
        for r in range(3):
            if p < 0:
                out[m, r] = offset[m, r]
            else:
                out[m, r] = pos[p, r] + (
                    rot[p, r, 0] * offset[m, 0]
                    + rot[p, r, 1] * offset[m, 1]
                    + rot[p, r, 2] * offset[m, 2]
                )


@nb.njit(cache=True)
def _cholesky_solve(a, b, out):  # type: ignore[no-untyped-def]
    """Solve ``a out = b`` for a symmetric positive definite ``a``, in place.

    ``a`` is overwritten by its Cholesky factor; returns False if it is not numerically
    positive definite.
    """
    n = a.shape[0]
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    for i in range(n):  # forward: L y = b
        s = b[i]
        for k in range(i):
            s -= a[i, k] * out[k]
        out[i] = s / a[i, i]
    for i in range(n - 1, -1, -1):  # back: L^T x = y
        s = out[i]
        for k in range(i + 1, n):
            s -= a[k, i] * out[k]
        out[i] = s / a[i, i]
    return True


@nb.njit(cache=True)
def _lu_solve(a, b, out):  # type: ignore[no-untyped-def]
    """Solve ``a out = b`` by Gaussian elimination with partial pivoting, ``a`` overwritten.

    ``b`` is left as it is. A zero pivot (a singular ``a``) gives NaN: no step. Written out
    rather than ``np.linalg.solve``, whose compiled form (LAPACK's binding and its error
    messages) was most of the solver's compile time on a first run.
    """
    n = a.shape[0]
    for i in range(n):
        out[i] = b[i]
    for j in range(n):
        p = j
        for i in range(j + 1, n):
            if abs(a[i, j]) > abs(a[p, j]):
                p = i
        if a[p, j] == 0.0:
            for i in range(n):
                out[i] = np.nan
            return
        if p != j:
            for k in range(n):
                a[j, k], a[p, k] = a[p, k], a[j, k]
            out[j], out[p] = out[p], out[j]
        for i in range(j + 1, n):
            f = a[i, j] / a[j, j]
            for k in range(j, n):
                a[i, k] -= f * a[j, k]
            out[i] -= f * out[j]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= a[i, k] * out[k]
        out[i] = s / a[i, i]


@nb.njit(cache=True)
def _solve_into(a, b, work, out):  # type: ignore[no-untyped-def]
    """``out = a^-1 b`` by Cholesky on a copy (``work``); LU if ``a`` is not definite."""
    n = a.shape[0]
    for i in range(n):
        for k in range(n):
            work[i, k] = a[i, k]
    if not _cholesky_solve(work, b, out):
        for i in range(n):
            for k in range(n):
                work[i, k] = a[i, k]
        _lu_solve(work, b, out)


@nb.njit(cache=True)
def _normal_equations(  # type: ignore[no-untyped-def]
    q,
    joff,
    jax,
    meas,
    parent,
    offset,
    weight,
    prior,
    pos,
    rot,
    x,
    acc,
    wax,
    h,
    g,
):
    """Cost, and ``h = J^T W J + P``, ``g = J^T W r + P q`` at ``q`` (buffers filled in place).

    By moments: the markers two joints both move are the deeper one's subtree, and marker m's
    Jacobian column for joint j is ``a_j x (x_m - o_j)``, so each entry of ``h`` and ``g`` is a
    function of that subtree's weighted sums of ``1, x, x x^T, r, x x r`` (``acc``, (14, 16):
    W, M1 (3), M2 (6: xx yy zz xy xz yz), R1 (3), XR (3)) and of the two joints' axes and
    origins; one pass over the markers, one up the tree, one over the 75 joint pairs. ``wax``
    (14, 3) receives the joints' axes in ``L``.
    """
    joint_frames_nb(q, joff, jax, pos, rot)
    for j in range(14):  # a_j = R_j u_j: the axis has the same coordinates in its own frame
        for r in range(3):
            wax[j, r] = (rot[j, r, 0] * jax[j, 0] + rot[j, r, 1] * jax[j, 1]
                         + rot[j, r, 2] * jax[j, 2])  # fmt: skip
    _marker_positions(pos, rot, parent, offset, x)
    acc[:, :] = 0.0
    cost = 0.0
    for m in range(parent.shape[0]):
        w = weight[m]
        j = parent[m]
        if w <= 0.0 or j < 0 or not (
            np.isfinite(meas[m, 0]) and np.isfinite(meas[m, 1]) and np.isfinite(meas[m, 2])
        ):
            continue
        x0, x1, x2 = x[m, 0], x[m, 1], x[m, 2]
        r0, r1, r2 = x0 - meas[m, 0], x1 - meas[m, 1], x2 - meas[m, 2]
        cost += w * (r0 * r0 + r1 * r1 + r2 * r2)
        acc[j, 0] += w
        acc[j, 1] += w * x0
        acc[j, 2] += w * x1
        acc[j, 3] += w * x2
        acc[j, 4] += w * x0 * x0
        acc[j, 5] += w * x1 * x1
        acc[j, 6] += w * x2 * x2
        acc[j, 7] += w * x0 * x1
        acc[j, 8] += w * x0 * x2
        acc[j, 9] += w * x1 * x2
        acc[j, 10] += w * r0
        acc[j, 11] += w * r1
        acc[j, 12] += w * r2
        acc[j, 13] += w * (x1 * r2 - x2 * r1)
        acc[j, 14] += w * (x2 * r0 - x0 * r2)
        acc[j, 15] += w * (x0 * r1 - x1 * r0)
    for j in range(13, 0, -1):  # children before parents: every joint's parent is lower
        p = _PARENT[j]
        if p >= 0:
            for c in range(16):
                acc[p, c] += acc[j, c]
    h[:, :] = 0.0
    for j in range(14):
        h[j, j] = prior[j]
        g[j] = prior[j] * q[j]
        cost += prior[j] * q[j] * q[j]
    for d in range(14):  # the deeper joint of each pair, whose subtree both move
        w_ = acc[d, 0]
        if w_ == 0.0:
            continue
        m0, m1, m2 = acc[d, 1], acc[d, 2], acc[d, 3]
        s2 = acc[d, 4] + acc[d, 5] + acc[d, 6]
        bx, by, bz = wax[d, 0], wax[d, 1], wax[d, 2]
        od0, od1, od2 = pos[d, 0], pos[d, 1], pos[d, 2]
        # g_d = b . (XR - o_d x R1)
        c0 = acc[d, 13] - (od1 * acc[d, 12] - od2 * acc[d, 11])
        c1 = acc[d, 14] - (od2 * acc[d, 10] - od0 * acc[d, 12])
        c2 = acc[d, 15] - (od0 * acc[d, 11] - od1 * acc[d, 10])
        g[d] += bx * c0 + by * c1 + bz * c2
        # M2 b, and b . M1, shared by every ancestor of d
        mb0 = acc[d, 4] * bx + acc[d, 7] * by + acc[d, 8] * bz
        mb1 = acc[d, 7] * bx + acc[d, 5] * by + acc[d, 9] * bz
        mb2 = acc[d, 8] * bx + acc[d, 9] * by + acc[d, 6] * bz
        b_m1 = bx * m0 + by * m1 + bz * m2
        j = d
        while j >= 0:
            ax, ay, az = wax[j, 0], wax[j, 1], wax[j, 2]
            oj0, oj1, oj2 = pos[j, 0], pos[j, 1], pos[j, 2]
            a_b = ax * bx + ay * by + az * bz
            oj_od = oj0 * od0 + oj1 * od1 + oj2 * od2
            u_v = s2 - ((oj0 + od0) * m0 + (oj1 + od1) * m1 + (oj2 + od2) * m2) + w_ * oj_od
            a_od = ax * od0 + ay * od1 + az * od2
            b_oj = bx * oj0 + by * oj1 + bz * oj2
            a_m1 = ax * m0 + ay * m1 + az * m2
            a_m2_b = ax * mb0 + ay * mb1 + az * mb2
            av_bu = a_m2_b - b_oj * a_m1 - a_od * b_m1 + w_ * a_od * b_oj
            h[d, j] += a_b * u_v - av_bu
            j = _PARENT[j]
    for i in range(14):
        for k in range(i):
            h[k, i] = h[i, k]
    return cost


@nb.njit(cache=True)
def _hold(a, rhs, i):  # type: ignore[no-untyped-def]
    """Keep joint ``i`` where it is in the damped system ``a step = rhs``."""
    for k in range(14):
        a[i, k] = 0.0
        a[k, i] = 0.0
    a[i, i] = 1.0
    rhs[i] = 0.0


@nb.njit(cache=True)
def _projected_step(q, h, g, lam, limits, a, rhs, work, step, trial_q):  # type: ignore[no-untyped-def]
    """The damped step from ``q`` into ``trial_q`` (within the limits); returns its largest move.

    ``a``, ``rhs``, ``work`` and ``step`` are scratch.
    """
    for i in range(14):
        for k in range(14):
            a[i, k] = h[i, k]
        a[i, i] += lam * (1.0 + h[i, i])
        rhs[i] = -g[i]
    # Active set (projected Newton): a joint at a limit whose gradient points outward is held
    # there, and the step solved for the others; then any other joint at a limit that this
    # step pushes outward is held too, and the step solved again. Choosing by the step's sign
    # alone lets joints leave and rejoin a limit from one iteration to the next (hundreds of
    # iterations on a serve whose head and clavicle sit at their limits).
    for i in range(14):
        if (q[i] <= limits[i, 0] and g[i] > 0.0) or (q[i] >= limits[i, 1] and g[i] < 0.0):
            _hold(a, rhs, i)
    _solve_into(a, rhs, work, step)
    more = False
    for i in range(14):
        if rhs[i] != 0.0 and ((q[i] <= limits[i, 0] and step[i] < 0.0)
                              or (q[i] >= limits[i, 1] and step[i] > 0.0)):
            _hold(a, rhs, i)
            more = True
    if more:
        _solve_into(a, rhs, work, step)
    moved = 0.0
    for i in range(14):
        trial_q[i] = min(max(q[i] + step[i], limits[i, 0]), limits[i, 1])
        moved = max(moved, abs(trial_q[i] - q[i]))
    return moved


@nb.njit(cache=True)
def _solve_sample(  # type: ignore[no-untyped-def]
    q,
    joff,
    jax,
    meas,
    parent,
    offset,
    weight,
    prior,
    limits,
    max_iter,
    tol,
    pos,
    rot,
    x,
    acc,
    wax,
    h,
    g,
    a,
    trial_q,
    rhs,
    step,
    work,
):
    """Projected LM from ``q`` (updated in place); returns iterations used.

    The arrays after ``limits``, ``max_iter`` and ``tol`` are the caller's scratch buffers.
    """
    # Start almost undamped: the prior's curvature (1e-6) along a redundant direction must
    # dominate the damping there, or the steps along it shrink and convergence turns linear.
    lam = 1e-10
    cost = _normal_equations(
        q, joff, jax, meas, parent, offset, weight, prior, pos, rot, x, acc, wax, h, g
    )
    used = 0
    last = 0.0
    for it in range(max_iter):
        used = it + 1
        moved = _projected_step(q, h, g, lam, limits, a, rhs, work, step, trial_q)
        # Converged when this step is below tol, or when the steps contract so fast that what
        # is left after this one (moved rho / (1 - rho), rho the last two steps' ratio) is:
        # with large residuals Gauss-Newton converges linearly, a step shrinking ~3x each time.
        # Either way a step this small cannot raise the cost measurably, so it is taken
        # without evaluating the model there.
        rho = moved / last if last > 0.0 else 1.0
        if lam < 1e-6 and (moved < tol or (rho < 0.5 and moved * rho < tol * (1.0 - rho))):
            for i in range(14):
                q[i] = trial_q[i]
            break
        new_cost = _normal_equations(
            trial_q, joff, jax, meas, parent, offset, weight, prior, pos, rot, x, acc, wax, h, g
        )
        if new_cost <= cost:
            for i in range(14):
                q[i] = trial_q[i]
            cost = new_cost
            lam = max(lam * 0.3, 1e-12)
            last = moved
            if moved < tol:
                break
        else:
            last = 0.0
            lam *= 10.0
            # h and g now belong to the rejected point: recompute them at q.
            cost = _normal_equations(
                q, joff, jax, meas, parent, offset, weight, prior, pos, rot, x, acc, wax, h, g
            )
            if lam > 1e6:
                break
    return used


@nb.njit(cache=True)
def solve_trials(  # type: ignore[no-untyped-def]
    meas,
    trial_start,
    trial_geometry,
    q_start,
    joff,
    jax,
    parent,
    offset,
    weight,
    prior,
    limits,
    first_iter,
    max_iter,
    tol,
    q_out,
    iters_out,
):
    """Solve every sample of every trial, in this thread.

    Parallelism is the caller's (one subject per worker process), so no numba threads run in
    forked workers.

    Args:
        meas: (N, M, 3) measured marker positions [m] in ``L``, trials concatenated.
        trial_start: (n + 1,) first sample of each trial in ``meas``.
        trial_geometry: (n,) index of each trial's subject into ``joff``, ``offset``.
        q_start: (n, 14) initial guess for each trial's first sample [rad].
        joff: (S, 14, 3) joint offsets of each subject [m].
        jax: (S, 14, 3) joint axes of each subject (unit, in the parents' frames).
        parent: (M,) parent joint of each marker (-1: fixed in ``L``).
        offset: (S, M, 3) markers in their parent joints' frames [m].
        weight: (M,) weight of each marker.
        prior: (14,) weight [m^2/rad^2] of a pull of each angle toward 0 (resolves redundancy).
        limits: (14, 2) joint limits [rad].
        first_iter: iteration cap for a trial's first sample.
        max_iter: iteration cap for the other samples.
        tol: step size [rad] at which a sample has converged.
        q_out: (N, 14) the solution [rad] (written).
        iters_out: (N,) iterations used (written).
    """
    for t in range(trial_start.shape[0] - 1):
        s = trial_geometry[t]
        q = q_start[t].copy()
        pos = np.empty((14, 3))
        rot = np.empty((14, 3, 3))
        x = np.empty((parent.shape[0], 3))
        acc = np.empty((14, 16))
        wax = np.empty((14, 3))
        h = np.empty((14, 14))
        g = np.empty(14)
        a = np.empty((14, 14))
        trial_q = np.empty(14)
        rhs = np.empty(14)
        step = np.empty(14)
        work = np.empty((14, 14))
        for i in range(trial_start[t], trial_start[t + 1]):
            cap = first_iter if i == trial_start[t] else max_iter
            if i >= trial_start[t] + 3:
                # Warm start by quadratic extrapolation of the last three solutions.
                for j in range(14):
                    v = 3.0 * (q_out[i - 1, j] - q_out[i - 2, j]) + q_out[i - 3, j]
                    q[j] = min(max(v, limits[j, 0]), limits[j, 1])
            elif i >= trial_start[t] + 2:
                # Warm start by linear extrapolation of the last two solutions (within limits).
                for j in range(14):
                    v = 2.0 * q_out[i - 1, j] - q_out[i - 2, j]
                    q[j] = min(max(v, limits[j, 0]), limits[j, 1])
            iters_out[i] = _solve_sample(
                q,
                joff[s],
                jax[s],
                meas[i],
                parent,
                offset[s],
                weight,
                prior,
                limits,
                cap,
                tol,
                pos,
                rot,
                x,
                acc,
                wax,
                h,
                g,
                a,
                trial_q,
                rhs,
                step,
                work,
            )
            for j in range(14):  # element by element: a row assignment compiles numba's
                q_out[i, j] = q[j]  # shape-mismatch error message (slow, on a first run)


@nb.njit(cache=True)
def marker_positions(q, sample_geometry, joff, jax, parent, offset, out):  # type: ignore[no-untyped-def]
    """Model marker positions (N, M, 3) at angles ``q`` (N, 14)."""
    pos = np.empty((14, 3))
    rot = np.empty((14, 3, 3))
    for i in range(q.shape[0]):
        s = sample_geometry[i]
        joint_frames_nb(q[i], joff[s], jax[s], pos, rot)
        _marker_positions(pos, rot, parent, offset[s], out[i])


@nb.njit(cache=True)
def marker_residuals(  # type: ignore[no-untyped-def]
    q, sample_geometry, joff, jax, parent, offset, meas, column, rms_mm, max_mm, each_mm
):
    """Per sample, the RMS and largest distance [mm] of model markers from their measurements.

    Marker k (``parent`` (K,), ``offset`` (S, K, 3)) is measured in column ``column[k]`` of
    ``meas`` (N, C, 3), and ``each_mm`` (N, at least max(column) + 1) gets its distance in
    that column (the others are left as they are). A marker with a non-finite measurement
    makes the RMS and the largest non-finite (as numpy's would).
    """
    pos = np.empty((14, 3))
    rot = np.empty((14, 3, 3))
    x = np.empty((parent.shape[0], 3))
    for i in range(q.shape[0]):
        s = sample_geometry[i]
        joint_frames_nb(q[i], joff[s], jax[s], pos, rot)
        _marker_positions(pos, rot, parent, offset[s], x)
        total = 0.0
        worst = -np.inf
        for m in range(parent.shape[0]):
            c = column[m]
            d0 = x[m, 0] - meas[i, c, 0]
            d1 = x[m, 1] - meas[i, c, 1]
            d2 = x[m, 2] - meas[i, c, 2]
            e = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * 1000.0
            each_mm[i, c] = e
            total += e * e
            if worst == worst and not e <= worst:  # larger, or NaN (kept once seen)
                worst = e
        rms_mm[i] = math.sqrt(total / parent.shape[0])
        max_mm[i] = worst


@nb.njit(cache=True)
def segment_points(q, sample_geometry, joff, jax, joint, points, out):  # type: ignore[no-untyped-def]
    """Points measured in ``L`` (N, P, 3) expressed in their joint's frame (``joint``: (P,))."""
    pos = np.empty((14, 3))
    rot = np.empty((14, 3, 3))
    for i in range(q.shape[0]):
        s = sample_geometry[i]
        joint_frames_nb(q[i], joff[s], jax[s], pos, rot)
        for k in range(joint.shape[0]):
            j = joint[k]
            for c in range(3):
                out[i, k, c] = (
                    rot[j, 0, c] * (points[i, k, 0] - pos[j, 0])
                    + rot[j, 1, c] * (points[i, k, 1] - pos[j, 1])
                    + rot[j, 2, c] * (points[i, k, 2] - pos[j, 2])
                )


def prepare(solver: bool = True, helpers: bool = True) -> None:
    """Load the compiled kernels now, as :func:`mocapik.reconstruct.reconstruct` calls them.

    A tiny problem (one sample, one marker on the first joint) with the argument types the
    solver passes, so the machine code loaded here is the one later calls use (no second
    load or compilation). Worker processes forked afterwards inherit it. ``solver``: the
    solver's loop (most of the compile time); ``helpers``: the residuals and segment points.
    """
    from mocapik.joints import LIMITS_RAD

    meas = np.zeros((1, 1, 3))
    one = np.zeros(1, dtype=np.int64)
    bounds = np.array([0, 1], dtype=np.int64)
    q = np.zeros((1, 14))
    joff = np.zeros((1, 14, 3))
    jax = np.array(TEMPLATE_AXES[None])  # writable, as the solver's own axes are
    offset = np.zeros((1, 1, 3))
    limits = np.array(LIMITS_RAD)  # writable, as the solver's own limits are
    if solver:
        solve_trials(meas, bounds, one, q.copy(), joff, jax, one, offset, np.ones(1),
                     np.ones(14), limits, 1, 1, 1e-5, q, np.zeros(1, dtype=np.int64))  # fmt: skip
    if helpers:
        segment_points(q, one, joff, jax, one, meas, np.empty((1, 1, 3)))
        marker_residuals(q, one, joff, jax, one, offset, meas, np.zeros(1, dtype=np.int64),
                         np.empty(1), np.empty(1), np.empty((1, 1), dtype=np.float32))  # fmt: skip
