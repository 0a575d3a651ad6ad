"""The ``mocapik`` command: wiring only; each command lives in its own module."""

from __future__ import annotations

import typer

from mocapik import __version__
from mocapik.cli import export_cmd, model_cmd, predict_cmd, run_cmd, synth_cmd

app = typer.Typer(
    name="mocapik",
    help="Head-hand coordination in seated reaches by differential inverse kinematics.",
    no_args_is_help=True,
    add_completion=False,
)
app.add_typer(model_cmd.app, name="model")
app.command("synth")(synth_cmd.synth)
app.command("run")(run_cmd.run_command)
app.command("reconstruct")(run_cmd.reconstruct_command)
app.command("simulate")(run_cmd.simulate_command)
app.command("export")(export_cmd.export_command)
app.command("sweep")(run_cmd.sweep_command)
app.command("predict")(predict_cmd.predict_command)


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
