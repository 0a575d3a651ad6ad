"""L's heading from the reaches themselves: where the fingertip went, and the listed targets.

A folder's targets.csv gives each reach's target in ``L``; the fingertip's marker reaches it in
the lab frame. The turn about the (known) up axis that carries the reaches' ends onto their
targets is L's heading, found to a fraction of a degree where the targets spread over tens of
centimetres: a head's markers give it to a few degrees only (a head's asymmetry). ``mocapik
init`` takes L's heading from it; ``mocapik check`` compares it with the dataset's L
(:func:`turn_from_targets_deg`). Pure functions on positions [m].
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
# A marker on the (right) fingertip, by its label: upper case, without '_', '-', ' ' or '.'.
FINGERTIP_MARKERS = ("FT", "RFIN", "FIN", "RFT", "RFINGER", "FINGER", "RFINGERTIP", "FINGERTIP",
                     "RIF", "RINDEX", "RINDEXTIP", "INDEXTIP")  # fmt: skip
MIN_REACHES = 3
MIN_SPREAD_M = 0.1  # the targets' horizontal RMS distance from their centroid
MAX_FIT_RMS_M = 0.05  # a fit worse than this: the targets are not in L, or not in metres
AT_START_S = 0.2  # the fingertip's start: its median over the file's first frames


def horizontal_axis(up: FloatArray) -> FloatArray:
    """The first lab axis (3,) across ``up`` (unit, in the lab): headings are measured from it."""
    return np.asarray(np.eye(3)[next(k for k in range(3) if abs(up[k]) < 0.5)])


def fingertip_label(labels: list[str]) -> str | None:
    """The first of ``labels`` naming a fingertip marker (:data:`FINGERTIP_MARKERS`), or None."""
    def key(label: str) -> str:
        return "".join(c for c in label.upper() if c not in "_- .")

    named = {key(label): label for label in reversed(labels)}  # the first of each spelling
    return next((named[m] for m in FINGERTIP_MARKERS if m in named), None)


def reach_end(fingertip_m: FloatArray, rate_hz: float) -> FloatArray | None:
    """Where a reach went: the fingertip's position (3,) farthest from its start, or None.

    ``fingertip_m`` (T, 3) [m], NaN where unseen. The start is its median over the first
    :data:`AT_START_S`; the end the median of the 5 frames about the farthest one, so a
    reach that returns home and one that holds at the target both give the target.
    """
    first = fingertip_m[: max(2, int(AT_START_S * rate_hz))]
    seen = np.isfinite(fingertip_m).all(axis=1)
    if not np.isfinite(first).all(axis=1).any() or not seen.any():
        return None
    start = np.nanmedian(first, axis=0)
    far = np.where(seen, np.linalg.norm(np.nan_to_num(fingertip_m) - start, axis=1), -1.0)
    k = int(np.argmax(far))
    return np.asarray(np.nanmedian(fingertip_m[max(0, k - 2):k + 3], axis=0))


def heading_from_targets(ends_lab_m: FloatArray, targets_l_m: FloatArray,
                         up: FloatArray) -> tuple[FloatArray, float] | None:  # fmt: skip
    """L's forward in the lab (unit, square to ``up``) carrying reach ends onto their targets.

    ``ends_lab_m`` (n, 3): the reaches' ends in the lab [m]; ``targets_l_m`` (n, 3): their
    targets in ``L`` [m]; ``up`` (3,): L's z in the lab (unit). The turn about ``up`` and the
    shift that fit them best in least squares (2-D Kabsch on the horizontal parts); returns it
    with the fit's RMS distance [m], or None with fewer than :data:`MIN_REACHES` reaches or
    targets spread less than :data:`MIN_SPREAD_M` (the heading is then not fixed).
    """
    keep = np.isfinite(ends_lab_m).all(axis=1) & np.isfinite(targets_l_m).all(axis=1)
    ends, targets = ends_lab_m[keep], targets_l_m[keep]
    if len(ends) < MIN_REACHES:
        return None
    across = horizontal_axis(up)
    e1 = across - (across @ up) * up
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    lab = np.stack([ends @ e1, ends @ e2], axis=1)
    lab_c, target_c = lab - lab.mean(axis=0), targets[:, :2] - targets[:, :2].mean(axis=0)
    if np.sqrt(np.mean(np.sum(target_c**2, axis=1))) < MIN_SPREAD_M:
        return None
    h = lab_c.T @ target_c
    theta = float(np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1]))
    c, s = np.cos(theta), np.sin(theta)
    turned = lab_c @ np.array([[c, s], [-s, c]])  # each row R(theta) @ p
    height = ends @ up - targets[:, 2]
    miss = np.sum((turned - target_c) ** 2, axis=1) + (height - height.mean()) ** 2
    forward = c * e1 - s * e2  # L's x: p_L,x = c (p . e1) - s (p . e2)
    return forward, float(np.sqrt(np.mean(miss)))


def turn_from_targets_deg(ends_l_m: FloatArray,
                          targets_l_m: FloatArray) -> tuple[float, float] | None:  # fmt: skip
    """How far [deg] L must turn about its z to carry the reaches' ends onto their targets.

    ``ends_l_m``, ``targets_l_m`` (n, 3) [m], both in ``L``: the fingertip where each reach
    ended, and its listed target. Positive: counter-clockwise seen from above. Returns it with
    the fit's RMS distance [m], or None where :func:`heading_from_targets` fixes no heading.
    A dataset whose ``[transmitter].rotation`` is right gives a fraction of a degree.
    """
    fit = heading_from_targets(ends_l_m, targets_l_m, np.array([0.0, 0.0, 1.0]))
    if fit is None:
        return None
    forward, rms = fit
    return float(np.degrees(np.arctan2(-forward[1], forward[0]))), rms
