"""The stages as records (:data:`STAGES`): each one's compute, outputs, problems and counts.

Each compute is a function of a :class:`~mocapik.pipeline.record.StageContext` returning a
picklable result (the cache stores it); each stage's ``outputs`` turn results into the files
of the data contract (data_schema/contract.json).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mocapik.errors import MocapikError
from mocapik.ingest.problems import nothing_to_reconstruct
from mocapik.pipeline.config import Config, StageParams
from mocapik.pipeline.record import Getter, Output, Stage, StageContext

if TYPE_CHECKING:  # the stages' modules load where they run: a cached rerun needs none
    import pandas as pd

    from mocapik.design_bins import DesignBins
    from mocapik.ingest.load import IngestManifest
    from mocapik.ingest.problems import Problem
    from mocapik.measured_store import Measured
    from mocapik.pipeline.record import TaskMap
    from mocapik.pipeline.subjects import SubjectOutcome
    from mocapik.sim_store import StoredSimulation
    from mocapik.verdict_params import VerdictParams
    from mocapik.weights import SpeedModel


def _no_table() -> pd.DataFrame:
    """An empty table (pandas loads with the stage that makes one, not with the runner)."""
    import pandas as pd

    return pd.DataFrame()


@dataclass(frozen=True, eq=False)
class ReconstructResult:
    """Measured trials for later stages (``joint_angles.parquet`` is written from them).

    Attributes:
        measured: the trials that passed the quality gate.
        dataset_name, n_subjects: for the report.
        problems: the trials the quality gate set aside.
        joint_limits: ``tables/joint_limits.csv``.
        head_tracked: whether a sensor is on the head (the visual models need it).
    """

    measured: Measured
    dataset_name: str
    n_subjects: int
    problems: list[Problem] = field(default_factory=list)
    joint_limits: pd.DataFrame = field(default_factory=_no_table)
    head_tracked: bool = True

    @cached_property
    def reaches(self) -> Measured:
        """The trials with a target, the ones the later stages model (the others: angles only)."""
        from mocapik.measured import has_target

        return self.measured.select(has_target(self.measured.table))

    def with_folder(self, folder: Path) -> ReconstructResult:
        """The result with its trials' files found in ``folder`` (where the cache keeps them)."""
        from mocapik.measured_store import StoredMeasured

        if not isinstance(self.measured, StoredMeasured):
            return self
        return replace(self, measured=self.measured.with_folder(folder))


@dataclass(frozen=True, eq=False)
class WeightsResult:
    """The speed regression, each trial's W and the two weight tables."""

    model: SpeedModel
    weights: np.ndarray
    visual_table: pd.DataFrame
    manual_table: pd.DataFrame
    manual_fit: pd.DataFrame = field(default_factory=_no_table)


@dataclass(frozen=True, eq=False)
class SimulateResult:
    """Simulated trials and their flags (``simulated.parquet`` is written from them).

    The angles are in the stage's cache folder, a run of trials per file.
    """

    sim: StoredSimulation
    flags: pd.DataFrame
    problems: list[Problem] = field(default_factory=list)

    def with_folder(self, folder: Path) -> SimulateResult:
        """The result with its files found in ``folder`` (where the cache keeps them now)."""
        return replace(self, sim=self.sim.with_folder(folder))


@dataclass(frozen=True, eq=False)
class StatisticsResult:
    """The ANOVA table and the paper's Tables 2 and 3."""

    anova: pd.DataFrame
    table2: pd.DataFrame
    table3: pd.DataFrame
    n_trials_used: int
    sensitivity: pd.DataFrame
    differences: pd.DataFrame = field(default_factory=_no_table)
    design_note: str = ""  # the factor levels that dropped subjects from the ANOVA


@dataclass(frozen=True, eq=False)
class VerdictResult:
    """``tables/verdict.csv`` (one row) and the per-trial scores it was decided on."""

    verdict: pd.DataFrame
    scores: pd.DataFrame


