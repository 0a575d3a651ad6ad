"""``mocapik run``: the staged, cached pipeline from a dataset directory to report.html.

Stages: ingest -> reconstruct -> weights -> simulate -> evaluate -> statistics -> report. Each
stage's result is cached under ``OUT/.cache`` by a key over the code, its parameters and its
inputs' keys. A run first computes every key, then loads only what the first stage to compute
needs; a rerun with nothing changed checks the recorded outputs and returns at once. Outputs are
written atomically, provenance.json last: a run killed at any point leaves no file that looks
finished but is not, and the next run completes from the cache.
"""

from __future__ import annotations

import hashlib
import json
import logging
import platform
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mocapik import __version__
from mocapik.atomic import write_bytes_atomic, write_text_atomic
from mocapik.errors import MocapikError
from mocapik.heap import reuse_freed_memory
from mocapik.parallel import Execution, Forked, can_fork, freeze_long_lived
from mocapik.pipeline.cache import (
    DatasetHash,
    StageCache,
    code_hash,
    dataset_hash,
    run_lock,
    stage_key,
)
from mocapik.pipeline.config import Config, StageParams, load_config, stage_params
from mocapik.tables import csv_bytes

if TYPE_CHECKING:  # the stages import numba, scipy, statsmodels, matplotlib: only when run
    import pandas as pd

    from mocapik.ingest.prefetch import ReadAhead
    from mocapik.pipeline import stages
    from mocapik.report.jobs import FigureJob, FigurePool

STAGES = ("ingest", "reconstruct", "weights", "simulate", "evaluate", "statistics", "report")
DEPENDS: dict[str, tuple[str, ...]] = {
    "ingest": (),
    "reconstruct": ("ingest",),
    "weights": ("reconstruct",),
    "simulate": ("reconstruct", "weights"),
    "evaluate": ("reconstruct", "simulate"),
    "statistics": ("evaluate",),
    "report": ("ingest", "reconstruct", "weights", "simulate", "evaluate", "statistics"),
}
PARAM_TABLES: dict[str, tuple[str, ...]] = {
    "ingest": ("ingest",), "reconstruct": ("reconstruct",), "weights": ("weights",),
    "simulate": ("simulate",), "evaluate": (), "statistics": (), "report": (),
}  # fmt: skip
log = logging.getLogger("mocapik")


class RunError(MocapikError):
    """The run cannot start or finish (the message says why)."""


@dataclass
class RunResult:
    """What a run produced."""

    out: Path
    report: Path | None
    stages_run: list[str] = field(default_factory=list)
    stages_cached: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    counts: dict[str, Any] = field(default_factory=dict)


# Callback for progress: (stage, done, total); total 0 means "started", done == total "done".
Reporter = Callable[[str, int, int], None]


def _check_out(out: Path, name: str, input_hash: str, force: bool) -> None:
    prov = out / "provenance.json"
    if out.exists() and not out.is_dir():
        raise RunError(f"{out}: exists and is not a folder")
    if prov.is_file() and not force:
        try:
            old = json.loads(prov.read_text("utf-8"))
        except (OSError, ValueError):
            return
        if old.get("input_hash") not in (None, input_hash) and old.get("dataset") != name:
            raise RunError(f"{out} holds the results of another dataset ({old.get('dataset')!r}); "
                           "choose another --out, or pass --force to replace them")  # fmt: skip


