"""``mocapik run`` (and ``reconstruct``, ``simulate``: the same pipeline, stopped earlier)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from mocapik.errors import MocapikError

if TYPE_CHECKING:
    from mocapik.pipeline.runner import RunResult

DATASET_ARG = typer.Argument(None, help="Dataset directory (default: the built-in synthetic one).")
OUT_OPT = typer.Option(None, "--out", help="Output folder (default: ./reports/<dataset name>/).")
CONFIG_OPT = typer.Option(None, "--config", help="TOML file of parameters (pipeline/default.toml).")
SET_OPT = typer.Option(None, "--set", help="Override one parameter: stage.key=value (repeatable).")
FORCE_OPT = typer.Option(False, "--force", help="Recompute every stage, ignoring the cache.")
QUIET_OPT = typer.Option(False, "--quiet", help="No progress or summary; print only the path.")
WORKERS_OPT = typer.Option(None, "--workers", help="Worker processes (default: every core).")
SCHEDULER_OPT = typer.Option(
    None, "--scheduler", help="Dask scheduler, tcp://HOST:PORT (needs mocapik[dask])."
)


def _execute(dataset: Path | None, out: Path | None, config: Path | None, sets: list[str] | None,
             force: bool, quiet: bool, until: str, workers: int | None = None,
             scheduler: str | None = None) -> RunResult:  # fmt: skip
    from mocapik.api import run

    console = Console(stderr=True)
    progress = Progress(
        TextColumn("{task.description:<12}"), BarColumn(), MofNCompleteColumn(),
        TimeElapsedColumn(), TimeRemainingColumn(), console=console, disable=quiet,
        transient=False,
    )  # fmt: skip
    tasks: dict[str, TaskID] = {}

    totals: dict[str, int] = {}

    def reporter(stage: str, done: int, total: int) -> None:
        # (0, 0): the stage started; (1, 1): it ended; otherwise items done of total.
        if stage not in tasks:
            tasks[stage] = progress.add_task(stage, total=None)
        if (done, total) == (1, 1) and totals.get(stage, 1) > 1:
            done = total = totals[stage]
        if total > 0:
            totals[stage] = total
            progress.update(tasks[stage], completed=done, total=total)

    try:
        with progress:
            result = run(dataset, out, config_file=config, overrides=sets, force=force,
                         until=until, reporter=reporter, workers=workers,
                         scheduler=scheduler)  # fmt: skip
    except MocapikError as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}", highlight=False, soft_wrap=True)
        raise typer.Exit(code=2) from None
    except Exception as exc:  # a bug: one line here, the traceback in run.log
        console.print(
            f"[red]error:[/red] unexpected {type(exc).__name__}: {escape(str(exc))} (the traceback "
            "is in the output folder's run.log; please report it)",
            highlight=False,
            soft_wrap=True,
        )
        raise typer.Exit(code=3) from None
    if not quiet:
        _summary(console, result)
    return result


def _summary(console: Console, result: RunResult) -> None:
    c = result.counts
    ran = ", ".join(result.stages_run) or "none (everything was cached)"
    console.print(f"stages run: {ran}; {result.seconds.get('total', 0.0):.1f} s", highlight=False,
                  markup=False)  # fmt: skip
    if c:
        at_ingest, by_fit = c.get("trials_set_aside", 0), c.get("trials_set_aside_by_the_fit")
        aside = f"set aside {at_ingest}" if by_fit is None else (
            f"set aside {at_ingest + by_fit} ({at_ingest} at ingest, {by_fit} by the fit)")
        parts = [f"subjects {c.get('subjects', 0)}; trials listed {c.get('trials_listed', 0)}",
                 aside]  # fmt: skip
        for key, label in (("trials_reconstructed", "reconstructed"),
                           ("trials_without_target", "without a target (angles only)"),
                           ("trials_failed_simulation", "failed in simulation"),
                           ("trials_in_statistics", "in the statistics")):  # fmt: skip
            if key in c and (c[key] or key != "trials_without_target"):  # what was counted
                parts.append(f"{label} {c[key]}")
        console.print(", ".join(parts), highlight=False, markup=False)
        if c.get("verdict"):
            console.print(f"verdict: {c['verdict']}: {c.get('verdict_reason', '')} "
                          "(tables/verdict.csv; the rule: docs/verdict.md)", highlight=False,
                          markup=False)  # fmt: skip
        if c.get("stopped"):
            console.print(f"stopped after reconstruct: {c['stopped']}", highlight=False,
                          markup=False)  # fmt: skip
        if c.get("design_warning"):
            console.print(f"warning: {c['design_warning']}", highlight=False, markup=False)
        if c.get("files_unlisted"):
            console.print(f"{c['files_unlisted']} raw file(s) not listed in trials.csv were "
                          "ignored (tables/quarantine.csv names them)", highlight=False,
                          markup=False)  # fmt: skip
    console.print(f"results in {result.out} (tables/, data/, provenance.json, run.log)",
                  highlight=False, markup=False)  # fmt: skip


def run_command(
    dataset: Path | None = DATASET_ARG, out: Path | None = OUT_OPT,
    config: Path | None = CONFIG_OPT, set_: list[str] | None = SET_OPT,
    force: bool = FORCE_OPT, quiet: bool = QUIET_OPT, workers: int | None = WORKERS_OPT,
    scheduler: str | None = SCHEDULER_OPT,
) -> None:  # fmt: skip
    """Run every stage, from raw tracker files to report.html; prints the report's path last.

    Recordings without targets end at their joint angles (prints that file's path).
    """
    result = _execute(dataset, out, config, set_, force, quiet, "report", workers,
                      scheduler)
    typer.echo(str(result.report if result.report is not None
                   else result.out / "data" / "joint_angles.parquet"))


def reconstruct_command(
    dataset: Path | None = DATASET_ARG, out: Path | None = OUT_OPT,
    config: Path | None = CONFIG_OPT, set_: list[str] | None = SET_OPT,
    force: bool = FORCE_OPT, quiet: bool = QUIET_OPT, workers: int | None = WORKERS_OPT,
    scheduler: str | None = SCHEDULER_OPT,
) -> None:  # fmt: skip
    """Ingest and reconstruct only: data/joint_angles.parquet and tables/quarantine.csv."""
    result = _execute(dataset, out, config, set_, force, quiet, "reconstruct", workers,
                      scheduler)
    typer.echo(str(result.out / "data" / "joint_angles.parquet"))


def simulate_command(
    dataset: Path | None = DATASET_ARG, out: Path | None = OUT_OPT,
    config: Path | None = CONFIG_OPT, set_: list[str] | None = SET_OPT,
    force: bool = FORCE_OPT, quiet: bool = QUIET_OPT, workers: int | None = WORKERS_OPT,
    scheduler: str | None = SCHEDULER_OPT,
) -> None:  # fmt: skip
    """Run up to the simulated models and their errors (tables/trial_errors.csv)."""
    result = _execute(dataset, out, config, set_, force, quiet, "evaluate", workers,
                      scheduler)
    typer.echo(str(result.out / "tables" / "trial_errors.csv"))


__all__ = ["reconstruct_command", "run_command", "simulate_command"]


def sweep_command(
    dataset: Path | None = DATASET_ARG, out: Path | None = OUT_OPT,
    config: Path | None = CONFIG_OPT,
    set_: list[str] = typer.Option(..., "--set", help="stage.key=v1,v2,... (repeatable: a grid)."),
    quiet: bool = QUIET_OPT, workers: int | None = WORKERS_OPT,
    scheduler: str | None = SCHEDULER_OPT, force: bool = FORCE_OPT,
) -> None:  # fmt: skip
    """Run a grid of parameter values; writes OUT/sweep.csv (one row per point and joint)."""
    from mocapik.api import resolve_dataset, resolve_out
    from mocapik.parallel import Execution, default_workers
    from mocapik.sweep import sweep

    console = Console(stderr=True)
    try:
        dataset = resolve_dataset(dataset)
        target = out if out is not None else resolve_out(dataset, None) / "sweep"
        execution = Execution(workers or default_workers(), scheduler)

        def point_done(k: int, n: int, point: dict[str, str], result: RunResult) -> None:
            if quiet:
                return
            ran = ", ".join(result.stages_run) or "none (cached)"
            values = " ".join(f"{key}={value}" for key, value in point.items())
            console.print(f"point {k}/{n} {values}: {result.seconds.get('total', 0.0):.1f} s; "
                          f"stages run: {ran}", highlight=False, markup=False)  # fmt: skip

        path = sweep(dataset, target, set_, config_file=config, execution=execution,
                     force=force, on_point=point_done)  # fmt: skip
    except MocapikError as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}", highlight=False, soft_wrap=True)
        raise typer.Exit(code=2) from None
    if not quiet:
        console.print(f"one row per point and joint (Table 2's columns) in {path}",
                      highlight=False, markup=False)  # fmt: skip
    typer.echo(str(path))
