"""What the study concludes: coordinated, noncoordinated, neither or undecided (docs/verdict.md).

The rule is fixed in advance and the same for every dataset. Its scores are per trial and
model: the mean over a set of joints of the RMS error of the time-normalised path [deg].

1. **Does a model explain the paths?** On the manual subsystem's nine joints (q1-qm9), the ones
   both models predict from the same task (the non-coordinated model's neck and head come from
   a separate simulation), each model's path is scored against a baseline that is
   neither model: a minimum-jerk path in joint space from the same start posture to the model's
   own end posture. The two share every end-posture error, so what is left is the path's shape,
   which is what a task-space law claims to predict. Per subject, the ratio of the model's score
   to its baseline's; over subjects, the geometric mean and its two-sided ``1 - 2 alpha``
   interval (a one-sided ``1 - alpha`` bound each way). The model *explains* the paths when the
   interval lies wholly below ``1 - margin`` (its paths beat a joint-space path by more than the
   margin), *fails* when wholly above it, and is *unclear* otherwise.
2. **Which model?** On the shared joints (q1-q3, the torso), the only ones both subsystems
   drive: whether the visual task moves them through the null space of the hand's task
   (coordinated) or not (non-coordinated) is the hypothesis. A paired t-test over subjects on
   the two models' per-subject scores.

Verdict: ``coordinated`` or ``noncoordinated`` when that model is significantly better (p <
alpha) and explains the paths; ``neither`` when the better one (or, with no significant
difference, both) fails; ``undecided`` otherwise, with the number of subjects that would give
80 % power for the difference observed.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.evaluate import normalise_time
from mocapik.joints import JOINT_IDS, MANUAL, SHARED
from mocapik.measured import MeasuredTrials
from mocapik.measured_store import Measured
from mocapik.sim_store import Simulation, parts
from mocapik.simulation import SimulatedTrials
from mocapik.stats.distributions import t_ppf, t_sf
from mocapik.trajectories import minimum_jerk
from mocapik.verdict_params import VerdictParams

FloatArray = NDArray[np.float64]

VERDICTS = ("coordinated", "noncoordinated", "neither", "undecided")
CANDIDATES = ("coordinated", "noncoordinated")
PATH_JOINTS = tuple(JOINT_IDS[j] for j in MANUAL)
COMPARED_JOINTS = tuple(JOINT_IDS[j] for j in SHARED)
SCORE_COLUMNS = ("subject_id", "trial_id", "coordinated_deg", "noncoordinated_deg",
                 "coordinated_joint_space_deg", "noncoordinated_joint_space_deg",
                 "coordinated_shared_deg", "noncoordinated_shared_deg")  # fmt: skip
POWER = 0.8  # the power the "what would decide it" figure is for


def path_scores(measured: Measured, sim: Simulation,
                keep: NDArray[np.bool_]) -> pd.DataFrame:  # fmt: skip
    """Per trial (those ``keep`` marks): each model's scores, and its baseline's [deg].

    ``<model>_deg`` over the manual joints, ``<model>_joint_space_deg`` its baseline's,
    ``<model>_shared_deg`` over the shared joints. The noncoordinated model's manual joints are
    the manual model's (data_schema/contract.json). ``sim`` in memory or stored, read a run of
    trials at a time.
    """
    runs = [_scores(measured.part(a, b), part) for a, b, part in parts(sim)]
    score, base, shared = (np.concatenate([r[k] for r in runs], axis=1) for k in range(3))
    table = measured.table
    return pd.DataFrame({
        "subject_id": table["subject_id"].to_numpy(), "trial_id": table["trial_id"].to_numpy(),
        "coordinated_deg": score[0], "noncoordinated_deg": score[1],
        "coordinated_joint_space_deg": base[0], "noncoordinated_joint_space_deg": base[1],
        "coordinated_shared_deg": shared[0], "noncoordinated_shared_deg": shared[1],
    })[keep].reset_index(drop=True)  # fmt: skip


def _scores(measured: MeasuredTrials, sim: SimulatedTrials) -> tuple[FloatArray, ...]:
    """Each (2, n): the coordinated and manual models' scores, baselines and shared scores."""
    models = list(sim.models)
    table = measured.table
    onset_index = table["onset_index"].to_numpy(np.int64)
    lengths = table["offset_index"].to_numpy(np.int64) - onset_index + 1
    onset = measured.trial_start[:-1] + onset_index
    cols = list(MANUAL)
    chosen = [models.index("coordinated"), models.index("manual")]
    score, base, shared = np.empty((3, 2, len(table)))
    in_shared = [cols.index(j) for j in SHARED]
    for k in np.unique(lengths):
        group = np.flatnonzero(lengths == k)
        meas = measured.q_rad[onset[group, None] + np.arange(k)][..., cols]  # (g, k, 9)
        pred = sim.q_rad[np.ix_(np.array(chosen), group, np.arange(k), np.array(cols))]
        joint_space = minimum_jerk(meas[None, :, 0], pred[:, :, -1], int(k))
        target = normalise_time(meas)[None]
        error = normalise_time(pred) - target
        score[:, group] = _mean_rms(error)
        shared[:, group] = _mean_rms(error[..., in_shared])
        base[:, group] = _mean_rms(normalise_time(joint_space) - target)
    return score, base, shared