def _reconstructed(ing: IngestManifest, outcomes: list[SubjectOutcome]) -> ReconstructResult:
    """The subjects' outcomes as one result (their written trials read in, one at a time)."""
    import pandas as pd

    from mocapik.measured import concat_measured
    from mocapik.measured_store import stored_measured
    from mocapik.reconstruct.quality import LIMIT_COLUMNS

    spec = ing.dataset.spec
    stored = [o.stored for o in outcomes if o.stored is not None]
    measured = (stored_measured(stored, spec.sampling_hz) if stored else
                concat_measured([o.measured for o in outcomes if o.measured is not None],
                                spec.sampling_hz))  # fmt: skip
    tables = [o.joint_limits for o in outcomes
              if o.joint_limits is not None and len(o.joint_limits)]  # fmt: skip
    limits = (pd.concat(tables, ignore_index=True) if tables
              else pd.DataFrame(columns=list(LIMIT_COLUMNS)))  # fmt: skip
    return ReconstructResult(measured, spec.name,
                             len(ing.anthropometry), [p for o in outcomes for p in o.problems],
                             limits, spec.head_observed)  # fmt: skip


def compute_ingest(ctx: StageContext) -> IngestManifest:
    """Stage 1, with stage 2 in the same task per subject when it runs too."""
    from mocapik.pipeline import subjects

    both = ctx.runs("reconstruct")
    ing, parts = subjects.ingest_and_reconstruct(
        ctx.dataset, ctx.folder("ingest"), ctx.params, ctx.tasks, ctx.progress,
        reconstruct_too=both, measured_folder=ctx.folder("reconstruct") if both else None)
    if both:
        ctx.provide("reconstruct", _reconstructed(ing, parts))
    return ing


def compute_reconstruct(ctx: StageContext) -> ReconstructResult:
    """Stage 2 on a cached ingest: one task per subject, its trials read from the cache."""
    from mocapik.pipeline import subjects

    ing: IngestManifest = ctx.get("ingest")
    parts = subjects.reconstruct_ingested(ing, ctx.folder("ingest"), ctx.params, ctx.tasks,
                                          ctx.progress, ctx.folder("reconstruct"))  # fmt: skip
    return _reconstructed(ing, parts)


class NoTargetError(MocapikError):
    """No reconstructed trial has a target: the joint angles are all a run can give."""


def run_weights(rec: ReconstructResult, params: StageParams) -> WeightsResult:
    """Stage 3: the speed regression and each trial's W."""
    import pandas as pd

    if not len(rec.reaches.table):
        raise NoTargetError(
            f"none of the {len(rec.measured.table)} reconstructed trials has a target, so no "
            "model can be run: `mocapik reconstruct` writes their joint angles "
            "(data/joint_angles.parquet) and stops there. To model a reach, give its row in "
            "trials.csv the target (target_x, target_y, target_z in the lab frame, "
            "target_azimuth_deg, target_height, target_distance_cm)")  # fmt: skip

    from mocapik.joints import MANUAL, VISUAL
    from mocapik.weights import (
        fit_speed_model,
        fixed_speed_model,
        trial_weights,
        weights_table,
    )

    both_fixed = params.weights.manual == params.weights.visual == "fixed"
    model = (fixed_speed_model if both_fixed else fit_speed_model)(rec.reaches, params.weights)
    w = trial_weights(rec.reaches, model, params.weights)
    fit_table = pd.DataFrame()
    if params.weights.manual == "fit":
        from mocapik.simulation import movement_batch
        from mocapik.weight_fit import fit_manual_weights, group_weights

        whole = rec.reaches.in_memory()  # the fit simulates every trial at once
        batch = movement_batch(whole, w, params.simulate)
        fits, fit_table = fit_manual_weights(whole, batch, params.simulate)
        for s, idx in rec.reaches.table.groupby("subject_id", sort=True).indices.items():
            w[idx] = group_weights(w[idx], fits[str(s)])
    return WeightsResult(model, w, weights_table(model, tuple(VISUAL)),
                         weights_table(model, tuple(MANUAL)), fit_table)  # fmt: skip


