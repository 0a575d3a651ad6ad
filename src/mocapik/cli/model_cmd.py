"""``mocapik model``: export the linkage for other tools."""

from __future__ import annotations

import csv
from pathlib import Path

import typer

from mocapik.anthropometry import from_stature
from mocapik.atomic import write_text_atomic
from mocapik.errors import MocapikError
from mocapik.linkage import Linkage, build_linkage

app = typer.Typer(help="The 14-DOF linkage: export it as URDF (Pinocchio, ROS).",
                  rich_markup_mode=None)  # fmt: skip

FORMATS = ("urdf", "osim")


class SubjectError(MocapikError):
    """A ``DATASET:ID`` subject reference that cannot be resolved."""


def subject_linkage(spec: str) -> Linkage:
    """The linkage of subject ``ID`` of ``DATASET`` (``spec`` = ``DATASET:ID``), from stature.

    Measured segment lengths from landmark distances replace these once the dataset has been
    ingested (the reconstruction stage); here the subject's stature from subjects.csv is used.
    """
    dataset, sep, subject = spec.rpartition(":")
    if not sep or not dataset or not subject:
        raise SubjectError(f"--subject must be DATASET:ID (e.g. data/study:S01), got {spec!r}")
    table = Path(dataset) / "subjects.csv"
    if not table.is_file():
        raise SubjectError(f"{table}: not found (is {dataset!r} a mocapik dataset directory?)")
    with table.open(newline="", encoding="utf-8") as fh:
        for row_no, row in enumerate(csv.DictReader(fh), start=2):
            if row.get("subject_id") == subject:
                try:
                    stature_cm = float(row["stature_cm"])
                except (KeyError, TypeError, ValueError):
                    raise SubjectError(
                        f"{table}, row {row_no}, column stature_cm: expected a number in cm, "
                        f"got {row.get('stature_cm')!r}"
                    ) from None
                return build_linkage(from_stature(stature_cm / 100.0))
    raise SubjectError(f"{table}: no subject_id {subject!r}")


@app.command("export")
def export(
    out: Path = typer.Argument(..., help="Output file, e.g. linkage.urdf."),
    fmt: str = typer.Option("urdf", "--format", help=f"One of: {', '.join(FORMATS)}."),
    stature_cm: float = typer.Option(175.0, "--stature-cm", help="Scale the linkage to this."),
    subject: str | None = typer.Option(
        None, "--subject", help="DATASET:ID: the linkage of that subject (overrides stature)."
    ),
) -> None:
    """Write the linkage as URDF (Pinocchio, ROS) or an OpenSim 4 model (.osim)."""
    try:
        if fmt not in FORMATS:
            raise MocapikError(f"unknown --format {fmt!r}; expected one of {', '.join(FORMATS)}")
        if subject is not None:
            linkage = subject_linkage(subject)
        elif not 100.0 <= stature_cm <= 250.0:
            raise MocapikError(f"--stature-cm must be within [100, 250] cm, got {stature_cm}")
        else:
            linkage = build_linkage(from_stature(stature_cm / 100.0))
        if fmt == "osim":
            from mocapik.osim import to_osim

            write_text_atomic(out, to_osim(linkage, out.stem))
        else:
            from mocapik.urdf import to_urdf  # scipy: imported when used

            write_text_atomic(out, to_urdf(linkage))
    except MocapikError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(code=2) from None
    typer.echo(str(out))
