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


def subject_linkage(spec: str) -> tuple[Linkage, str]:
    """The linkage of subject ``ID`` of ``DATASET`` (``spec`` = ``DATASET:ID``), and what it is.

    Of a dataset (dataset.toml beside subjects.csv): the subject calibrated as a run calibrates
    it (its static trial, else its reaches' lengths on the template's directions). Of a folder
    with subjects.csv alone: the stature template, and the note says so.
    """
    dataset, sep, subject = spec.rpartition(":")
    if not sep or not dataset or not subject:
        raise SubjectError(f"--subject must be DATASET:ID (e.g. data/study:S01), got {spec!r}")
    if (Path(dataset) / "dataset.toml").is_file():
        return _calibrated(Path(dataset), subject)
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
                return build_linkage(from_stature(stature_cm / 100.0)), (
                    f"{dataset} has no dataset.toml: the stature template scaled to "
                    f"{stature_cm:g} cm, not a calibrated linkage")  # fmt: skip
    raise SubjectError(f"{table}: no subject_id {subject!r}")


def _calibrated(dataset: Path, subject: str) -> tuple[Linkage, str]:
    """The subject's linkage as a run of ``dataset`` calibrates it, and how it was calibrated.

    Raises:
        SubjectError: no such subject, or it was set aside at ingest (with the reasons).
    """
    from mocapik.ingest.load import clean_subject, subject_tasks

    work = subject_tasks(dataset)
    task = next((t for t in work.tasks if str(t.rows["subject_id"].iloc[0]) == subject), None)
    mine = [p.message for p in work.dataset.problems if p.subject_id == subject]
    if task is None:
        why = f": {mine[0]}" if mine else ""
        raise SubjectError(f"{dataset}: no usable reach trials of subject {subject!r}{why}")
    part = clean_subject(task)
    if part.anthropometry is None:
        reasons = sorted({p.message for p in part.problems})
        raise SubjectError(f"{dataset}: subject {subject!r} was set aside at ingest: "
                           f"{reasons[0] if reasons else 'no usable trial'}")  # fmt: skip
    sources = {str(row[3]) for row in part.calibration}
    how = ("calibrated from its static trial" if sources == {"static"} else
           "its reaches' segment lengths on the stature template's directions (no static "
           "trial)" if sources == {"template"} else f"calibrated from its {', '.join(sources)}")
    return build_linkage(part.anthropometry), f"subject {subject} of {dataset}: {how}"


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
            linkage, note = subject_linkage(subject)
            typer.echo(f"note: {note}", err=True)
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
