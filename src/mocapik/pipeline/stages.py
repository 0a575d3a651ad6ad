"""The stages as functions of their inputs' results and their parameters.

Each returns a picklable result (the cache stores it); :mod:`mocapik.pipeline.outputs` turns
results into the files CONTRACT.md names.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from mocapik.engine.params import Flag
from mocapik.evaluate import trial_errors
from mocapik.ingest import IngestResult, Problem, ingest
from mocapik.joints import MANUAL, VISUAL
from mocapik.measured import MeasuredTrials, measured_trials
from mocapik.parallel import Execution
from mocapik.pipeline.config import StageParams
from mocapik.reconstruct import joint_angle_frame, reconstruct
from mocapik.simulation import SimulatedTrials, flag_table, simulate_trials, simulated_frame
from mocapik.statistics import anova_table, mixed_model_sensitivity, paper_table
from mocapik.weights import SpeedModel, fit_speed_model, trial_weights, weights_table

Progress = Callable[[int, int], None]


@dataclass(frozen=True, eq=False)
class IngestSummary:
    """What later stages need of ingest (the trials' bird poses are not carried on)."""

    problems: list[Problem]
    n_trials_listed: int
    n_subjects: int


def summarise(ing: IngestResult) -> IngestSummary:
    """The ingest result without its poses."""
    return IngestSummary(list(ing.problems), ing.dataset.n_trials_listed, len(ing.anthropometry))


@dataclass(frozen=True, eq=False)
class ReconstructResult:
    """Measured trials for later stages and the joint-angle table."""

    measured: MeasuredTrials
    joint_angles: pd.DataFrame
    dataset_name: str
    n_subjects: int
    ingest: IngestSummary


@dataclass(frozen=True, eq=False)
class WeightsResult:
    """The speed regression, each trial's W and the two weight tables."""

    model: SpeedModel
    weights: np.ndarray
    visual_table: pd.DataFrame
    manual_table: pd.DataFrame
    manual_fit: pd.DataFrame = field(default_factory=pd.DataFrame)


@dataclass(frozen=True, eq=False)
class SimulateResult:
    """Simulated trials, their flags, and the simulated-angle table."""

    sim: SimulatedTrials
    flags: pd.DataFrame
    simulated: pd.DataFrame
    problems: list[Problem] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class StatisticsResult:
    """The ANOVA table and the paper's Tables 2 and 3."""

    anova: pd.DataFrame
    table2: pd.DataFrame
    table3: pd.DataFrame
    n_trials_used: int
    sensitivity: pd.DataFrame


def run_ingest(root: Path, params: StageParams, progress: Progress | None,
               execution: Execution | None = None) -> IngestResult:  # fmt: skip
    """Stage 1 (in worker processes as ``execution`` says)."""
    return ingest(root, params.ingest, progress, execution)


def run_reconstruct(ing: IngestResult, params: StageParams,
                    execution: Execution | None = None) -> ReconstructResult:  # fmt: skip
    """Stage 2 (compiled; ``execution.workers`` threads)."""
    import numba

    threads = min(numba.config.NUMBA_NUM_THREADS, (execution or Execution()).workers)  # type: ignore[attr-defined]
    previous = numba.get_num_threads()
    numba.set_num_threads(max(1, threads))
    try:
        rec = reconstruct(ing.trials, ing.anthropometry, ing.dataset.spec.birds,
                          params.reconstruct)  # fmt: skip
    finally:
        numba.set_num_threads(previous)
    measured = measured_trials(ing.trials, rec, ing.dataset.spec.sampling_hz)
    summary = summarise(ing)
    return ReconstructResult(measured, joint_angle_frame(ing.trials, rec), ing.dataset.spec.name,
                             len(ing.anthropometry), summary)  # fmt: skip


def run_weights(rec: ReconstructResult, params: StageParams) -> WeightsResult:
    """Stage 3."""
    model = fit_speed_model(rec.measured, params.weights)
    w = trial_weights(rec.measured, model, params.weights)
    fit_table = pd.DataFrame()
    if params.weights.manual == "fit":
        from mocapik.simulation import movement_batch
        from mocapik.weight_fit import fit_manual_weights, group_weights

        batch = movement_batch(rec.measured, w, params.simulate)
        fits, fit_table = fit_manual_weights(rec.measured, batch, params.simulate)
        for s, idx in rec.measured.table.groupby("subject_id", sort=True).indices.items():
            w[idx] = group_weights(w[idx], fits[str(s)])
    return WeightsResult(model, w, weights_table(model, tuple(VISUAL)),
                         weights_table(model, tuple(MANUAL)), fit_table)  # fmt: skip


def run_simulate(rec: ReconstructResult, wts: WeightsResult, params: StageParams,
                 execution: Execution | None = None) -> SimulateResult:  # fmt: skip
    """Stage 4; trials a model failed on are reported (stage ``simulate``) and kept flagged."""
    sim = simulate_trials(rec.measured, wts.weights, params.simulate,
                          threads=(execution or Execution()).workers)  # fmt: skip
    flags = flag_table(rec.measured, sim, params.simulate)
    table = rec.measured.table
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
    return SimulateResult(sim, flags, simulated_frame(rec.measured, sim), problems)


def run_evaluate(rec: ReconstructResult, simr: SimulateResult) -> pd.DataFrame:
    """Stage 5a: trial errors, with a ``failed`` column (any model failed on the trial)."""
    errors = trial_errors(rec.measured, simr.sim)
    failed = simr.flags.groupby(["subject_id", "trial_id"])["failed"].any()
    key = pd.MultiIndex.from_frame(errors[["subject_id", "trial_id"]])
    errors["failed"] = failed.reindex(key).to_numpy()
    return errors


def run_statistics(errors: pd.DataFrame) -> StatisticsResult:
    """Stage 5b on the trials no model failed on."""
    used = errors[~errors["failed"]]
    anova = anova_table(used)
    return StatisticsResult(
        anova,
        paper_table(used, anova, "rms"),
        paper_table(used, anova, "end_error"),
        int(used[["subject_id", "trial_id"]].drop_duplicates().shape[0]),
        mixed_model_sensitivity(used, anova),
    )


def flagged_counts(simr: SimulateResult) -> dict[str, dict[str, int]]:
    """Per model: trials flagged with each flag."""
    out: dict[str, dict[str, int]] = {}
    for model, group in simr.flags.groupby("model", sort=False):
        out[str(model)] = {f.name or "": int(np.sum(group["flags"].to_numpy() & int(f) != 0))
                           for f in Flag}  # fmt: skip
        out[str(model)]["failed"] = int(group["failed"].sum())
    return out