def run_simulate(rec: ReconstructResult, wts: WeightsResult, params: StageParams,
                 folder: Path, threads: int = 1) -> SimulateResult:  # fmt: skip
    """Stage 4; trials a model failed on are reported (stage ``simulate``) and kept flagged.

    The angles are written to ``folder`` a run of trials at a time, so the run never holds
    every trial's at once.
    """
    from mocapik.engine.params import MODELS
    from mocapik.ingest.problems import Problem
    from mocapik.sim_store import store_simulation
    from mocapik.simulation import SimulatedTrials, flag_table, simulate_trials

    # Without a head sensor only the manual model can be run: the others steer the head.
    models = MODELS if rec.head_tracked else ("manual",)

    def simulate_part(a: int, b: int) -> SimulatedTrials:
        return simulate_trials(rec.reaches.part(a, b), wts.weights[a:b],
                               params.simulate, threads=threads, models=models)  # fmt: skip

    sim = store_simulation(len(rec.reaches.table), models, simulate_part, folder)
    flags = flag_table(rec.reaches, sim, params.simulate)
    table = rec.reaches.table
    files = dict(zip(zip(table["subject_id"], table["trial_id"], strict=True), table["file"],
                     strict=True))  # fmt: skip
    problems = []
    for row in flags[flags["failed"]].itertuples(index=False):
        file = files[(row.subject_id, row.trial_id)]
        problems.append(Problem(str(file), f"the {row.model} model failed ({row.flag_names}; "
                                f"largest fingertip error {row.max_fingertip_error_mm:.1f} mm): "
                                "the trial is left out of the statistics",
                                subject_id=row.subject_id,
                                trial_id=row.trial_id, stage="simulate"))  # fmt: skip
    return SimulateResult(sim, flags, problems)


def run_evaluate(rec: ReconstructResult, simr: SimulateResult) -> pd.DataFrame:
    """Stage 5a: trial errors, with a ``failed`` column (any model failed on the trial)."""
    import pandas as pd

    from mocapik.evaluate import trial_errors

    errors = trial_errors(rec.reaches, simr.sim)
    failed = simr.flags.groupby(["subject_id", "trial_id"])["failed"].any()
    key = pd.MultiIndex.from_frame(errors[["subject_id", "trial_id"]])
    errors["failed"] = failed.reindex(key).to_numpy()
    return errors


def run_statistics(errors: pd.DataFrame, bins: DesignBins | None = None) -> StatisticsResult:
    """Stage 5b on the trials no model failed on (numeric factors binned as ``bins`` says)."""
    from mocapik.stats.tables import (
        anova_table,
        binned,
        design_gaps,
        mixed_model_sensitivity,
        paper_table,
        subject_differences,
    )

    used = errors[~errors["failed"]]
    if bins is not None:
        used = binned(used, bins)
    if "coordinated" not in set(used["model"]):  # no head sensor: the manual model alone
        from mocapik.stats.tables import manual_only_tables

        return StatisticsResult(*manual_only_tables(used))
    anova = anova_table(used)
    dropped = anova["subjects_dropped"].fillna("").ne("").any()
    return StatisticsResult(
        anova,
        paper_table(used, anova, "rms"),
        paper_table(used, anova, "end_error"),
        int(used[["subject_id", "trial_id"]].drop_duplicates().shape[0]),
        mixed_model_sensitivity(used, anova),
        subject_differences(used),
        design_gaps(used) if dropped else "",
    )


def run_verdict(rec: ReconstructResult, simr: SimulateResult,
                params: VerdictParams) -> VerdictResult:  # fmt: skip
    """Stage 5c, on the trials no model failed on (as the statistics)."""
    import pandas as pd

    from mocapik.verdict import decide, path_scores, unavailable

    if "coordinated" not in simr.sim.models:
        return VerdictResult(unavailable("no head sensor: only the manual model was run, so "
                                         "coordination cannot be tested", params),
                             pd.DataFrame())  # fmt: skip
    table = rec.reaches.table
    failed = simr.flags.groupby(["subject_id", "trial_id"])["failed"].any()
    key = pd.MultiIndex.from_frame(table[["subject_id", "trial_id"]])
    keep = ~failed.reindex(key).to_numpy(dtype=bool)
    scores = path_scores(rec.reaches, simr.sim, keep)
    return VerdictResult(decide(scores, params), scores)


def flagged_counts(simr: SimulateResult) -> dict[str, dict[str, int]]:
    """Per model: trials flagged with each flag."""
    from mocapik.engine.params import Flag

    out: dict[str, dict[str, int]] = {}
    for model, group in simr.flags.groupby("model", sort=False):
        out[str(model)] = {f.name or "": int(np.sum(group["flags"].to_numpy() & int(f) != 0))
                           for f in Flag}  # fmt: skip
        out[str(model)]["failed"] = int(group["failed"].sum())
    return out


