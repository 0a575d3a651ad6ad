"""Least-squares rigid motion of marker clusters, per frame.

:func:`rigid_fit` is the plain numpy reference (the SVD method of Soderkvist & Wedin 1993);
:func:`cluster_poses` gives the same fit as unit quaternions from a compiled loop (Horn's
1987 quaternion method: the rotation is the top eigenvector of a 4x4 symmetric matrix, found
by Jacobi sweeps), for every cluster of a trial at once. A batched 3x3 SVD costs about 3 us
per matrix in LAPACK's call overhead alone; a C3D trial has one per cluster and frame.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def rigid_fit(reference: FloatArray, current: FloatArray) -> tuple[FloatArray, FloatArray,
                                                                  FloatArray]:  # fmt: skip
    """Least-squares rigid motion of a marker cluster, per frame (Soderkvist & Wedin 1993).

    Args:
        reference: (K, 3) the cluster's markers at the reference posture [m], or (T, K, 3)
            one per frame (NaN rows: no such marker, to stack clusters of different sizes).
        current: (T, K, 3) the markers per frame [m], NaN where not seen.

    Returns:
        ``rot`` (T, 3, 3) and ``pos`` (T, 3) with ``current ~ pos + rot (reference - c_ref)``
        (``pos`` is the seen markers' centroid mapped from the reference's), and the fit's RMS
        residual [m] (T,); NaN in frames with fewer than 3 markers seen.
    """
    ref_all = np.broadcast_to(reference, current.shape)
    exists = np.all(np.isfinite(ref_all), axis=2)  # (T, K)
    seen = exists & np.all(np.isfinite(current), axis=2)
    w = seen.astype(np.float64)[..., None]  # (T, K, 1)
    n = w[:, :, 0].sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        c_ref = np.nanmean(np.where(exists[..., None], ref_all, np.nan), axis=1)  # (T, 3)
        ref = np.where(exists[..., None], ref_all - c_ref[:, None], 0.0)
        cur = np.where(seen[..., None], current, 0.0)
        ref_c = (w * ref).sum(axis=1) / n[:, None]  # the seen markers' centroid
        cur_c = cur.sum(axis=1) / n[:, None]
    a = (ref - ref_c[:, None]) * w
    b = (cur - cur_c[:, None]) * w
    good = n >= 3
    rot = np.full((len(current), 3, 3), np.nan)
    pos = np.full((len(current), 3), np.nan)
    rms = np.full(len(current), np.nan)
    if good.any():
        h = np.matmul(np.swapaxes(a[good], 1, 2), b[good])  # sum_k a_k b_k^T
        u, _, vt = np.linalg.svd(h)
        v, ut = np.swapaxes(vt, 1, 2), np.swapaxes(u, 1, 2)
        v[:, :, 2] *= np.sign(np.linalg.det(np.matmul(v, ut)))[:, None]  # a rotation, not a flip
        r = np.matmul(v, ut)  # V diag(1, 1, d) U^T
        rot[good] = r
        pos[good] = cur_c[good] - np.matmul(r, ref_c[good][..., None])[..., 0]
        fitted = pos[good][:, None] + np.matmul(ref[good], np.swapaxes(r, 1, 2))
        err = np.where(seen[good][..., None], fitted - cur[good], 0.0)
        rms[good] = np.sqrt(np.sum(err**2, axis=(1, 2)) / (3 * n[good]))
    return rot, pos, rms


def cluster_poses(reference: FloatArray, current: FloatArray) -> tuple[FloatArray, FloatArray,
                                                                      FloatArray]:  # fmt: skip
    """Every cluster's rigid fit in every frame, as :func:`rigid_fit` but with quaternions.

    Args:
        reference: (C, K, 3) each cluster's markers at the reference posture [m] (NaN rows
            pad a cluster of fewer than K markers).
        current: (T, C, K, 3) the markers per frame [m], NaN where not seen.

    Returns:
        ``quat`` (T, C, 4) unit quaternions (x, y, z, w) of the rotations, ``pos`` (T, C, 3)
        and the RMS residual [m] (T, C), as :func:`rigid_fit` defines them; NaN in frames with
        fewer than 3 of a cluster's markers seen.
    """
    ref = np.ascontiguousarray(reference, dtype=np.float64)
    cur = np.ascontiguousarray(current, dtype=np.float64)
    t_n, c_n = cur.shape[:2]
    quat = np.empty((t_n, c_n, 4))
    pos = np.empty((t_n, c_n, 3))
    rms = np.empty((t_n, c_n))
    _fit_clusters(ref, cur, quat, pos, rms)
    return quat, pos, rms


@nb.njit(cache=True)
def _top_eigenvector(n, v):  # type: ignore[no-untyped-def]
    """The eigenvector (4,) of the largest eigenvalue of the symmetric (4, 4) ``n``.

    Cyclic Jacobi sweeps (``n`` is overwritten, ``v`` gets the eigenvectors as columns);
    returns the column's index.
    """
    for i in range(4):
        for k in range(4):
            v[i, k] = 1.0 if i == k else 0.0
    scale = 0.0
    for i in range(4):
        for k in range(4):
            scale += n[i, k] * n[i, k]
    for _sweep in range(50):
        off = 0.0
        for p in range(3):
            for q in range(p + 1, 4):
                off += n[p, q] * n[p, q]
        if off <= 1e-32 * scale:
            break
        for p in range(3):
            for q in range(p + 1, 4):
                apq = n[p, q]
                if apq == 0.0:
                    continue
                theta = (n[q, q] - n[p, p]) / (2.0 * apq)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(4):  # columns p and q
                    akp, akq = n[k, p], n[k, q]
                    n[k, p] = c * akp - s * akq
                    n[k, q] = s * akp + c * akq
                for k in range(4):  # rows p and q
                    apk, aqk = n[p, k], n[q, k]
                    n[p, k] = c * apk - s * aqk
                    n[q, k] = s * apk + c * aqk
                for k in range(4):
                    vkp, vkq = v[k, p], v[k, q]
                    v[k, p] = c * vkp - s * vkq
                    v[k, q] = s * vkp + c * vkq
    best = 0
    for i in range(1, 4):
        if n[i, i] > n[best, best]:
            best = i
    return best


@nb.njit(cache=True)
def _seen(ref, cur, t, c, k):  # type: ignore[no-untyped-def]
    """Whether marker ``k`` of cluster ``c`` exists and is seen in frame ``t``."""
    return (np.isfinite(ref[c, k, 0]) and np.isfinite(cur[t, c, k, 0])
            and np.isfinite(cur[t, c, k, 1]) and np.isfinite(cur[t, c, k, 2]))  # fmt: skip


@nb.njit(cache=True)
def _horn_quaternion(s, n, v, out):  # type: ignore[no-untyped-def]
    """The best rotation of the centred reference onto the centred markers, into ``out``.

    ``out`` (4,) gets its unit quaternion (x, y, z, w), from ``s`` = sum_k a_k b_k^T (3, 3);
    ``n`` (Horn's symmetric 4x4 matrix) and ``v`` (its eigenvectors) are scratch.
    """
    n[0, 0] = s[0, 0] + s[1, 1] + s[2, 2]
    n[1, 1] = s[0, 0] - s[1, 1] - s[2, 2]
    n[2, 2] = -s[0, 0] + s[1, 1] - s[2, 2]
    n[3, 3] = -s[0, 0] - s[1, 1] + s[2, 2]
    n[0, 1] = n[1, 0] = s[1, 2] - s[2, 1]
    n[0, 2] = n[2, 0] = s[2, 0] - s[0, 2]
    n[0, 3] = n[3, 0] = s[0, 1] - s[1, 0]
    n[1, 2] = n[2, 1] = s[0, 1] + s[1, 0]
    n[1, 3] = n[3, 1] = s[2, 0] + s[0, 2]
    n[2, 3] = n[3, 2] = s[1, 2] + s[2, 1]
    best = _top_eigenvector(n, v)
    w, x, y, z = v[0, best], v[1, best], v[2, best], v[3, best]
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    out[0], out[1], out[2], out[3] = x / norm, y / norm, z / norm, w / norm


@nb.njit(cache=True)
def _quaternion_matrix(q, r):  # type: ignore[no-untyped-def]
    """The rotation matrix into ``r`` (3, 3) of the unit quaternion ``q`` (x, y, z, w)."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    r[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    r[0, 1] = 2.0 * (x * y - z * w)
    r[0, 2] = 2.0 * (x * z + y * w)
    r[1, 0] = 2.0 * (x * y + z * w)
    r[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    r[1, 2] = 2.0 * (y * z - x * w)
    r[2, 0] = 2.0 * (x * z - y * w)
    r[2, 1] = 2.0 * (y * z + x * w)
    r[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@nb.njit(cache=True)
def _reference_centroids(ref):  # type: ignore[no-untyped-def]
    """Each cluster's centroid (C, 3) over the markers it has (its NaN padding left out)."""
    c_ref = np.zeros((ref.shape[0], 3))
    for c in range(ref.shape[0]):
        count = 0
        for k in range(ref.shape[1]):
            if np.isfinite(ref[c, k, 0]):
                count += 1
                for d in range(3):
                    c_ref[c, d] += ref[c, k, d]
        for d in range(3):
            c_ref[c, d] /= max(count, 1)
    return c_ref


@nb.njit(cache=True)
def _fit_clusters(ref, cur, quat, pos, rms):  # type: ignore[no-untyped-def]
    """The loop of :func:`cluster_poses` (outputs written in place)."""
    t_n, c_n, k_n = cur.shape[0], cur.shape[1], cur.shape[2]
    s = np.empty((3, 3))
    n = np.empty((4, 4))
    v = np.empty((4, 4))
    r = np.empty((3, 3))
    c_ref = _reference_centroids(ref)
    ref_c = np.empty(3)  # the seen markers' centroids
    cur_c = np.empty(3)
    for t in range(t_n):
        for c in range(c_n):
            seen = 0
            ref_c[:] = 0.0
            cur_c[:] = 0.0
            for k in range(k_n):
                if _seen(ref, cur, t, c, k):
                    seen += 1
                    for d in range(3):
                        ref_c[d] += ref[c, k, d] - c_ref[c, d]
                        cur_c[d] += cur[t, c, k, d]
            if seen < 3:
                quat[t, c] = np.nan
                pos[t, c] = np.nan
                rms[t, c] = np.nan
                continue
            ref_c /= seen
            cur_c /= seen
            s[:, :] = 0.0  # sum_k a_k b_k^T over the seen markers
            for k in range(k_n):
                if _seen(ref, cur, t, c, k):
                    for i in range(3):
                        a_i = ref[c, k, i] - c_ref[c, i] - ref_c[i]
                        for j in range(3):
                            s[i, j] += a_i * (cur[t, c, k, j] - cur_c[j])
            _horn_quaternion(s, n, v, quat[t, c])
            _quaternion_matrix(quat[t, c], r)
            for i in range(3):
                pos[t, c, i] = cur_c[i] - (r[i, 0] * ref_c[0] + r[i, 1] * ref_c[1]
                                           + r[i, 2] * ref_c[2])  # fmt: skip
            total = 0.0
            for k in range(k_n):
                if _seen(ref, cur, t, c, k):
                    for i in range(3):
                        e = pos[t, c, i] - cur[t, c, k, i]
                        for j in range(3):
                            e += r[i, j] * (ref[c, k, j] - c_ref[c, j])
                        total += e * e
            rms[t, c] = math.sqrt(total / (3.0 * seen))
