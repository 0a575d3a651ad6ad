"""The ``mocapik`` command: wiring only; each command lives in its own module."""

from __future__ import annotations

import atexit
import os
import sys

import typer

from mocapik import __version__
from mocapik.cli import (
    check_cmd,
    export_cmd,
    init_cmd,
    model_cmd,
    power_cmd,
    predict_cmd,
    run_cmd,
    synth_cmd,
)

app = typer.Typer(
    name="mocapik",
    help="Head-hand coordination in seated reaches by differential inverse kinematics.",
    no_args_is_help=True,
    add_completion=False,
    rich_markup_mode=None,  # help text prints as written: mocapik[dask], DATASET:ID
)
app.add_typer(model_cmd.app, name="model")
app.command("synth")(synth_cmd.synth)
app.command("run")(run_cmd.run_command)
app.command("init")(init_cmd.init_command)
app.command("check")(check_cmd.check_command)
app.command("reconstruct")(run_cmd.reconstruct_command)
app.command("simulate")(run_cmd.simulate_command)
app.command("export")(export_cmd.export_command)
app.command("sweep")(run_cmd.sweep_command)
app.command("predict")(predict_cmd.predict_command)
app.command("power")(power_cmd.power_command)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"mocapik {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Head-hand coordination in seated reaches by differential inverse kinematics."""


def entry() -> None:
    """The console script: :data:`app`, then a quick exit once its work is done.

    The exit handlers still run and the standard streams are flushed; what is skipped is the
    interpreter's teardown of every imported module (some 2,000 with scipy, pandas, matplotlib
    and numba), which took 0.6 s after each run on the 2-core machine. Everything the commands
    write is closed and renamed into place before they return. In-process callers (tests,
    notebooks) use :data:`app` and keep the normal exit.
    """
    try:
        app()
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if exc.code is not None and not isinstance(exc.code, int):
            print(exc.code, file=sys.stderr)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # closed or broken pipe: nothing more can be said
            pass
    os._exit(code)