def run_pipeline(
    dataset: Path,
    out: Path,
    config: Config | None = None,
    *,
    force: bool = False,
    until: str = "report",
    reporter: Reporter | None = None,
    execution: Execution | None = None,
    cache_dir: Path | None = None,
) -> RunResult:
    """Run the stages up to ``until`` (see the module docstring).

    ``execution``: worker processes / threads or a Dask scheduler; results do not depend on it.
    ``cache_dir``: where stage results are cached (default ``out/.cache``); runs that share one
    share every stage they have in common (``mocapik sweep``).

    Raises:
        RunError, IngestError, ConfigError: with a one-line reason.
    """
    t_start = time.perf_counter()
    reuse_freed_memory()  # before any worker is forked: they inherit it
    config = config if config is not None else load_config(validate=False)
    dataset, out = Path(dataset), Path(out)
    if until not in STAGES:
        raise RunError(f"unknown stage {until!r}; expected one of {', '.join(STAGES)}")
    execution = execution or Execution()
    with _hashing(dataset, execution) as digest:
        name = _dataset_name(dataset)  # imports pandas (0.3 s) while the files are hashed
        input_hash, file_hashes = digest()
    _check_out(out, name, input_hash, force)
    with run_lock(out):
        handler = logging.FileHandler(out / "run.log", encoding="utf-8")
        handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        log.addHandler(handler)
        log.setLevel(logging.INFO)
        try:
            return _run_locked(dataset, out, config, input_hash, file_hashes, name, force, until,
                               reporter, t_start, execution,
                               Path(cache_dir) if cache_dir else out / ".cache")  # fmt: skip
        except MocapikError as exc:
            log.error("run failed: %s", exc)
            raise
        except Exception:
            log.exception("run failed")
            raise
        finally:
            log.removeHandler(handler)
            handler.close()


@contextmanager
def _hashing(dataset: Path, execution: Execution) -> Iterator[Callable[[], DatasetHash]]:
    """:func:`dataset_hash` of ``dataset``, in a forked process with a core to spare.

    The files are read and hashed there while this process imports what it needs next (a
    thread here would have to win the GIL back from the imports at every file).
    """
    if execution.workers < 2 or not can_fork():
        yield lambda: dataset_hash(dataset)
        return
    digest = Forked(dataset_hash, dataset)
    try:
        yield digest.result
    finally:
        with suppress(Exception):
            digest.result()  # the process is collected even when the caller failed first


def _peak_rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


def _dataset_name(dataset: Path) -> str:
    from mocapik.ingest.metadata import read_spec

    return read_spec(dataset).name


def stage_keys(dataset: Path, config: Config, until: str = "report") -> dict[str, str]:
    """The cache key of every stage up to ``until`` for this dataset and config."""
    input_hash, _ = dataset_hash(dataset)
    return _keys(code_hash(), config, input_hash, STAGES[: STAGES.index(until) + 1])


def _keys(code: str, config: Config, input_hash: str, wanted: tuple[str, ...]) -> dict[str, str]:
    keys: dict[str, str] = {}
    for stage in wanted:
        inputs = [keys[d] for d in DEPENDS[stage]] + ([input_hash] if stage == "ingest" else [])
        tables = PARAM_TABLES[stage]
        if stage == "weights" and config["weights"].get("manual") == "fit":
            tables = (*tables, "simulate")  # the fit simulates the manual model
        keys[stage] = stage_key(stage, code, {t: config[t] for t in tables}, inputs)
    return keys


def load_stage(dataset: Path, out: Path, stage: str, config: Config | None = None) -> Any:
    """A stage's cached result for this dataset and config (run the pipeline first).

    Raises:
        RunError: the stage has not been computed into ``out`` with these inputs.
    """
    config = config if config is not None else load_config(validate=False)
    keys = stage_keys(Path(dataset), config, stage)
    cache = StageCache(Path(out) / ".cache")
    if not cache.has(stage, keys[stage]):
        raise RunError(f"{out}: no {stage} result for these inputs and parameters; run it first")
    return cache.load(stage, keys[stage])


def ingest_folder(dataset: Path, out: Path, config: Config | None = None) -> Path:
    """Where the cached ingest stage keeps each subject's trials (see :func:`load_stage`)."""
    config = config if config is not None else load_config(validate=False)
    keys = stage_keys(Path(dataset), config, "ingest")
    return StageCache(Path(out) / ".cache").files_folder("ingest", keys["ingest"])


