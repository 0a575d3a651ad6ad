"""What a stage is to the runner: a record of its inputs, parameters, compute and outputs.

The runner (:mod:`mocapik.pipeline.runner`) loops over a table of these
(:data:`mocapik.pipeline.stages.STAGES`) and knows nothing else of any stage: adding a stage is
adding a record.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar, Union

from mocapik.parallel import Execution, map_ordered

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

    from mocapik.ingest.problems import Problem
    from mocapik.pipeline.config import Config, StageParams

T = TypeVar("T")
R = TypeVar("R")

Getter = Callable[[str], Any]  # a stage's result by name (loaded from the cache if need be)
Progress = Callable[[int, int], None]  # (items done, items)
# An output file's content: a table (written as CSV), bytes, or Arrow batches (Parquet).
Output = Union["pd.DataFrame", bytes, Iterator["pa.RecordBatch"]]


class TaskMap:
    """Runs independent tasks as the run was asked to (:func:`mocapik.parallel.map_ordered`)."""

    def __init__(self, execution: Execution) -> None:
        self.execution = execution

    @property
    def workers(self) -> int:
        """Threads a compiled stage may use in this process."""
        return self.execution.workers

    def __call__(self, fn: Callable[[T], R], tasks: Sequence[T],
                 progress: Progress | None = None) -> list[R]:  # fmt: skip
        """``[fn(t) for t in tasks]``, in task order, wherever the tasks run."""
        return map_ordered(fn, tasks, self.execution, progress)


@dataclass(frozen=True, eq=False)
class StageContext:
    """What a stage's compute may use.

    Attributes:
        dataset: the dataset directory.
        params: every stage's typed parameters.
        config: the parameters as read (for provenance).
        get: an earlier stage's result.
        runs: whether a stage is computed in this run (not taken from the cache).
        folder: a stage's folder for files beside its cache entry (emptied before it runs).
        progress: this stage's progress callback.
        tasks: the run's executor (a process pool, Dask, or this process).
        local_tasks: an executor on this machine, for work that needs no shared filesystem.
        provide: hand over a later stage's result computed here (see :attr:`Stage.provides`).
        quarantine: every trial set aside so far, as tables/quarantine.csv has it.
        describe: the run's provenance so far (inputs, parameters, counts, versions).
    """

    dataset: Path
    params: StageParams
    config: Config
    get: Getter
    runs: Callable[[str], bool]
    folder: Callable[[str], Path]
    progress: Progress
    tasks: TaskMap
    local_tasks: TaskMap
    provide: Callable[[str, Any], None]
    quarantine: Callable[[], pd.DataFrame]
    describe: Callable[[], dict[str, Any]]


def _nothing(_: Getter) -> dict[str, Any]:
    return {}


def _no_problems(_: Getter) -> list[Problem]:
    return []


@dataclass(frozen=True)
class Stage:
    """One stage of the pipeline.

    Attributes:
        name: the stage's name (cache entries, provenance, ``--until``).
        inputs: the stages whose results its compute takes (their keys are in its key).
        params: the config tables in its key.
        compute: its result from a :class:`StageContext` (picklable: it is cached).
        outputs: the files its result gives, by path under OUT.
        problems: the trials and files it set aside (tables/quarantine.csv).
        counts: figures for provenance.json and the run's summary.
        provides: later stages whose results its compute may hand over (tasks fused across
            stages, such as ingest and reconstruct of one subject in one task).
        extra_params: config tables in its key that depend on the config.
        enough: once it is done, why the run cannot go on (too few trials left), or None.
    """

    name: str
    inputs: tuple[str, ...]
    params: tuple[str, ...]
    compute: Callable[[StageContext], Any]
    outputs: Callable[[Getter], dict[str, Output]] = _nothing
    problems: Callable[[Getter], list[Problem]] = _no_problems
    counts: Callable[[Getter], dict[str, Any]] = _nothing
    provides: tuple[str, ...] = ()
    extra_params: Callable[[Config], tuple[str, ...]] = field(default=lambda _: ())
    enough: Callable[[Getter], str | None] = field(default=lambda _: None)
