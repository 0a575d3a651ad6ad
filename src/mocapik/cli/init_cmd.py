"""``mocapik init RAW_DIR --out DATASET``: a dataset directory from a folder of recordings."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

from mocapik.errors import MocapikError


def init_command(
    raw: Path = typer.Argument(..., help="The folder of raw recordings (never changed)."),
    out: Path = typer.Option(..., "--out", help="The dataset directory to write."),
    force: bool = typer.Option(False, "--force", help="Replace an existing --out."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress or summary."),
) -> None:  # fmt: skip
    """Survey RAW_DIR and write a dataset: what the files tell, and EDIT on the rest."""
    from mocapik.survey.init import init_dataset

    console = Console(stderr=True, highlight=False, soft_wrap=True)
    bar = Progress(TextColumn("survey"), BarColumn(), MofNCompleteColumn(), console=console,
                   disable=quiet)  # fmt: skip
    try:
        with bar:
            task = bar.add_task("survey", total=None)
            survey = init_dataset(raw, out, force=force,
                                  progress=lambda d, t: bar.update(task, completed=d, total=t))
    except MocapikError as exc:
        console.print(f"[red]error:[/red] {escape(str(exc))}")
        raise typer.Exit(code=2) from None
    if not quiet:
        n = sum(len(f) for f in survey.subjects.values())
        console.print(f"{n} files, {len(survey.subjects)} subjects, kind {survey.kind}",
                      markup=False)
        for note in survey.notes:
            console.print(f"note: {note}", markup=False)
        for edit in survey.edits:
            console.print(f"EDIT: {edit}", markup=False)
        if not survey.edits:
            console.print("nothing to edit: mocapik check, then mocapik run", markup=False)
        console.print(f"dataset in {out} (init_notes.md lists every file's facts)",
                      markup=False)
    typer.echo(str(out))
