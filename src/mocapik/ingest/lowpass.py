"""The ingest's low-pass filter: a digital Butterworth design and its zero-phase pass.

The same filter as ``scipy.signal.butter(order, cutoff, output="sos")`` run by
``scipy.signal.sosfiltfilt(sos, x, axis=0)`` with its defaults (the tests hold both to scipy's),
without importing ``scipy.signal``: since scipy 1.17 that import takes 0.5-0.7 s, in every
worker process, about as long as cleaning two subjects. A second-order section's recursion
is a banded lower-triangular system, solved for all columns at once by LAPACK (``dtbtrs``,
forward substitution: the recursion itself).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack

FloatArray = NDArray[np.float64]


def butterworth_sos(order: int, cutoff: float) -> FloatArray:
    """The Butterworth low-pass's second-order sections, (ceil(order / 2), 6).

    Rows ``[b0, b1, b2, 1, a1, a2]``; ``cutoff``: the cut-off over the Nyquist frequency, in
    (0, 1). The analog prototype's poles, pre-warped and mapped by the bilinear transform
    (sample rate 2), every zero at z = -1; the whole gain in the first section, the poles
    nearest the unit circle last. scipy's sections for an even order; for an odd one, scipy
    may give the lone zero to another section: the same filter.
    """
    if not 0.0 < cutoff < 1.0 or order < 1:
        raise ValueError(f"a Butterworth low-pass needs an order >= 1 and a cut-off in (0, 1) "
                         f"of Nyquist, got order {order}, cut-off {cutoff}")  # fmt: skip
    warped = 4.0 * np.tan(np.pi * cutoff / 2.0)
    analog = -warped * np.exp(1j * np.pi * np.arange(-order + 1, order, 2) / (2 * order))
    digital = (4.0 + analog) / (4.0 - analog)
    gain = float(np.real(warped**order / np.prod(4.0 - analog)))
    upper = digital[digital.imag > 0.0]  # one pole of each conjugate pair
    real = digital[digital.imag == 0.0].real
    sos = np.array([[1.0, 2.0, 1.0, 1.0, -p, 0.0] for p in real]
                   + [[1.0, 2.0, 1.0, 1.0, -2.0 * p.real, p.real**2 + p.imag**2]
                      for p in upper[np.argsort(np.abs(upper))]])  # fmt: skip
    if order % 2:  # the odd zero with the last section (scipy's pairing may pick another)
        sos[-1, :3] = 1.0, 1.0, 0.0
    sos[0, :3] *= gain
    return sos


def filtfilt(sos: FloatArray, x: FloatArray) -> FloatArray:
    """``x`` (T, ...) filtered forward and then backward along axis 0 by ``sos`` (zero phase).

    As ``scipy.signal.sosfiltfilt``'s defaults: each end extended by its odd reflection over
    3 (2 S + 1) samples (S sections, fewer where a section is first order), each pass started
    in the steady state of its first sample.

    Raises:
        ValueError: T is not more than the extension.
    """
    taps = 2 * len(sos) + 1 - min(int(np.sum(sos[:, 2] == 0.0)), int(np.sum(sos[:, 5] == 0.0)))
    edge = 3 * taps
    if len(x) <= edge:
        raise ValueError(f"{len(x)} samples are too few to filter: the filter's ends take "
                         f"{edge} samples each")  # fmt: skip
    flat = np.asarray(x, dtype=np.float64).reshape(len(x), -1)
    ext = np.concatenate([2.0 * flat[0] - flat[edge:0:-1], flat,
                          2.0 * flat[-1] - flat[-2:-edge - 2:-1]])  # fmt: skip
    steady = _steady_state(sos)
    forward = _sosfilt(sos, ext, steady[:, :, None] * ext[0])
    backward = _sosfilt(sos, forward[::-1], steady[:, :, None] * forward[-1])[::-1]
    return np.ascontiguousarray(backward[edge:-edge]).reshape(x.shape)


def _steady_state(sos: FloatArray) -> FloatArray:
    """(S, 2): each section's state after a unit step has passed through, for ever.

    ``scipy.signal.sosfilt_zi``: a section's state for a constant input u is ``u`` times its
    ``lfilter_zi``, u being the gain of the sections before it at zero frequency.
    """
    state = np.empty((len(sos), 2))
    scale = 1.0
    for k, (b0, b1, b2, _, a1, a2) in enumerate(sos):
        first, second = b1 - a1 * b0, b2 - a2 * b0
        z0 = (first + second) / (1.0 + a1 + a2)
        state[k] = scale * z0, scale * (second - a2 * z0)
        scale *= (b0 + b1 + b2) / (1.0 + a1 + a2)
    return state


def _sosfilt(sos: FloatArray, x: FloatArray, state: FloatArray) -> FloatArray:
    """``x`` (T, C) through the sections in turn, section k starting in ``state[k]`` (2, C).

    A section's recursion ``y[i] + a1 y[i-1] + a2 y[i-2] = b0 x[i] + b1 x[i-1] + b2 x[i-2]``
    (the state in its first two rows, as the transposed direct form keeps it) is a banded
    lower-triangular system with a unit diagonal.
    """
    out = x
    band = np.empty((3, len(x)))
    band[0] = 1.0
    for (b0, b1, b2, _, a1, a2), (s0, s1) in zip(sos, state, strict=True):
        rhs = b0 * out
        rhs[1:] += b1 * out[:-1]
        rhs[2:] += b2 * out[:-2]
        rhs[0] += s0
        rhs[1] += s1
        band[1], band[2] = a1, a2
        out, info = lapack.dtbtrs(band, rhs, uplo="L", diag="U", overwrite_b=1)
        if info != 0:  # a unit diagonal cannot be singular: only a bad argument gets here
            raise ValueError(f"LAPACK dtbtrs failed (info {info})")
    return np.asarray(out)