def _run_locked(dataset: Path, out: Path, config: Config, input_hash: str,
                file_hashes: dict[str, str], name: str, force: bool, until: str,
                reporter: Reporter | None, t_start: float,
                execution: Execution, cache_dir: Path) -> RunResult:  # fmt: skip
    wanted = STAGES[: STAGES.index(until) + 1]
    keys = _keys(code_hash(), config, input_hash, wanted)
    run_key = hashlib.sha256(json.dumps(keys, sort_keys=True).encode()).hexdigest()
    log.info("run %s on %s -> %s (until %s)", run_key[:12], dataset, out, until)
    result = RunResult(out=out, report=None)
    if not force and _outputs_current(out, run_key):
        result.stages_cached = list(wanted)
        result.report = out / "report.html" if until == "report" else None
        prov = json.loads((out / "provenance.json").read_text("utf-8"))
        result.counts = prov.get("counts", {})
        result.seconds = {"total": time.perf_counter() - t_start}
        log.info("nothing changed: every stage and output is current")
        return result
    cache = StageCache(cache_dir)
    ahead = _read_ahead(dataset, execution, force or not cache.has("ingest", keys["ingest"]))
    try:
        params = stage_params(config)  # the value checks (scipy, 0.7 s), now a stage will run
    except BaseException:
        if ahead is not None:
            ahead.stop()
        raise
    values: dict[str, Any] = {}

    def get(stage: str) -> Any:
        if stage not in values:
            values[stage] = cache.load(stage, keys[stage])
        return values[stage]

    def progress_of(stage: str) -> Callable[[int, int], None]:
        return lambda done, total: reporter(stage, done, total) if reporter else None

    # With a core to spare, each Parquet file is written in a thread as soon as its stage is
    # ready, beside the stages that follow (mostly one core's work); with one worker, at the end.
    early = ThreadPoolExecutor(max_workers=2) if execution.workers > 1 else None
    parquet: dict[str, Future[str]] = {}
    tables: dict[str, bytes] | None = None  # the CSV tables, once encoded
    # Likewise the report's figures, in worker processes, from the stage each one needs.
    from threadpoolctl import threadpool_limits

    from mocapik.report.jobs import FigurePool

    draw_early = (early is not None and not execution.scheduler and "report" in wanted
                  and (force or not cache.has("report", keys["report"]))
                  and FigurePool.available())  # fmt: skip
    figure_pool: FigurePool | None = None
    # What the later stages set up in this process (numba, matplotlib) is done while the
    # first pool of workers runs: a core's idle time, and the workers forked later inherit it.
    warm: list[Callable[[], None]] = [] if early is None else [partial(warm_up, draw_early)]
    # With a core to spare, ingest and reconstruct share their workers when both run, with no
    # barrier between the stages (no worker waits for the slowest subject's ingest).
    chain = (early is not None and not execution.scheduler and can_fork()
             and "reconstruct" in wanted
             and all(force or not cache.has(s, keys[s]) for s in ("ingest", "reconstruct")))
    chained: dict[str, Any] = {}
    beside: dict[str, float] = {}  # seconds a stage ran within an earlier stage's pool
    after_ingest = 0.0
    try:
        for stage in wanted:
            if not force and cache.has(stage, keys[stage]):
                result.stages_cached.append(stage)
                if reporter:
                    reporter(stage, 1, 1)
            else:
                t0 = time.perf_counter()
                if reporter:
                    reporter(stage, 0, 0)
                log.info("stage %s: running", stage)
                # One BLAS thread (numpy's, scipy's, numba's LAPACK calls), set per stage so
                # that libraries loaded by an earlier stage are held too: the cores are the
                # workers' already, and the matrices are small. Two OpenBLAS threads beside
                # the workers made the weight fit's 840 x 5 least squares take 21 ms, not 0.1.
                freeze_long_lived()  # what the run holds so far is long-lived
                with threadpool_limits(limits=1, user_api="blas"):
                    if stage == "report" and figure_pool is not None:
                        tables = _table_files(wanted, get)  # beside the figure workers
                    if stage in chained:  # reconstruct: computed beside ingest
                        value = chained.pop(stage)
                    elif stage == "ingest" and chain:
                        value, chained["reconstruct"], after_ingest = _chain(
                            dataset, params, cache, keys, execution, reporter, draw_early,
                            ahead.folder if ahead is not None else None)  # fmt: skip
                        warm.clear()
                    else:
                        value = _compute(stage, dataset, params, get, progress_of(stage), name,
                                         config, input_hash, keys, execution, cache,
                                         figure_pool,
                                         warm.pop() if warm and stage in _POOLED else None,
                                         ahead.folder if ahead is not None else None)  # fmt: skip
                values[stage] = value
                # Its figures go out before it is stored (0.1 s for simulate's 42 MB), not
                # after: the figure worker would wait meanwhile. (Not its Parquet file: the
                # writer's thread would fill cached properties while this one pickles them.)
                t_out = time.perf_counter()
                figure_pool = _hand_out_figures(stage, figure_pool, draw_early, execution, get)
                handed_out = time.perf_counter() - t_out
                cache.store(stage, keys[stage], value)
                result.stages_run.append(stage)
                elapsed = time.perf_counter() - t0 - handed_out
                if stage == "ingest" and "reconstruct" in chained:  # the pool's time, split
                    beside["reconstruct"] = after_ingest
                    elapsed -= after_ingest
                result.seconds[stage] = elapsed + beside.pop(stage, 0.0)
                log.info("stage %s: done in %.2f s (peak memory so far %.0f MB)", stage,
                         result.seconds[stage], _peak_rss_mb())  # fmt: skip
                if reporter:
                    reporter(stage, 1, 1)
            if stage == "ingest" and ahead is not None:
                ahead.stop()
                ahead = None
            if stage in result.stages_cached:
                figure_pool = _hand_out_figures(stage, figure_pool, draw_early, execution, get)
            for source, start in PARQUET_START.items():
                if early is not None and stage == start and source in wanted:
                    parquet[PARQUET[source]] = early.submit(_parquet_writer(source, out, get))
        _write_outputs(out, wanted, get, keys, run_key, config, input_hash, file_hashes, name,
                       result, t_start, parquet, tables)  # fmt: skip
    finally:
        if ahead is not None:
            ahead.stop()
        if figure_pool is not None:
            figure_pool.close()
        if early is not None:
            early.shutdown(wait=True)
    return result


