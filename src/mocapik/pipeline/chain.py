"""Stages 1 and 2 in one set of local workers, with no barrier between them.

Kept apart from :mod:`mocapik.pipeline.stages` so that the ingest workers can be forked
before that module (numba, the solver: 0.4-0.5 s) is imported and set up: ingest needs
neither. This process imports and sets them up beside the ingest workers, then forks the
reconstruct workers, which inherit them (:func:`mocapik.parallel.map_chained`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mocapik.ingest import IngestManifest
from mocapik.ingest.load import (
    SubjectIngest,
    ingest_one_subject,
    manifest,
    subject_tasks,
    trials_progress,
)
from mocapik.parallel import Execution, map_chained
from mocapik.pipeline.config import StageParams

if TYPE_CHECKING:
    from mocapik.measured import MeasuredTrials
    from mocapik.pipeline.stages import ReconstructResult

Progress = Callable[[int, int], None]


def run_ingest_and_reconstruct(
    root: Path, folder: Path, params: StageParams, execution: Execution,
    progress: tuple[Progress | None, Progress | None] = (None, None),
    while_waiting: Callable[[], None] | None = None, records: Path | None = None,
    prepare: Callable[[], None] | None = None,
) -> tuple[IngestManifest, ReconstructResult, float]:  # fmt: skip
    """Stages 1 and 2 with no barrier between them (:func:`mocapik.parallel.map_chained`).

    The reconstructions are queued behind the ingests. The results are those of
    :func:`mocapik.pipeline.stages.run_ingest` then
    :func:`~mocapik.pipeline.stages.run_reconstruct`: the same task functions on the same
    inputs. ``prepare``: run in this process once the ingest workers have started; it must
    import :mod:`mocapik.pipeline.stages` (the reconstruct workers, forked after it, inherit
    what it sets up). Returns both results and the seconds from the last ingest task's end to
    the end. Fork only; ``progress``: each stage's (done, total); ``while_waiting`` and
    ``records`` as in :func:`mocapik.pipeline.stages.run_ingest`.
    """
    work = subject_tasks(root, params.ingest, folder, records)
    spec = work.dataset.spec
    on_ingest, on_reconstruct = progress
    ingest_progress = trials_progress(work, on_ingest)
    last_ingest = [time.perf_counter()]

    def reconstruct_task(k: int, part: SubjectIngest) -> Any:
        from mocapik.pipeline import stages  # imported by prepare() by now

        if part.anthropometry is None:  # set aside: no file
            return None
        return stages._subject_work(Path(folder) / work.files[k], part.subject_id,
                                    part.anthropometry, spec, params)  # fmt: skip

    def trials_done(done: int, total: int) -> None:
        if done == total:
            last_ingest[0] = time.perf_counter()
        ingest_progress(done, total)

    parts, measured = map_chained(ingest_one_subject, work.tasks, reconstruct_task,
                                  reconstruct_subject, execution.workers, (trials_done, None),
                                  while_waiting, prepare)  # fmt: skip
    from mocapik.measured import concat_measured
    from mocapik.pipeline.stages import ReconstructResult, summarise

    ing = manifest(work.dataset, list(zip(work.files, parts, strict=True)),
                   list(work.dataset.problems))  # fmt: skip
    if on_reconstruct is not None:
        on_reconstruct(len(measured), len(measured))
    subjects = [measured[k] for k in sorted(measured)]  # by subject id, as ing.files
    rec = ReconstructResult(concat_measured(subjects, spec.sampling_hz), spec.name,
                            len(ing.anthropometry), summarise(ing))  # fmt: skip
    return ing, rec, time.perf_counter() - last_ingest[0]


def reconstruct_subject(work: Any) -> MeasuredTrials:
    """:func:`mocapik.pipeline.stages._reconstruct_subject` (imported by ``prepare``).

    Named here so that this module need not import the stages before the ingest workers fork.
    """
    from mocapik.pipeline.stages import _reconstruct_subject

    return _reconstruct_subject(work)