def compute_report(ctx: StageContext) -> bytes:
    """Stage 6: report.html (UTF-8), its figures drawn on this machine's workers."""
    from mocapik.report.html import ReportInputs, render
    from mocapik.report.jobs import draw
    from mocapik.truth import data_source

    rec: ReconstructResult = ctx.get("reconstruct")
    simr: SimulateResult = ctx.get("simulate")
    st: StatisticsResult = ctx.get("statistics")
    ing: IngestManifest = ctx.get("ingest")
    local: TaskMap = ctx.local_tasks
    inputs = ReportInputs(
        dataset_name=rec.dataset_name, n_subjects=rec.n_subjects,
        n_trials_listed=int(ing.dataset.n_trials_listed), measured=rec.reaches,
        quarantine=ctx.quarantine(), errors=ctx.get("evaluate"),
        table2=st.table2, table3=st.table3, anova=st.anova, sensitivity=st.sensitivity,
        simulated=simr.sim, flags=flagged_counts(simr),
        speed_model=ctx.get("weights").model, provenance=ctx.describe(),
        source=data_source(ctx.dataset, rec.measured), repairs=ing.repairs,
        differences=st.differences, calibration=ing.calibration, design_note=st.design_note,
        verdict=ctx.get("verdict").verdict,
    )  # fmt: skip
    return render(inputs, lambda jobs: local(draw, jobs))


def _ingest_counts(get: Getter) -> dict[str, Any]:
    from mocapik.ingest.problems import UNLISTED

    ing: IngestManifest = get("ingest")
    calibrated = ing.calibration.drop_duplicates("subject_id") if len(ing.calibration) else None
    return {"subjects": len(ing.anthropometry), "trials_listed": int(ing.dataset.n_trials_listed),
            "static_trials_listed": int(ing.dataset.n_static_listed),
            "pointer_trials_listed": int(ing.dataset.n_pointer_listed),
            "subjects_calibrated_from_static": 0 if calibrated is None
            else int((calibrated["source"] == "static").sum()),
            "trials_set_aside": len({(p.subject_id, p.trial_id) for p in ing.problems}
                                    & ing.dataset.reach_keys),
            "files_unlisted": sum(p.message == UNLISTED for p in ing.problems),
            "problems": len(ing.problems)}  # fmt: skip


def _weights_outputs(get: Getter) -> dict[str, Output]:
    w: WeightsResult = get("weights")
    files: dict[str, Output] = {"tables/visual_weights.csv": w.visual_table,
                                "tables/manual_weights.csv": w.manual_table}  # fmt: skip
    if len(w.manual_fit):
        files["tables/manual_weight_fit.csv"] = w.manual_fit
    return files


def _simulate_counts(get: Getter) -> dict[str, Any]:
    simr: SimulateResult = get("simulate")
    return {"flagged": flagged_counts(simr),
            "trials_failed_simulation": len({(p.subject_id, p.trial_id) for p in simr.problems})}


def _statistics_outputs(get: Getter) -> dict[str, Output]:
    st: StatisticsResult = get("statistics")
    return {"tables/anova.csv": st.anova, "tables/table2_rms.csv": st.table2,
            "tables/table3_end_posture.csv": st.table3,
            "tables/mixed_model_sensitivity.csv": st.sensitivity,
            "tables/paired_differences.csv": st.differences}  # fmt: skip


def _statistics_counts(get: Getter) -> dict[str, Any]:
    st: StatisticsResult = get("statistics")
    no_test = st.anova["effect"].fillna("").eq("").all() if len(st.anova) else False
    counts: dict[str, Any] = {"trials_in_statistics": st.n_trials_used}
    if st.design_note:
        counts["design_warning"] = ("no effect could be tested: " if no_test else
                                    "subjects dropped from the ANOVA: ") + st.design_note
    return counts


def _ingest_leaves_trials(get: Getter) -> str | None:
    ing: IngestManifest = get("ingest")
    if ing.files:
        return None
    return nothing_to_reconstruct(ing.dataset.n_trials_listed)


def _simulation_leaves_trials(get: Getter) -> str | None:
    flags: pd.DataFrame = get("simulate").flags
    if len(flags) and not flags.groupby(["subject_id", "trial_id"])["failed"].any().all():
        return None
    return ("no trial is left for the statistics: a model failed on every trial (the reasons "
            "are in tables/simulation_flags.csv)")


def _weights_extra(config: Config) -> tuple[str, ...]:
    return ("simulate",) if config["weights"].get("manual") == "fit" else ()  # it simulates