_POOLED = ("ingest", "reconstruct")  # the stages that wait on a pool of workers


def _read_ahead(dataset: Path, execution: Execution, ingest_runs: bool) -> ReadAhead | None:
    """The raw files read ahead while this process imports scipy (with a core to spare).

    Not with Dask: its workers may not see this machine's scratch folder.
    """
    from mocapik.ingest.prefetch import ReadAhead

    if not ingest_runs or execution.workers < 2 or execution.scheduler:
        return None
    if not ReadAhead.available():
        return None
    try:
        return ReadAhead(dataset)
    except OSError as exc:  # no scratch folder: the workers read every file themselves
        log.info("no read-ahead: %s", exc)
        return None


def warm_up(report: bool = False) -> None:
    """What a run does in this process while its first pool of workers runs (``--workers`` > 1).

    Numba's per-process set-up and the IK solver's machine code (inherited by the reconstruct
    workers forked later), and with ``report`` matplotlib (for the figure workers).
    """
    warm_up_workers()
    if report:
        _warm_up_report()


def _warm_up_report() -> None:
    import mocapik.report.figures  # noqa: F401  (matplotlib: 0.35-0.5 s)


def warm_up_workers() -> None:
    """What the reconstruct workers need set up, done here so that they inherit it (0.5 s)."""
    import mocapik.pipeline.stages  # noqa: F401  (every later stage's modules, numba too)
    from mocapik.engine.kernel import prepare_numba
    from mocapik.reconstruct import kernel

    prepare_numba()
    kernel.prepare()  # the reconstruct workers, forked later, inherit the loaded solver