def _mean_rms(diff: FloatArray) -> FloatArray:
    """(..., g, T, J) differences [rad] -> (..., g) the mean over joints of each RMS [deg]."""
    return np.asarray(np.rad2deg(np.sqrt(np.mean(diff**2, axis=-2)).mean(axis=-1)))


def decide(scores: pd.DataFrame, params: VerdictParams | None = None) -> pd.DataFrame:
    """``tables/verdict.csv``: one row, the verdict, every figure the rule used, and why."""
    params = params or VerdictParams()
    subj = scores.groupby("subject_id", sort=True)[list(SCORE_COLUMNS[2:])].mean()
    n = len(subj)
    row: dict[str, object] = {"verdict": "undecided", "reason": "",
                              "n_subjects": n, "n_trials": len(scores)}  # fmt: skip
    if n < 2:
        row["reason"] = (f"{n} subject(s): the rule compares models over subjects and needs at "
                         "least 2 (more for any power)")  # fmt: skip
        return _row(row, params)
    paths = {m: _path_ratio(subj[f"{m}_deg"], subj[f"{m}_joint_space_deg"], params)
             for m in CANDIDATES}  # fmt: skip
    diff = (subj["coordinated_shared_deg"] - subj["noncoordinated_shared_deg"]).to_numpy()
    p = _paired_p(diff)
    better = "coordinated" if diff.mean() < 0 else "noncoordinated"
    for m in CANDIDATES:
        row[f"{m}_rms_deg"] = float(subj[f"{m}_deg"].mean())
        row[f"{m}_shared_rms_deg"] = float(subj[f"{m}_shared_deg"].mean())
        row[f"{m}_path_ratio"], row[f"{m}_path_ratio_low"], row[f"{m}_path_ratio_high"], \
            row[f"{m}_paths"] = paths[m]  # fmt: skip
    row["p_models"] = p
    row["better"] = better
    row["verdict"], row["reason"] = _rule(better, p, paths, diff, params)
    return _row(row, params)


def unavailable(reason: str, params: VerdictParams | None = None) -> pd.DataFrame:
    """The verdict row of a dataset the rule cannot judge (``undecided``, with ``reason``)."""
    return _row({"verdict": "undecided", "reason": reason, "n_subjects": 0, "n_trials": 0},
                params or VerdictParams())  # fmt: skip


def _row(row: dict[str, object], params: VerdictParams) -> pd.DataFrame:
    row.update({"alpha": params.alpha, "margin": params.margin,
                "path_joints": " ".join(PATH_JOINTS),
                "compared_joints": " ".join(COMPARED_JOINTS)})  # fmt: skip
    return pd.DataFrame([row])