def _reconstruct_outputs(get: Getter) -> dict[str, Output]:
    from mocapik.pipeline.datafiles import joint_angle_batches

    rec: ReconstructResult = get("reconstruct")
    return {"data/trials.csv": rec.measured.table, "tables/joint_limits.csv": rec.joint_limits,
            "data/joint_angles.parquet": joint_angle_batches(rec.measured)}  # fmt: skip


def _reconstruct_counts(get: Getter) -> dict[str, Any]:
    rec: ReconstructResult = get("reconstruct")
    flagged = rec.joint_limits[rec.joint_limits["flagged"].astype(bool)] if len(
        rec.joint_limits) else rec.joint_limits  # fmt: skip
    return {"trials_reconstructed": len(rec.measured.table),
            "trials_without_target": len(rec.measured.table) - len(rec.reaches.table),
            "trials_set_aside_by_the_fit": len(rec.problems),
            "trials_with_a_joint_at_a_limit": int(flagged[["subject_id", "trial_id"]]
                                                  .drop_duplicates().shape[0])}  # fmt: skip


def _reconstruction_leaves_trials(get: Getter) -> str | None:
    if len(get("reconstruct").measured.table):
        return None
    return ("no trial is left after the reconstruction: the linkage fitted none of them "
            "within reconstruct.max_residual_mm")


def _simulate_outputs(get: Getter) -> dict[str, Output]:
    from mocapik.pipeline.datafiles import simulated_batches

    simr: SimulateResult = get("simulate")
    return {"tables/simulation_flags.csv": simr.flags,
            "data/simulated.parquet": simulated_batches(get("reconstruct").reaches, simr.sim)}


STAGES: tuple[Stage, ...] = (
    Stage("ingest", (), ("ingest",), compute_ingest,
          outputs=lambda get: {"tables/repairs.csv": get("ingest").repairs,
                               "tables/calibration.csv": get("ingest").calibration,
                               "tables/trial_notes.csv": get("ingest").notes},
          problems=lambda get: list(get("ingest").problems), counts=_ingest_counts,
          provides=("reconstruct",), enough=_ingest_leaves_trials),
    Stage("reconstruct", ("ingest",), ("reconstruct",), compute_reconstruct,
          outputs=_reconstruct_outputs, problems=lambda get: list(get("reconstruct").problems),
          counts=_reconstruct_counts, enough=_reconstruction_leaves_trials),
    Stage("weights", ("reconstruct",), ("weights",),
          lambda ctx: run_weights(ctx.get("reconstruct"), ctx.params),
          outputs=_weights_outputs, extra_params=_weights_extra),
    Stage("simulate", ("reconstruct", "weights"), ("simulate",),
          lambda ctx: run_simulate(ctx.get("reconstruct"), ctx.get("weights"), ctx.params,
                                   ctx.folder("simulate"), ctx.tasks.workers),
          outputs=_simulate_outputs,
          problems=lambda get: list(get("simulate").problems), counts=_simulate_counts,
          enough=_simulation_leaves_trials),
    Stage("evaluate", ("reconstruct", "simulate"), (),
          lambda ctx: run_evaluate(ctx.get("reconstruct"), ctx.get("simulate")),
          outputs=lambda get: {"tables/trial_errors.csv": get("evaluate")}),
    Stage("statistics", ("evaluate",), ("statistics",),
          lambda ctx: run_statistics(ctx.get("evaluate"), ctx.params.statistics),
          outputs=_statistics_outputs,
          counts=_statistics_counts),
    Stage("verdict", ("reconstruct", "simulate"), ("verdict",),
          lambda ctx: run_verdict(ctx.get("reconstruct"), ctx.get("simulate"),
                                  ctx.params.verdict),
          outputs=lambda get: {"tables/verdict.csv": get("verdict").verdict,
                               "tables/verdict_trials.csv": get("verdict").scores},
          counts=lambda get: {"verdict": str(get("verdict").verdict["verdict"].iloc[0]),
                              "verdict_reason": str(get("verdict").verdict["reason"].iloc[0])}),
    Stage("report", ("ingest", "reconstruct", "weights", "simulate", "evaluate", "statistics",
                     "verdict"),
          (), compute_report, outputs=lambda get: {"report.html": get("report")}),
)  # fmt: skip
STAGE_NAMES = tuple(s.name for s in STAGES)