def _chain(dataset: Path, params: StageParams, cache: StageCache, keys: dict[str, str],
           execution: Execution, reporter: Reporter | None, report: bool,
           records: Path | None) -> tuple[Any, Any, float]:  # fmt: skip
    """Ingest and reconstruct with no barrier between (``chain.run_ingest_and_reconstruct``).

    The ingest workers are forked first; this process then sets up what reconstruction needs
    beside them (:func:`warm_up_workers`: until then the other core only read files ahead)
    and forks the reconstruct workers, which inherit it. Returns both stages' results and the
    seconds from the last ingest task's end to the end (reconstruction alone).
    """
    from mocapik.pipeline import chain

    if reporter:
        reporter("reconstruct", 0, 0)
    folder = cache.files_folder("ingest", keys["ingest"], fresh=True)
    folder.mkdir(parents=True, exist_ok=True)

    def progress(done: int, total: int) -> None:
        if reporter:
            reporter("ingest", done, total)

    later = _warm_up_report if report else None  # matplotlib, beside the ingest workers
    return chain.run_ingest_and_reconstruct(dataset, folder, params, execution,
                                            (progress, None), later, records,
                                            warm_up_workers)  # fmt: skip


def _hand_out_figures(stage: str, pool: FigurePool | None, draw_early: bool,
                      execution: Execution, get: Callable[[str], Any]) -> FigurePool | None:
    """The figure pool (made after reconstruct) with ``stage``'s figures handed to it."""
    from mocapik.report.jobs import FigurePool

    if draw_early and stage == "reconstruct" and pool is None:  # before any thread starts
        pool = FigurePool(max(1, execution.workers - 1))  # beside this process
    if pool is not None:
        pool.submit(_figures_ready(stage, get))
    return pool


def _figures_ready(stage: str, get: Callable[[str], Any]) -> list[FigureJob]:
    """The report figures whose last input ``stage`` is."""
    from mocapik.report import jobs

    if stage == "reconstruct":  # drawn while this process fits the weights
        return jobs.residual_jobs(get("reconstruct").measured)
    if stage == "weights":
        return jobs.weight_jobs(get("reconstruct").measured, get("weights").model)
    if stage == "simulate":
        sim = get("simulate").sim
        return jobs.posture_jobs(get("reconstruct").measured,
                                 dict(zip(sim.models, sim.q_rad, strict=True)), sim.n_samples)
    if stage == "evaluate":  # drawn while this process runs the statistics
        return jobs.interaction_jobs(get("evaluate"))
    return []


PARQUET = {"reconstruct": "data/joint_angles.parquet", "simulate": "data/simulated.parquet"}
# The stage after which each is started in a thread: joint_angles.parquet after weights, not
# reconstruct, so that building its batches (which holds the GIL) runs beside simulate's
# kernel (which lets go of it), not beside the weight fit in this thread.
PARQUET_START = {"reconstruct": "weights", "simulate": "simulate"}


def _parquet_writer(stage: str, out: Path, get: Callable[[str], Any]) -> Callable[[], str]:
    """Writes the Parquet file that ``stage``'s result completes; returns its digest."""
    from mocapik.pipeline.datafiles import joint_angle_batches, simulated_batches, write_parquet

    measured = get("reconstruct").measured
    path = out / PARQUET[stage]
    if stage == "reconstruct":
        return lambda: write_parquet(path, joint_angle_batches(measured))
    sim = get("simulate").sim
    return lambda: write_parquet(path, simulated_batches(measured, sim))


