"""Stage 5b, statistics: the repeated-measures ANOVA per joint and measure, Tables 2 and 3.

Design: within-subject factors coordination (noncoordinated, coordinated) x target height
(eye, low) x eccentricity (the azimuths) x distance, on subject-level cell means (repetitions
averaged). A subject missing any cell of a joint's design (every repetition of a target set
aside) is dropped from that joint's ANOVA, as R's afex does, and the table says so. p values of
effects with more than one degree of freedom are reported Greenhouse-Geisser corrected
(``p_reported``) where the correction exists (n - 1 >= df); Holm's adjustment across the 14
joints is an extra column (:func:`holm`, equal to statsmodels' ``method="holm"``).
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.design_bins import DesignBins
from mocapik.joints import JOINT_IDS, JOINT_NAMES
from mocapik.stats import rm_anova
from mocapik.stats.distributions import t_ppf

FloatArray = NDArray[np.float64]

FACTORS = ("coordination", "height", "eccentricity", "distance")
COORDINATION = ("noncoordinated", "coordinated")
MEASURES = {"rms": "rms_deg", "end_error": "end_error_deg"}
ALPHA = 0.05
# Tables 2 and 3 start with these, in this order (the data contract); more follow.
CONTRACT_COLUMNS = ("joint", "name", "noncoordinated_mean_deg", "noncoordinated_se_deg",
                    "coordinated_mean_deg", "coordinated_se_deg", "p_coordination",
                    "p_coordination_x_height", "p_coordination_x_eccentricity")  # fmt: skip
ANOVA_COLUMNS = (
    "measure", "joint", "name", "effect", "df_effect", "df_error", "ss_effect", "ss_error", "F",
    "p", "eps_gg", "p_gg", "eps_hf", "p_hf", "mauchly_w", "mauchly_p", "partial_eta_sq",
    "generalized_eta_sq", "p_reported", "correction", "p_holm", "n_subjects",
    "subjects_dropped", "levels", "note",
)  # fmt: skip


def holm(p: FloatArray) -> FloatArray:
    """Holm's (1979) step-down adjusted p values, as statsmodels' ``method="holm"`` (tested).

    statsmodels' ``multipletests`` defaults to Holm-Sidak, not Holm. The i-th smallest p
    (0-based) of m times m - i, the running maximum, capped at 1. Written here: statsmodels
    0.15 runs a full garbage collection on every call (50 ms in a run, 0.5 s in a worker whose
    heap is large), 28 calls a run.
    """
    values = np.asarray(p, dtype=np.float64)
    order = np.argsort(values, kind="stable")
    scaled = values[order] * (len(values) - np.arange(len(values)))
    adjusted = np.empty_like(values)
    adjusted[order] = np.minimum(np.maximum.accumulate(scaled), 1.0)
    return adjusted


def binned(errors: pd.DataFrame, bins: DesignBins) -> pd.DataFrame:
    """``errors`` with azimuth and distance replaced by their bins' midpoints (if binned).

    A trial outside every bin is left out (it is in no level of the design).
    """
    out = errors
    for column, edges in (("target_azimuth_deg", bins.eccentricity_bins_deg),
                          ("target_distance_cm", bins.distance_bins_cm)):  # fmt: skip
        if not edges:
            continue
        e = np.asarray(edges, dtype=np.float64)
        values = out[column].to_numpy(np.float64)
        k = np.searchsorted(e, values, side="right") - 1
        k[values == e[-1]] = len(e) - 2  # the last bin includes its upper edge
        inside = (k >= 0) & (k < len(e) - 1)
        out = out[inside].copy()
        out[column] = 0.5 * (e[k[inside]] + e[k[inside] + 1])
    return out


def cell_means(errors: pd.DataFrame, joint: str, column: str) -> tuple[FloatArray, list[str],
                                                                        list[str]]:  # fmt: skip
    """Subject cell means (n, 2, 2, k_ecc, k_dist), kept subjects, dropped subjects."""
    return _cells_of(_design_means(errors, column), errors, joint)


def _design_means(errors: pd.DataFrame, column: str) -> pd.Series:
    sel = errors[errors["model"].isin(COORDINATION)]
    return sel.groupby(["joint", "subject_id", "model", "target_height", "target_azimuth_deg",
                        "target_distance_cm"])[column].mean()  # fmt: skip


def _cells_of(means: pd.Series, errors: pd.DataFrame,
              joint: str) -> tuple[FloatArray, list[str], list[str]]:  # fmt: skip
    present = set(errors["target_height"].unique())
    heights = [h for h in ("eye", "low") if h in present]
    az = sorted(errors["target_azimuth_deg"].unique())
    dist = sorted(errors["target_distance_cm"].unique())
    subjects = sorted(errors["subject_id"].unique())
    index = pd.MultiIndex.from_product([[joint], subjects, COORDINATION, heights, az, dist])
    y = means.reindex(index).to_numpy().reshape(len(subjects), 2, len(heights), len(az),
                                                len(dist))  # fmt: skip
    complete = np.all(np.isfinite(y.reshape(len(subjects), -1)), axis=1)
    kept = [s for s, ok in zip(subjects, complete, strict=True) if ok]
    dropped = [s for s, ok in zip(subjects, complete, strict=True) if not ok]
    return y[complete], kept, dropped


def _factors_present(y: FloatArray, errors: pd.DataFrame) -> tuple[tuple[str, ...], FloatArray,
                                                                   str]:  # fmt: skip
    """The design's factors with two or more levels, the cell means over them, and a note.

    The note names the factors dropped for having one level (and that level).
    """
    keep = [k for k in range(len(FACTORS)) if y.shape[k + 1] > 1]
    levels = {"height": "target_height", "eccentricity": "target_azimuth_deg",
              "distance": "target_distance_cm"}  # fmt: skip
    gone = [f"{FACTORS[k]} ({errors[levels[FACTORS[k]]].iloc[0]})"
            for k in range(len(FACTORS)) if k not in keep]  # fmt: skip
    squeezed = y.reshape((y.shape[0], *(y.shape[k + 1] for k in keep)))
    note = f"factor(s) with one level dropped from the design: {', '.join(gone)}" if gone else ""
    return tuple(FACTORS[k] for k in keep), squeezed, note


DESIGN_COLUMNS = ("target_height", "target_azimuth_deg", "target_distance_cm")


def design_gaps(errors: pd.DataFrame) -> str:
    """The factor levels not every subject has (they drop subjects from the ANOVA), or "".

    A level only some subjects hold (an azimuth label off the grid, 47 beside 45) leaves
    every subject without it incomplete: this says which level, held by whom.
    """
    sel = errors[errors["model"].isin(COORDINATION)]
    n = sel["subject_id"].nunique()
    gaps = []
    for column in DESIGN_COLUMNS:
        holders = sel.groupby(column)["subject_id"].unique()
        for level, who in holders.items():
            if len(who) < n:
                names = ", ".join(sorted(map(str, who))[:4]) + (", ..." if len(who) > 4 else "")
                label = f"{level:g}" if isinstance(level, (int, float)) else str(level)
                gaps.append(f"{column} = {label} is held by {len(who)} of {n} subjects "
                            f"({names})")
    if not gaps:
        return ""
    return ("; ".join(gaps) + ": a subject without every level drops out of the ANOVA; correct "
            "the label in trials.csv, or bin the targets (statistics.eccentricity_bins_deg, "
            "statistics.distance_bins_cm)")


def anova_table(errors: pd.DataFrame) -> pd.DataFrame:
    """``tables/anova.csv``: every effect, per measure and joint."""
    rows = []
    for measure, column in MEASURES.items():
        means = _design_means(errors, column)
        for j, joint in enumerate(JOINT_IDS):
            y, kept, dropped = _cells_of(means, errors, joint)
            base: dict[str, object] = {"measure": measure, "joint": joint, "name": JOINT_NAMES[j],
                    "n_subjects": len(kept), "subjects_dropped": " ".join(dropped)}  # fmt: skip
            if len(kept) < 2:
                rows.append({**base, "effect": "", "note": "fewer than 2 complete subjects"})
                continue
            factors, y, single = _factors_present(y, errors)
            base["levels"] = " x ".join(f"{f} {n}" for f, n in zip(factors, y.shape[1:],
                                                                 strict=True))  # fmt: skip
            for eff in rm_anova(y, factors):
                corrected = eff.df_effect > 1 and np.isfinite(eff.p_gg)
                note = "" if eff.df_effect == 1 or corrected else (
                    "no sphericity correction: needs n - 1 >= df")  # fmt: skip
                note = "; ".join(n for n in (eff.note or note, single) if n)
                if dropped:
                    note = (
                        note + "; " if note else ""
                    ) + f"dropped (missing cells): {' '.join(dropped)}"
                rows.append({
                    **base, "effect": eff.effect, "df_effect": eff.df_effect,
                    "df_error": eff.df_error, "ss_effect": eff.ss_effect,
                    "ss_error": eff.ss_error, "F": eff.f, "p": eff.p, "eps_gg": eff.eps_gg,
                    "p_gg": eff.p_gg, "eps_hf": eff.eps_hf, "p_hf": eff.p_hf,
                    "mauchly_w": eff.mauchly_w, "mauchly_p": eff.mauchly_p,
                    "partial_eta_sq": eff.partial_eta_sq,
                    "generalized_eta_sq": eff.generalized_eta_sq,
                    "p_reported": eff.p_gg if corrected else eff.p,
                    "correction": "GG" if corrected else "none", "note": note,
                })  # fmt: skip
    table = pd.DataFrame(rows).reindex(columns=ANOVA_COLUMNS)
    table["p_holm"] = np.nan
    valid = table["effect"].fillna("").ne("") & table["p_reported"].notna()
    for _, idx in table[valid].groupby(["measure", "effect"]).groups.items():
        table.loc[idx, "p_holm"] = holm(table.loc[idx, "p_reported"].to_numpy(np.float64))
    return table


def paper_table(errors: pd.DataFrame, anova: pd.DataFrame, measure: str) -> pd.DataFrame:
    """Table 2 (``measure="rms"``) or Table 3 (``"end_error"``) of the data contract.

    Means and standard errors [deg] over subjects of each subject's mean over trials; the
    mean paired difference (coordinated - non-coordinated) over subjects with its 95 %
    confidence interval (t, n - 1 df); the coordination effect's p values (GG-corrected where
    that applies, and Holm-adjusted over the 14 joints) and effect sizes.

    The paper's rule decides ``significance``: ``improvement`` where the coordinated model is
    better (a smaller error: RMS, or the absolute mean signed end error) with Holm p < 0.05,
    ``worsening`` where it is worse with Holm p < 0.05, else empty; ``significant`` is True
    for an improvement only.
    """
    column = MEASURES[measure]
    subject_means = (errors[errors["model"].isin(COORDINATION)]
                     .groupby(["joint", "model", "subject_id"])[column].mean())  # fmt: skip
    rows = []
    for j, joint in enumerate(JOINT_IDS):
        row: dict[str, object] = {"joint": joint, "name": JOINT_NAMES[j]}
        for model in COORDINATION:
            values = subject_means.loc[(joint, model)].to_numpy()
            row[f"{model}_mean_deg"] = float(values.mean())
            row[f"{model}_se_deg"] = (
                float(values.std(ddof=1) / np.sqrt(len(values))) if len(values) > 1 else np.nan
            )
        row.update(_paired_difference(subject_means.loc[(joint, "coordinated")]
                                      - subject_means.loc[(joint, "noncoordinated")]))
        mine = anova[(anova["measure"] == measure) & (anova["joint"] == joint)]
        effects = (("coordination", "p_coordination"),
                   ("coordination:height", "p_coordination_x_height"),
                   ("coordination:eccentricity", "p_coordination_x_eccentricity"))  # fmt: skip
        for column_of_p in ("p_reported", "p_holm"):
            for effect, key in effects:
                hit = mine[mine["effect"] == effect]
                name = key if column_of_p == "p_reported" else f"{key}_holm"
                row[name] = float(hit[column_of_p].iloc[0]) if len(hit) else np.nan
        coord = mine[mine["effect"] == "coordination"]
        for size in ("partial_eta_sq", "generalized_eta_sq"):
            row[f"{size}_coordination"] = float(coord[size].iloc[0]) if len(coord) else np.nan
        row["n_subjects"] = int(mine["n_subjects"].iloc[0]) if len(mine) else 0
        row["significance"] = _significance(row, measure)
        row["significant"] = row["significance"] == "improvement"
        row["note"] = str(coord["note"].iloc[0]) if len(coord) and pd.notna(
            coord["note"].iloc[0]) else ""  # fmt: skip
        rows.append(row)
    frame = pd.DataFrame(rows)
    return frame[[*CONTRACT_COLUMNS, *(c for c in frame.columns if c not in CONTRACT_COLUMNS)]]


def subject_differences(errors: pd.DataFrame) -> pd.DataFrame:
    """``tables/paired_differences.csv``: coordinated minus non-coordinated, per subject.

    Per measure, joint and subject: each model's mean error over the subject's trials and
    their difference [deg] (what Tables 2 and 3 average).
    """
    rows = []
    sel = errors[errors["model"].isin(COORDINATION)]
    for measure, column in MEASURES.items():
        means = sel.groupby(["joint", "subject_id", "model"])[column].mean().unstack("model")
        for (joint, sid), row in means.iterrows():
            rows.append({"measure": measure, "joint": joint,
                         "name": JOINT_NAMES[JOINT_IDS.index(str(joint))], "subject_id": sid,
                         "noncoordinated_deg": float(row["noncoordinated"]),
                         "coordinated_deg": float(row["coordinated"]),
                         "difference_deg": float(row["coordinated"] - row["noncoordinated"])})
    frame = pd.DataFrame(rows, columns=["measure", "joint", "name", "subject_id",
                                        "noncoordinated_deg", "coordinated_deg",
                                        "difference_deg"])  # fmt: skip
    order = {j: k for k, j in enumerate(JOINT_IDS)}
    return frame.sort_values(["measure", "joint", "subject_id"], key=lambda c: c.map(order)
                             if c.name == "joint" else c, kind="stable").reset_index(drop=True)


def _paired_difference(diff: pd.Series) -> dict[str, float]:
    """Mean paired difference over subjects [deg] and its 95 % confidence interval."""
    values = diff.dropna().to_numpy(np.float64)
    n = len(values)
    mean = float(values.mean()) if n else np.nan
    half = (float(t_ppf(0.975, n - 1) * values.std(ddof=1) / np.sqrt(n))
            if n > 1 else np.nan)  # fmt: skip
    return {"difference_mean_deg": mean, "difference_ci_low_deg": mean - half,
            "difference_ci_high_deg": mean + half}  # fmt: skip


def _significance(row: dict[str, object], measure: str) -> str:
    p = float(row["p_coordination_holm"])  # type: ignore[arg-type]
    if not (np.isfinite(p) and p < ALPHA):
        return ""
    coord = float(row["coordinated_mean_deg"])  # type: ignore[arg-type]
    non = float(row["noncoordinated_mean_deg"])  # type: ignore[arg-type]
    better = abs(coord) < abs(non) if measure == "end_error" else coord < non
    return "improvement" if better else "worsening"


def mixed_model_sensitivity(errors: pd.DataFrame, anova: pd.DataFrame) -> pd.DataFrame:
    """A sensitivity analysis where the ANOVA dropped subjects (missing cells); not primary.

    For each measure and joint whose ANOVA dropped a subject, a linear mixed model (statsmodels
    MixedLM, random intercept per subject) of the subject cell means of every subject, with
    fixed effects coordination x height + eccentricity + distance; the Wald test of the
    coordination effect. A random-intercept model is anti-conservative for this design (it
    ignores the subject x condition variance the ANOVA's error terms hold), so these p values
    are a check, labelled as such, never the result.
    """
    rows = []
    affected = anova[anova["subjects_dropped"].fillna("").ne("")][["measure", "joint"]]
    for measure, joint in affected.drop_duplicates().itertuples(index=False):
        import statsmodels.formula.api as smf  # 0.25 s to import: only when there is a model
        column = MEASURES[str(measure)]
        sel = errors[(errors["joint"] == joint) & errors["model"].isin(COORDINATION)]
        cells = (sel.groupby(["subject_id", "model", "target_height", "target_azimuth_deg",
                              "target_distance_cm"], as_index=False)[column].mean())  # fmt: skip
        cells = cells.rename(columns={column: "y"})
        cells["coordinated"] = (cells["model"] == "coordinated").astype(float)
        model = smf.mixedlm("y ~ coordinated * C(target_height) + C(target_azimuth_deg) + "
                            "C(target_distance_cm)", cells, groups=cells["subject_id"])  # fmt: skip
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                fit = model.fit(reml=True, method="lbfgs")
            est, p = float(fit.params["coordinated"]), float(fit.pvalues["coordinated"])
            note = "sensitivity analysis (random intercept; anti-conservative), not the result"
            if caught:
                note += f"; optimiser: {str(caught[0].message)[:80]}"
        except (ValueError, np.linalg.LinAlgError) as exc:
            est, p, note = np.nan, np.nan, f"MixedLM failed: {exc}"
        rows.append({"measure": measure, "joint": joint, "effect": "coordination",
                     "estimate_deg": est, "p": p, "n_subjects": int(cells["subject_id"].nunique()),
                     "note": note})  # fmt: skip
    if not rows:
        rows.append({"measure": "", "joint": "", "effect": "", "estimate_deg": np.nan,
                     "p": np.nan, "n_subjects": np.nan,
                     "note": "not needed: no joint's ANOVA dropped a subject (every subject had "
                             "every cell), so the ANOVA is the whole analysis"})  # fmt: skip
    return pd.DataFrame(rows, columns=["measure", "joint", "effect", "estimate_deg", "p",
                                       "n_subjects", "note"])  # fmt: skip


MANUAL_ONLY_NOTE = ("no head sensor: the manual model alone (the visual and coordinated models "
                    "steer the head, which was not tracked); no coordination test")


def manual_only_tables(errors: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame,
                                                      int, pd.DataFrame, pd.DataFrame]:  # fmt: skip
    """The statistics of a run without a head sensor: descriptive Tables 2 and 3.

    The manual model's error per joint (mean and standard error over subjects of each
    subject's mean) in the non-coordinated columns, the coordinated columns and every p value
    NaN, the reason in ``note``; an empty ANOVA and sensitivity table; no paired differences.
    Returns what :class:`~mocapik.pipeline.stages.StatisticsResult` holds, in its order.
    """
    tables = []
    manual = errors[errors["model"] == "manual"]
    for column in MEASURES.values():
        means = manual.groupby(["joint", "subject_id"])[column].mean()
        rows = []
        for j, joint in enumerate(JOINT_IDS):
            values = means.xs(joint).to_numpy() if joint in set(manual["joint"]) else np.empty(0)
            rows.append({
                "joint": joint, "name": JOINT_NAMES[j],
                "noncoordinated_mean_deg": float(values.mean()) if len(values) else np.nan,
                "noncoordinated_se_deg": float(values.std(ddof=1) / np.sqrt(len(values)))
                if len(values) > 1 else np.nan,
                "coordinated_mean_deg": np.nan, "coordinated_se_deg": np.nan,
                "p_coordination": np.nan, "p_coordination_x_height": np.nan,
                "p_coordination_x_eccentricity": np.nan, "n_subjects": len(values),
                "significance": "", "significant": False,
                "note": MANUAL_ONLY_NOTE if len(values) else
                MANUAL_ONLY_NOTE + "; the manual model does not move this joint",
            })  # fmt: skip
        tables.append(pd.DataFrame(rows))
    anova = pd.DataFrame(columns=list(ANOVA_COLUMNS))
    sensitivity = pd.DataFrame({"note": [MANUAL_ONLY_NOTE]})
    n_trials = int(errors[["subject_id", "trial_id"]].drop_duplicates().shape[0])
    return anova, tables[0], tables[1], n_trials, sensitivity, pd.DataFrame()
