"""``mocapik run``: the staged, cached pipeline from a dataset directory to report.html.

The stages are records (:data:`mocapik.pipeline.stages.STAGES`); this module loops over them.
Each stage's result is cached under ``OUT/.cache`` by a key over the code, its parameters and
its inputs' keys. A run first computes every key, then loads only what the stages to compute
need; a rerun with nothing changed checks the recorded outputs and returns at once. Outputs are
written atomically, provenance.json last: a run killed at any point leaves no file that looks
finished but is not, and the next run completes from the cache.
"""

from __future__ import annotations

import gc
import hashlib
import json
import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from mocapik.errors import MocapikError
from mocapik.parallel import Execution
from mocapik.pipeline import outputs
from mocapik.pipeline.cache import StageCache, code_hash, dataset_hash, run_lock, stage_key
from mocapik.pipeline.config import Config, check_for_dataset, load_config, stage_params
from mocapik.pipeline.record import Getter, Stage, StageContext, TaskMap
from mocapik.pipeline.stages import STAGE_NAMES, STAGES, NoTargetError

log = logging.getLogger("mocapik")
BY_NAME = {s.name: s for s in STAGES}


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


@dataclass(frozen=True)
class RunInputs:
    """What a run was asked to do, and of what."""

    dataset: Path
    out: Path
    name: str
    config: Config
    input_hash: str
    file_hashes: dict[str, str]
    keys: dict[str, str]  # stage -> cache key, for the stages up to ``until``
    run_key: str
    execution: Execution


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

    ``execution``: worker processes or a Dask scheduler; results do not depend on it.
    ``cache_dir``: where stage results are cached (default ``out/.cache``); runs that share one
    share every stage they have in common (``mocapik sweep``).

    Raises:
        RunError, IngestError, ConfigError: with a one-line reason.
    """
    t_start = time.perf_counter()
    config = config if config is not None else load_config(validate=False)
    dataset, out = Path(dataset), Path(out)
    if until not in STAGE_NAMES:
        raise RunError(f"unknown stage {until!r}; expected one of {', '.join(STAGE_NAMES)}")
    # A folder a run made keeps what each raw file hashed to: a rerun reads none of them.
    memo = out / ".cache" / "file_hashes.json" if (out / ".cache").is_dir() else None
    input_hash, file_hashes = dataset_hash(dataset, memo)
    name = _dataset_name(dataset, config)
    _check_out(out, dataset, name, input_hash, force)
    keys = stage_keys_for(config, input_hash, until)
    run_key = hashlib.sha256(json.dumps(keys, sort_keys=True).encode()).hexdigest()
    inputs = RunInputs(dataset, out, name, config, input_hash, file_hashes, keys, run_key,
                     execution or Execution())  # fmt: skip
    with run_lock(out), _logging_to(out / "run.log"):
        log.info("run %s on %s -> %s (until %s)", run_key[:12], dataset, out, until)
        try:
            return _run_locked(inputs, force, reporter, t_start,
                               StageCache(Path(cache_dir) if cache_dir else out / ".cache"))
        except MocapikError as exc:
            log.error("run failed: %s", exc)
            raise
        except Exception:
            log.exception("run failed")
            raise


def _run_locked(inp: RunInputs, force: bool, reporter: Reporter | None, t_start: float,
                cache: StageCache) -> RunResult:  # fmt: skip
    wanted = [BY_NAME[s] for s in inp.keys]
    if not force and outputs.outputs_current(inp.out, inp.run_key):
        return _nothing_to_do(inp, t_start)
    result = RunResult(out=inp.out, report=None)
    todo = {s.name for s in wanted if force or not cache.has(s.name, inp.keys[s.name])}
    values: dict[str, Any] = {}

    def get(name: str) -> Any:
        if name not in values:
            values[name] = cache.load(name, inp.keys[name])
        return values[name]

    context = partial(_context, inp, stage_params(config=inp.config) if todo else None, get,
                      todo, cache, values)  # fmt: skip
    with _long_lived_objects_frozen(), _one_blas_thread():
        done: list[Stage] = []
        for stage in wanted:
            try:
                if stage.name in todo:
                    _compute(stage, inp, values, cache, partial(context, stage, reporter), result,
                             reporter)  # fmt: skip
                else:
                    result.stages_cached.append(stage.name)
                done.append(stage)
                shortfall = stage.enough(get)
                if shortfall is not None:
                    raise RunError(shortfall)
            except MocapikError as exc:
                raise _stopped(inp, done, get, exc) from None
            _report(reporter, stage.name, 1, 1)
        result.seconds["total"] = time.perf_counter() - t_start
        result.counts = outputs.write_outputs(inp, wanted, get, {
            "seconds": result.seconds, "stages_run": result.stages_run,
            "stages_cached": result.stages_cached})  # fmt: skip
    result.report = inp.out / "report.html" if "report" in inp.keys else None
    return result


def _nothing_to_do(inp: RunInputs, t_start: float) -> RunResult:
    """The result of a rerun whose outputs are all current (it returns at once)."""
    prov = json.loads((inp.out / "provenance.json").read_text("utf-8"))
    log.info("nothing changed: every stage and output is current")
    return RunResult(out=inp.out, report=inp.out / "report.html" if "report" in inp.keys else None,
                     stages_cached=list(inp.keys), counts=prov.get("counts", {}),
                     seconds={"total": time.perf_counter() - t_start})  # fmt: skip


def _compute(stage: Stage, inp: RunInputs, values: dict[str, Any], cache: StageCache,
             context: Callable[[], StageContext], result: RunResult,
             reporter: Reporter | None) -> None:  # fmt: skip
    """Compute one stage (unless an earlier stage's tasks handed it over) and cache it."""
    t0 = time.perf_counter()
    _report(reporter, stage.name, 0, 0)
    log.info("stage %s: running", stage.name)
    gc.freeze()  # what the run holds so far lives for the whole run
    if stage.name not in values:
        values[stage.name] = stage.compute(context())
    cache.store(stage.name, inp.keys[stage.name], values[stage.name])
    result.stages_run.append(stage.name)
    result.seconds[stage.name] = time.perf_counter() - t0
    log.info("stage %s: done in %.2f s", stage.name, result.seconds[stage.name])


def _stopped(inp: RunInputs, done: list[Stage], get: Getter, exc: MocapikError) -> MocapikError:
    """The error a run stops with, tables/quarantine.csv written first.

    The message says how many trials were set aside before, and why most of them were.
    """
    problems = outputs.problems(done, get)
    outputs.write_quarantine(inp.out, problems)
    if not any(p.trial_id for p in problems):
        return exc
    found = outputs.counts(done, get)
    listed = found.get("trials_listed")
    if listed is not None:  # set aside counts static and pointer trials too
        listed += found.get("static_trials_listed", 0) + found.get("pointer_trials_listed", 0)
    message = f"{exc}\n{outputs.set_aside_summary(problems, listed)}"
    # Data without targets keep their kind: the run's caller may end it at the angles.
    return NoTargetError(message) if isinstance(exc, NoTargetError) else RunError(message)


def _context(inp: RunInputs, params: Any, get: Getter, todo: set[str], cache: StageCache,
             values: dict[str, Any], stage: Stage,
             reporter: Reporter | None) -> StageContext:  # fmt: skip
    def provide(name: str, value: Any) -> None:
        if name not in stage.provides or name not in todo:
            raise RunError(f"stage {stage.name} handed over {name}, which it may not provide "
                           "or which this run does not compute")  # fmt: skip
        values[name] = value

    def folder(name: str) -> Path:
        return cache.files_folder(name, inp.keys[name])

    cache.files_folder(stage.name, inp.keys[stage.name], fresh=True)  # what a crash left
    return StageContext(
        dataset=inp.dataset, params=params, config=inp.config, get=get,
        runs=lambda name: name in todo, folder=folder,
        progress=lambda done, total: _report(reporter, stage.name, done, total),
        tasks=TaskMap(inp.execution),
        local_tasks=TaskMap(Execution(inp.execution.local_workers)),
        provide=provide,
        quarantine=lambda: outputs.quarantine(outputs.problems(stage_list(inp), get)),
        describe=lambda: outputs.provenance(inp, {}, outputs.counts(
            stage_list(inp, before=stage.name), get), {}),
    )  # fmt: skip


def stage_list(inp: RunInputs, before: str | None = None) -> list[Stage]:
    """The run's stages (those before ``before`` only, if given)."""
    names = list(inp.keys)
    if before is not None:
        names = names[: names.index(before)]
    return [BY_NAME[n] for n in names]


def _report(reporter: Reporter | None, stage: str, done: int, total: int) -> None:
    if reporter is not None:
        reporter(stage, done, total)


@contextmanager
def _long_lived_objects_frozen() -> Iterator[None]:
    """Keep the garbage collector off what the run holds (gc.freeze before each stage).

    Full collections otherwise walk the million-odd objects of the imported libraries and
    the earlier stages' results again and again, and in forked workers walking them copies the
    parent's pages. The objects stay alive as before. On the way out they are handed back to
    the collector, unless the caller had frozen objects of its own.
    """
    frozen_before = gc.get_freeze_count()
    try:
        yield
    finally:
        if frozen_before == 0:
            gc.unfreeze()


@contextmanager
def _one_blas_thread() -> Iterator[None]:
    """One BLAS thread: the cores are the workers' already, and the matrices are small.

    Two OpenBLAS threads beside the workers made the weight fit's small least squares 200x
    slower.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


@contextmanager
def _logging_to(path: Path) -> Iterator[None]:
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    try:
        yield
    finally:
        log.removeHandler(handler)
        handler.close()


def _check_out(out: Path, dataset: Path, name: str, input_hash: str, force: bool) -> None:
    """Refuse an OUT that is a file, lies inside the dataset, or holds another dataset's run.

    Another dataset: other content from another folder (or, for runs that did not record
    their folder, another name). The same folder with edited files is the same dataset.
    """
    if out.exists() and not out.is_dir():
        raise RunError(f"{out}: exists and is not a folder")
    if out.resolve().is_relative_to(dataset.resolve()):
        raise RunError(f"{out}: the output folder lies inside the dataset {dataset}, whose "
                       "files are the run's input; choose an --out outside it")  # fmt: skip
    old = previous_run(out)
    if force or old is None or old.get("input_hash") in (None, input_hash):
        return
    folder = old.get("dataset_path")
    other = (folder != str(dataset.resolve())) if folder else old.get("dataset") != name
    if other:
        raise RunError(f"{out} holds the results of another dataset ({old.get('dataset')!r}"
                       f"{' in ' + folder if folder else ''}); choose another --out, or pass "
                       "--force to replace them")  # fmt: skip


def previous_run(out: Path) -> dict[str, Any] | None:
    """The provenance.json of the run in ``out``, if there is a readable one."""
    try:
        doc = json.loads((out / "provenance.json").read_text("utf-8"))
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _dataset_name(dataset: Path, config: Config) -> str:
    """The dataset's name, once dataset.toml and the parameters that depend on it are checked."""
    from mocapik.ingest.dataset_toml import read_spec

    spec = read_spec(dataset)

    def time_step() -> tuple[str, float] | None:  # read only when the cut-off fails
        from mocapik.ingest.load import first_time_step

        return first_time_step(spec)

    check_for_dataset(config, spec.sampling_hz, time_step)
    return spec.name


def stage_keys_for(config: Config, input_hash: str, until: str = "report") -> dict[str, str]:
    """The cache key of every stage up to ``until``, in order."""
    code = code_hash()
    keys: dict[str, str] = {}
    for stage in STAGES[: STAGE_NAMES.index(until) + 1]:
        inputs = [keys[d] for d in stage.inputs] + ([input_hash] if not stage.inputs else [])
        tables = stage.params + stage.extra_params(config)
        keys[stage.name] = stage_key(stage.name, code, {t: config[t] for t in tables}, inputs)
    return keys


def stage_keys(dataset: Path, config: Config, until: str = "report") -> dict[str, str]:
    """The cache key of every stage up to ``until`` for this dataset and config."""
    return stage_keys_for(config, dataset_hash(dataset)[0], until)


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