def _compute(stage: str, dataset: Path, params: StageParams, get: Callable[[str], Any],
             progress: Callable[[int, int], None], name: str, config: Config,
             input_hash: str, keys: dict[str, str], execution: Execution,
             cache: StageCache, figure_pool: FigurePool | None,
             while_waiting: Callable[[], None] | None, records: Path | None) -> Any:  # fmt: skip
    ingest_folder = cache.files_folder("ingest", keys["ingest"], fresh=stage == "ingest")
    if stage == "ingest":  # the later stages' modules (numba...) are not needed yet
        from mocapik.ingest.load import ingest_to_folder

        return ingest_to_folder(dataset, ingest_folder, params.ingest, progress, execution,
                                while_waiting, records)  # fmt: skip
    from mocapik.pipeline import stages

    if stage == "reconstruct":
        return stages.run_reconstruct(get("ingest"), ingest_folder, params, execution, progress,
                                      while_waiting)  # fmt: skip
    if stage == "weights":
        return stages.run_weights(get("reconstruct"), params)
    if stage == "simulate":
        return stages.run_simulate(get("reconstruct"), get("weights"), params, execution)
    if stage == "evaluate":
        return stages.run_evaluate(get("reconstruct"), get("simulate"))
    if stage == "statistics":
        return stages.run_statistics(get("evaluate"))
    from mocapik.report.html import ReportInputs, render

    rec: stages.ReconstructResult = get("reconstruct")
    simr: stages.SimulateResult = get("simulate")
    st: stages.StatisticsResult = get("statistics")
    ing = rec.ingest
    counts = _counts(ing, rec, simr, st)
    inputs = ReportInputs(
        dataset_name=name, n_subjects=rec.n_subjects, n_trials_listed=counts["trials_listed"],
        measured=rec.measured, quarantine=_quarantine(ing, simr), errors=get("evaluate"),
        table2=st.table2, table3=st.table3, anova=st.anova, sensitivity=st.sensitivity,
        simulated_q=dict(zip(simr.sim.models, simr.sim.q_rad, strict=True)),
        n_samples=simr.sim.n_samples, flags=stages.flagged_counts(simr),
        speed_model=get("weights").model,
        provenance=_provenance(config, input_hash, {}, name, keys, counts, {}),
    )  # fmt: skip
    return render(inputs, workers=execution.workers if not execution.scheduler else 1,
                  pool=figure_pool)


def _quarantine(ing: stages.IngestSummary, simr: stages.SimulateResult | None) -> pd.DataFrame:
    from mocapik.ingest import quarantine_frame

    problems = list(ing.problems) + (list(simr.problems) if simr is not None else [])
    return quarantine_frame(problems)


def _counts(ing: stages.IngestSummary, rec: stages.ReconstructResult | None,
            simr: stages.SimulateResult | None,
            st: stages.StatisticsResult | None) -> dict[str, Any]:  # fmt: skip
    counts: dict[str, Any] = {
        "subjects": ing.n_subjects,
        "trials_listed": int(ing.n_trials_listed),
        "trials_reconstructed": len(rec.measured.table) if rec is not None else 0,
        "trials_set_aside": len({(p.subject_id, p.trial_id) for p in ing.problems if p.trial_id}),
        "problems": len(ing.problems),
    }
    if simr is not None:
        from mocapik.pipeline.stages import flagged_counts

        counts["flagged"] = flagged_counts(simr)
        counts["trials_failed_simulation"] = len({(p.subject_id, p.trial_id)
                                                  for p in simr.problems})  # fmt: skip
    if st is not None:
        counts["trials_in_statistics"] = st.n_trials_used
    return counts


def _provenance(config: Config, input_hash: str, file_hashes: dict[str, str], name: str,
                keys: dict[str, str], counts: dict[str, Any],
                seconds: dict[str, float]) -> dict[str, Any]:  # fmt: skip
    import numba
    import numpy
    import pandas as pd
    import scipy
    import statsmodels

    return {
        "dataset": name, "input_hash": input_hash, "input_files": file_hashes,
        "parameters": config, "stage_keys": keys, "counts": counts, "seconds": seconds,
        "random_seeds": "none: every stage is deterministic (the synthetic generator's seed is "
                        "in the dataset's truth/generator.toml)",
        "versions": {"mocapik": __version__, "python": platform.python_version(),
                     "numpy": numpy.__version__, "scipy": scipy.__version__,
                     "pandas": pd.__version__, "numba": numba.__version__,
                     "statsmodels": statsmodels.__version__},
    }  # fmt: skip