def _path_ratio(model: pd.Series, baseline: pd.Series,
                params: VerdictParams) -> tuple[float, float, float, str]:  # fmt: skip
    """Geometric mean ratio over subjects, its ``1 - 2 alpha`` interval, and what it says."""
    logs = np.log(model.to_numpy() / baseline.to_numpy())
    mean = float(logs.mean())
    half = float(t_ppf(1.0 - params.alpha, len(logs) - 1) * logs.std(ddof=1)
                 / np.sqrt(len(logs)))  # fmt: skip
    low, high = np.exp(mean - half), np.exp(mean + half)
    bound = 1.0 - params.margin
    says = "explains" if high < bound else "fails" if low > bound else "unclear"
    return float(np.exp(mean)), float(low), float(high), says


def _paired_p(diff: FloatArray) -> float:
    sd = diff.std(ddof=1)
    if sd == 0.0:
        return 0.0 if diff.mean() != 0.0 else 1.0
    t = diff.mean() / (sd / np.sqrt(len(diff)))
    return 2.0 * t_sf(abs(t), len(diff) - 1)


def subjects_for_power(diff: FloatArray, alpha: float, power: float = POWER) -> int | None:
    """Subjects a paired t-test needs for ``power`` at the effect ``diff`` shows (None: none)."""
    from scipy import stats  # the noncentral t: only where the verdict is undecided

    sd = diff.std(ddof=1)
    if len(diff) < 2 or sd == 0.0 or diff.mean() == 0.0:
        return None
    effect = abs(diff.mean()) / sd
    for n in range(2, 10_001):
        df = n - 1
        crit = t_ppf(1.0 - alpha / 2.0, df)
        if stats.nct.sf(crit, df, effect * np.sqrt(n)) >= power:
            return n
    return None


def _rule(better: str, p: float, paths: dict[str, tuple[float, float, float, str]],
          diff: FloatArray, params: VerdictParams) -> tuple[str, str]:  # fmt: skip
    said = {m: paths[m][3] for m in CANDIDATES}
    ratio = {m: f"{m} {paths[m][0]:.2f} [{paths[m][1]:.2f}, {paths[m][2]:.2f}]"
             for m in CANDIDATES}  # fmt: skip
    bound = f"{1.0 - params.margin:.2f}"
    other = "noncoordinated" if better == "coordinated" else "coordinated"
    if p < params.alpha:
        head = (f"the {better} model predicts the torso's paths better than the {other} "
                f"(p = {p:.2g})")  # fmt: skip
        if said[better] == "explains":
            return better, (f"{head}, and its paths beat a joint-space path to the same end "
                            f"posture by more than the margin (ratio {ratio[better]}, below "
                            f"{bound})")  # fmt: skip
        if said[better] == "fails":
            return "neither", (f"{head}, but its paths are no better than a joint-space path to "
                               f"the same end posture (ratio {ratio[better]}, not below "
                               f"{bound}): neither model explains the movements")  # fmt: skip
        return "undecided", (f"{head}, but whether its paths beat a joint-space path by the "
                             f"margin is unclear (ratio {ratio[better]} straddles {bound}): "
                             "more subjects would decide it")  # fmt: skip
    if all(s == "fails" for s in said.values()):
        return "neither", ("neither model's paths beat a joint-space path to the same end "
                           f"posture by the margin (ratios {ratio['coordinated']}; "
                           f"{ratio['noncoordinated']}; not below {bound})")  # fmt: skip
    need = subjects_for_power(diff, params.alpha)
    more = (f"about {need} subjects would give {POWER:.0%} power for the difference observed"
            if need is not None else "no number of subjects would separate them at this "
            "difference")  # fmt: skip
    return "undecided", (f"the two models' errors on the torso's paths do not differ "
                         f"significantly (p = {p:.2g}; ratios {ratio['coordinated']}; "
                         f"{ratio['noncoordinated']}): {more}")  # fmt: skip
