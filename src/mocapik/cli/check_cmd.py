"""``mocapik check``: every problem a run would meet at ingest, at once, without running it."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.console import Console

from mocapik.cli.run_cmd import CONFIG_OPT, DATASET_ARG, SET_OPT, WORKERS_OPT
from mocapik.errors import MocapikError

if TYPE_CHECKING:  # pandas, with the problems: loaded when the check runs
    from mocapik.ingest.problems import Problem

NEXT_STEP = {
    "parameters": "change the parameter (--config, --set) or dataset.toml's [tracker]",
    "dataset.toml": "edit dataset.toml",
    "subjects.csv": "edit that row of subjects.csv",
    "landmarks.csv": "edit that row of landmarks.csv",
    "trials.csv": "edit that row of trials.csv",
}
TAKE_OUT = "take its row out of trials.csv (the run sets the trial aside and goes on)"
RAW_STEP = f"fix or export the raw file again, or {TAKE_OUT}"


GAP = re.compile(r"has no records for (\d+(?:\.\d+)?) s .*ingest\.max_gap_s fills")
BAD_SUBJECT = re.compile(r"^set aside: subject (.*) in (.*) cannot be used")


def _next_step(problem: Problem) -> str:
    if problem.row is None and problem.file.endswith(".csv") and problem.file in NEXT_STEP:
        return f"edit {problem.file}"  # of the table as a whole: no row to point at
    from mocapik.ingest.cleaning import EDGE_WORDS  # loaded with the check already

    bad = BAD_SUBJECT.search(problem.message)
    if bad:  # the subject's own rows are the problem, said above: not the raw file
        return f"edit subject {bad.group(1)} in {bad.group(2)} (its problem is listed)"
    gap = GAP.search(problem.message)
    edge = any(words in problem.message for words in EDGE_WORDS.values())
    if gap and not edge and problem.file not in NEXT_STEP:  # an edge's loss: no filling helps
        wider = math.ceil(float(gap.group(1)) * 20.0 + 1e-9) / 20.0  # the next 0.05 s up
        return (f"fill the gap in the capture software, or let the run interpolate across it "
                f"(--set ingest.max_gap_s={wider:g}, every gap up to that), or {TAKE_OUT}")
    return NEXT_STEP.get(problem.file, RAW_STEP)


def check_command(
    dataset: Path | None = DATASET_ARG, config: Path | None = CONFIG_OPT,
    set_: list[str] | None = SET_OPT, workers: int | None = WORKERS_OPT,
    quick: bool = typer.Option(
        False, "--quick", help="The parameters, dataset.toml and the tables only; no raw file "
                               "is read."),
) -> None:  # fmt: skip
    """Check a dataset as a run would: every problem at once (exit 2), or a summary (exit 0)."""
    from mocapik.api import resolve_dataset
    from mocapik.check import check_dataset
    from mocapik.parallel import Execution, default_workers

    console = Console(stderr=False, highlight=False, soft_wrap=True)
    start = time.perf_counter()
    try:
        root = resolve_dataset(None if dataset is None else str(dataset))
        report = check_dataset(root, config, set_ or [], quick=quick,
                               execution=Execution(workers or default_workers()))  # fmt: skip
    except MocapikError as exc:
        console.print(f"error: {exc}", markup=False)
        raise typer.Exit(code=2) from None
    seconds = time.perf_counter() - start
    for note in report.notes:
        console.print(f"note: {note}", markup=False)
    if report.problems:
        fatal = sum(p.fatal for p in report.problems)
        for p in report.problems:
            kind = "stops the run" if p.fatal else "set aside"
            console.print(f"{p} [{kind}; next: {_next_step(p)}]", markup=False)
        later = "" if report.read_raw or quick else (" (the raw files are read once these are "
                                                     "fixed)")  # fmt: skip
        console.print(f"{len(report.problems)} problem(s), {fatal} of them stopping the run"
                      f"{later}; checked in {seconds:.1f} s", markup=False)  # fmt: skip
        raise typer.Exit(code=2)
    for line in report.summary:
        console.print(line, markup=False)
    read = "the raw files read and cleaned as a run would" if report.read_raw else (
        "the raw files not read (--quick)")  # fmt: skip
    console.print(f"no problem found ({read}; the fit's quality gate needs the run); checked "
                  f"in {seconds:.1f} s", markup=False)  # fmt: skip
