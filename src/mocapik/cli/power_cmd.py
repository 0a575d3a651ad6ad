"""``mocapik power``: the probability of each verdict under each truth, for a planned design."""

from __future__ import annotations

import time
from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from mocapik.cli.run_cmd import QUIET_OPT, SCHEDULER_OPT, WORKERS_OPT
from mocapik.errors import MocapikError


def power_command(
    out: Path = typer.Option(Path("reports/power"), "--out",
                             help="Output folder (outcomes of every seed are kept there)."),
    subjects: str = typer.Option("10", "--subjects",
                                 help="Subjects per study; several, comma-separated, for a "
                                      "curve (e.g. 4,6,8,10)."),
    repetitions: int = typer.Option(3, "--repetitions", help="Repetitions of each target."),
    seeds: int = typer.Option(20, "--seeds", help="Studies per truth and number of subjects."),
    truth: str = typer.Option("coordinated,noncoordinated,joint-space", "--truth",
                              help="The truths to generate, comma-separated."),
    noise_scale: float | None = typer.Option(
        None, "--noise-scale", help="Tracker noise as a multiple of mocapik synth's (default 1,"
                                    " or the pilot's with --like)."),
    like: Path | None = typer.Option(
        None, "--like", help="A pilot dataset: its subjects, repetitions and noise are the "
                             "defaults of those options."),
    quiet: bool = QUIET_OPT, workers: int | None = WORKERS_OPT,
    scheduler: str | None = SCHEDULER_OPT,
) -> None:  # fmt: skip
    """Can this design tell the models apart? Studies under each truth, run to a verdict.

    Writes OUT/power_verdicts.csv, OUT/power_joints.csv and OUT/power.png (docs/power.md).
    """
    from mocapik.parallel import Execution, default_workers
    from mocapik.power import Design, power
    from mocapik.power import like as from_pilot

    console = Console(stderr=True, highlight=False, soft_wrap=True)
    start = time.perf_counter()
    try:
        counts = tuple(int(v) for v in subjects.split(",") if v.strip())
        reps, scale, variability = repetitions, noise_scale, 1.0
        if like is not None:
            pilot = from_pilot(like, out)
            if not quiet:
                console.print(f"pilot {like}: {pilot.subjects} subjects, {pilot.repetitions} "
                              f"repetitions, median residual {pilot.residual_mm:.2f} mm against "
                              f"{pilot.reference_residual_mm:.2f} mm at the default noise: "
                              f"noise scale {pilot.noise_scale:g}; peak-speed regression error "
                              f"{pilot.spread:.3f} against {pilot.reference_spread:.3f}: "
                              f"variability scale {pilot.variability_scale:g}",
                              markup=False)  # fmt: skip
            counts = counts if subjects != "10" else (pilot.subjects,)
            reps = repetitions if repetitions != 3 else pilot.repetitions
            scale = scale if scale is not None else pilot.noise_scale
            variability = pilot.variability_scale
        design = Design(subjects=counts, repetitions=reps,
                        noise_scale=1.0 if scale is None else scale, seeds=seeds,
                        truths=tuple(t.strip() for t in truth.split(",") if t.strip()),
                        variability_scale=variability)  # fmt: skip
        execution = Execution(workers or default_workers(), scheduler)
        bar = Progress(TextColumn("studies"), BarColumn(), MofNCompleteColumn(),
                       TimeElapsedColumn(), TimeRemainingColumn(), console=console,
                       disable=quiet)  # fmt: skip
        with bar:
            task = bar.add_task("studies", total=None)
            tables = power(design, out, execution,
                           lambda done, total: bar.update(task, completed=done, total=total))
    except ValueError as exc:
        console.print(f"[red]error:[/red] --subjects: {escape(str(exc))}")
        raise typer.Exit(code=2) from None
    except MocapikError as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(code=2) from None
    if not quiet:
        table = tables["power_verdicts.csv"]
        for row in table.itertuples(index=False):
            shares = ", ".join(f"{v} {getattr(row, f'p_{v}'):.0%}"
                               for v in ("coordinated", "noncoordinated", "neither", "undecided"))
            console.print(f"{row.truth} truth, {row.subjects} subjects, {row.seeds} seeds: "
                          f"{shares} (right: {row.p_right:.0%})", markup=False)  # fmt: skip
        console.print(f"{time.perf_counter() - start:.0f} s; tables and power.png in {out}",
                      markup=False)
    typer.echo(str(out / "power_verdicts.csv"))
