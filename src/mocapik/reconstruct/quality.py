"""Whether a reconstruction can be right: landmark residuals and joints pinned at their limits.

Pure functions on a subject's :class:`~mocapik.reconstruct.solve.Reconstruction`. A trial whose
median landmark residual exceeds ``max_residual_mm`` is set aside (the linkage does not fit
those landmarks: a wrong unit, a landmark copied from another, a time base restarting, a
subject far from the template); a joint at a limit in more than :data:`MAX_SHARE_AT_LIMIT` of
a trial's samples is flagged on that trial (the limits, not the data, decided the angle).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.ingest.problems import Problem
from mocapik.ingest.trial import IngestedTrial
from mocapik.joints import JOINT_IDS, JOINT_NAMES, LANDMARKS
from mocapik.reconstruct.solve import IK_LANDMARKS, Reconstruction

# The solver's active set holds a joint exactly at its bound; this much inside still counts.
LIMIT_TOLERANCE_RAD = 1e-4
MAX_SHARE_AT_LIMIT = 0.05
LIMIT_COLUMNS = ("subject_id", "trial_id", "joint", "name", "share_at_lower",
                 "share_at_upper", "flagged")  # fmt: skip


def limit_shares(q_rad: NDArray[np.float64], trial_start: NDArray[np.int64],
                 limits_rad: NDArray[np.float64]) -> NDArray[np.float64]:  # fmt: skip
    """(n, 14, 2) share of each trial's samples at each joint's lower and upper limit.

    ``q_rad`` (N, 14) [rad], ``trial_start`` (n + 1,), ``limits_rad`` (14, 2) [rad].
    """
    at = np.stack([q_rad <= limits_rad[:, 0] + LIMIT_TOLERANCE_RAD,
                   q_rad >= limits_rad[:, 1] - LIMIT_TOLERANCE_RAD], axis=-1)  # fmt: skip
    counts = np.add.reduceat(at.astype(np.float64), trial_start[:-1], axis=0)
    lengths = np.diff(trial_start).astype(np.float64)
    return counts / np.maximum(lengths, 1.0)[:, None, None]


Assessment = tuple[NDArray[np.bool_], list[Problem], pd.DataFrame]


def assess(trials: list[IngestedTrial], rec: Reconstruction, limits_rad: NDArray[np.float64],
           max_residual_mm: float) -> Assessment:  # fmt: skip
    """Which trials to keep, the problems of those set aside, and the joint-limit table.

    The table (``tables/joint_limits.csv``) has a row per trial and joint: the shares of
    samples at the lower and upper limit, and ``flagged`` where together they exceed
    :data:`MAX_SHARE_AT_LIMIT`.
    """
    if not trials:
        return np.zeros(0, dtype=bool), [], pd.DataFrame(columns=list(LIMIT_COLUMNS))
    shares = limit_shares(rec.q_rad, rec.trial_start, limits_rad)
    flagged = shares.sum(axis=2) > MAX_SHARE_AT_LIMIT
    keep = np.ones(len(trials), dtype=bool)
    problems = []
    for i, trial in enumerate(trials):
        rows = slice(int(rec.trial_start[i]), int(rec.trial_start[i + 1]))
        median = float(np.median(rec.residual_rms_mm[rows]))
        if np.isfinite(median) and median <= max_residual_mm:
            continue
        keep[i] = False
        problems.append(Problem(str(trial.info["file"]), _why(rec, rows, median, shares[i],
                                                              max_residual_mm),
                                subject_id=trial.subject_id, trial_id=trial.trial_id,
                                stage="reconstruct"))  # fmt: skip
    table = pd.DataFrame({
        "subject_id": np.repeat([t.subject_id for t in trials], 14),
        "trial_id": np.repeat([t.trial_id for t in trials], 14),
        "joint": np.tile(JOINT_IDS, len(trials)), "name": np.tile(JOINT_NAMES, len(trials)),
        "share_at_lower": shares[:, :, 0].reshape(-1),
        "share_at_upper": shares[:, :, 1].reshape(-1),
        "flagged": flagged.reshape(-1),
    })  # fmt: skip
    return keep, problems, table


def _why(rec: Reconstruction, rows: slice, median: float, shares: NDArray[np.float64],
         max_residual_mm: float) -> str:  # fmt: skip
    each = rec.residual_landmark_mm[rows].astype(np.float64)
    worst = int(np.nanargmax(np.nanmedian(each, axis=0))) if np.isfinite(each).any() else 0
    text = (f"the linkage does not fit this trial's landmarks: median residual {median:.1f} mm "
            f"(largest {float(np.nanmax(rec.residual_max_mm[rows])):.1f} mm), more than "
            f"reconstruct.max_residual_mm = {max_residual_mm:g}; worst landmark "
            f"{LANDMARKS[IK_LANDMARKS[worst]]} (median {float(np.nanmedian(each[:, worst])):.1f} "
            "mm)")  # fmt: skip
    pinned = [f"{JOINT_NAMES[j]} {100 * shares[j].sum():.0f} %" for j in range(14)
              if shares[j].sum() > MAX_SHARE_AT_LIMIT]  # fmt: skip
    if pinned:
        text += (f"; at a joint limit in a share of the samples: {', '.join(pinned)} (see "
                 "reconstruct.limits)")
    return text
