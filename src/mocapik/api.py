"""The Python API: :func:`run` does what ``mocapik run`` does, for notebooks and scripts."""

from __future__ import annotations

import hashlib
from pathlib import Path

from mocapik.pipeline.config import load_config
from mocapik.pipeline.runner import Reporter, RunResult, run_pipeline
from mocapik.pipeline.stages import NoTargetError


def default_out(dataset_name: str, dataset: Path | None = None) -> Path:
    """Where results go without ``--out``: ``./reports/<dataset name>/``.

    The name is made safe for a folder (no separators, no leading dots: a dataset named
    ``..`` does not write into the working directory). When that folder holds the results
    of a dataset in another folder, ``<dataset name>-<8 hex digits of this one's path>``
    instead, so two datasets of one name never replace each other's results.
    """
    from mocapik.pipeline.runner import previous_run

    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in dataset_name)
    safe = safe.lstrip(".") or "dataset"
    out = Path("reports") / safe
    if dataset is None:
        return out
    here = str(Path(dataset).resolve())
    old = previous_run(out)
    if old is None or old.get("dataset_path") in (None, here):
        return out
    return out.with_name(f"{safe}-{hashlib.sha256(here.encode()).hexdigest()[:8]}")


def resolve_dataset(dataset: str | Path | None, reporter: Reporter | None = None) -> Path:
    """The dataset folder, or the built-in synthetic dataset (generated once) for None.

    ``reporter``: told of the built-in dataset's generation, as stage ``builtin data``.
    """
    if dataset is None:
        from mocapik.synth.builtin import builtin_dataset

        def progress(done: int, total: int) -> None:
            if reporter is not None:
                reporter("builtin data", done, total)

        return builtin_dataset(progress=progress)
    return Path(dataset)


def resolve_out(dataset: Path, out: str | Path | None) -> Path:
    """``out``, or ``./reports/<dataset name>/`` for None."""
    if out is not None:
        return Path(out)
    from mocapik.ingest.dataset_toml import read_spec  # pandas: only when needed

    return default_out(read_spec(dataset).name, dataset)


def run(
    dataset: str | Path | None = None,
    out: str | Path | None = None,
    *,
    config_file: str | Path | None = None,
    overrides: list[str] | None = None,
    force: bool = False,
    until: str = "report",
    reporter: Reporter | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
) -> RunResult:
    """Run the pipeline (see :mod:`mocapik.pipeline.runner`).

    Args:
        dataset: a dataset directory; None runs the built-in synthetic dataset (generated once
            into the user cache, see :mod:`mocapik.synth.builtin`).
        out: the output folder; None gives ``./reports/<dataset name>/``.
        config_file: a TOML file of parameters overriding ``pipeline/default.toml``.
        overrides: ``stage.key=value`` strings, applied last.
        force: recompute every stage even if cached.
        until: the last stage to run (``reconstruct``, ``simulate``, ... ``report``).
        reporter: progress callback ``(stage, done, total)``.
        workers: local worker processes and threads (default: every core); results are the
            same for any number.
        scheduler: a Dask scheduler address (``tcp://host:port``) to run the chunked stages
            on (needs ``mocapik[dask]``).
    """
    from mocapik.parallel import Execution, default_workers

    dataset = resolve_dataset(dataset, reporter)
    config = load_config(Path(config_file) if config_file is not None else None, overrides,
                         validate=False)  # fmt: skip
    target = resolve_out(dataset, out)
    execution = Execution(workers if workers is not None else default_workers(), scheduler)
    try:
        return run_pipeline(dataset, target, config, force=force, until=until,
                            reporter=reporter, execution=execution)  # fmt: skip
    except NoTargetError as exc:
        if until != "report":  # a simulation asked for by name needs targets
            raise
        # A whole run of recordings without targets gives what they hold, as `mocapik
        # reconstruct` does: the stages up to the angles (cached now) and what stopped it.
        done = run_pipeline(dataset, target, config, until="reconstruct", reporter=reporter,
                            execution=execution)  # fmt: skip
        done.counts["stopped"] = str(exc).split("\n")[0]
        return done