def _outputs_current(out: Path, run_key: str) -> bool:
    prov = out / "provenance.json"
    if not prov.is_file():
        return False
    try:
        doc = json.loads(prov.read_text("utf-8"))
    except (OSError, ValueError):
        return False
    if doc.get("run_key") != run_key:
        return False
    for rel, digest in doc.get("outputs", {}).items():
        path = out / rel
        if not path.is_file() or hashlib.sha256(path.read_bytes()).hexdigest() != digest:
            return False
    return True


def _summary(ing: Any) -> stages.IngestSummary:
    from mocapik.pipeline.stages import summarise

    return summarise(ing)


def _table_files(wanted: tuple[str, ...], get: Callable[[str], Any]) -> dict[str, bytes]:
    """The CSV tables of the stages in ``wanted``, by output path."""
    files: dict[str, bytes] = {}
    rec = get("reconstruct") if "reconstruct" in wanted else None
    ing = rec.ingest if rec is not None else _summary(get("ingest"))
    simr = get("simulate") if "simulate" in wanted else None
    st = get("statistics") if "statistics" in wanted else None
    files["tables/quarantine.csv"] = csv_bytes(_quarantine(ing, simr))
    if rec is not None:
        files["data/trials.csv"] = csv_bytes(rec.measured.table)
    if "weights" in wanted:
        w: stages.WeightsResult = get("weights")
        files["tables/visual_weights.csv"] = csv_bytes(w.visual_table)
        files["tables/manual_weights.csv"] = csv_bytes(w.manual_table)
        if len(w.manual_fit):
            files["tables/manual_weight_fit.csv"] = csv_bytes(w.manual_fit)
    if simr is not None:
        files["tables/simulation_flags.csv"] = csv_bytes(simr.flags)
    if "evaluate" in wanted:
        files["tables/trial_errors.csv"] = csv_bytes(get("evaluate"))
    if st is not None:
        files["tables/anova.csv"] = csv_bytes(st.anova)
        files["tables/table2_rms.csv"] = csv_bytes(st.table2)
        files["tables/table3_end_posture.csv"] = csv_bytes(st.table3)
        files["tables/mixed_model_sensitivity.csv"] = csv_bytes(st.sensitivity)
    return files


def _write_outputs(out: Path, wanted: tuple[str, ...], get: Callable[[str], Any],
                   keys: dict[str, str], run_key: str, config: Config, input_hash: str,
                   file_hashes: dict[str, str], name: str, result: RunResult,
                   t_start: float, parquet: dict[str, Future[str]],
                   tables: dict[str, bytes] | None) -> None:  # fmt: skip
    """Every output file, then provenance.json.

    ``parquet``: the files already being written; ``tables``: the CSV tables if encoded
    already.
    """
    rec = get("reconstruct") if "reconstruct" in wanted else None
    ing = rec.ingest if rec is not None else _summary(get("ingest"))
    simr = get("simulate") if "simulate" in wanted else None
    st = get("statistics") if "statistics" in wanted else None
    hashes: dict[str, str] = {}
    for stage, rel in PARQUET.items():  # not under way (one worker): written now, in order
        if stage in wanted and rel not in parquet:
            hashes[rel] = _parquet_writer(stage, out, get)()
    files = dict(tables) if tables is not None else _table_files(wanted, get)
    if "report" in wanted:
        files["report.html"] = str(get("report")).encode("utf-8")
    hashes.update({rel: fut.result() for rel, fut in parquet.items()})
    for rel, data in files.items():
        write_bytes_atomic(out / rel, data)
        hashes[rel] = hashlib.sha256(data).hexdigest()
    result.counts = _counts(ing, rec, simr, st)
    result.seconds["total"] = time.perf_counter() - t_start
    prov = _provenance(config, input_hash, file_hashes, name, keys, result.counts, result.seconds)
    prov["run_key"] = run_key
    prov["stages_run"] = result.stages_run
    prov["stages_cached"] = result.stages_cached
    prov["outputs"] = dict(sorted(hashes.items()))
    write_text_atomic(out / "provenance.json", json.dumps(prov, indent=2, sort_keys=True) + "\n")
    result.report = out / "report.html" if "report" in wanted else None
