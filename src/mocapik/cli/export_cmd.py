"""``mocapik export DATASET --format mot|trc``: the dataset in OpenSim's file formats."""

from __future__ import annotations

from pathlib import Path

import typer

from mocapik.errors import MocapikError

FORMATS = ("mot", "trc")


def export_command(
    dataset: Path | None = typer.Argument(
        None, help="Dataset directory (default: the built-in synthetic one)."),
    fmt: str = typer.Option("mot", "--format", help="mot (joint angles) or trc (landmarks)."),
    out: Path | None = typer.Option(None, "--out", help="Output folder of the run (cache)."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress output."),
) -> None:
    """Write one OpenSim file per trial, and each subject's .osim model, under OUT/opensim/.

    ``mot``: reconstructed joint angles (degrees; coordinates named as the joint columns);
    ``trc``: landmark paths in the lab frame (metres). Reuses the cached stages in OUT.
    """
    from mocapik.api import resolve_dataset, resolve_out, run
    from mocapik.atomic import path_inside, write_text_atomic
    from mocapik.export import mot_text, trc_text
    from mocapik.osim import to_osim
    from mocapik.pipeline.runner import ingest_folder, load_stage

    try:
        if fmt not in FORMATS:
            raise MocapikError(f"unknown --format {fmt!r}; expected one of {', '.join(FORMATS)}")
        dataset = resolve_dataset(dataset)
        target = resolve_out(dataset, out)
        run(dataset, target, until="reconstruct")
        ing = load_stage(dataset, target, "ingest")
        rec = load_stage(dataset, target, "reconstruct")
        folder = target / "opensim"
        m = rec.measured
        for sid, linkage in m.linkages.items():
            write_text_atomic(path_inside(folder, f"{sid}.osim"), to_osim(linkage, sid))
        rate = float(m.sampling_hz)
        stored = ingest_folder(dataset, target)
        trials = (t for sid in ing.files for t in ing.subject_trials(stored, sid))
        # The fit may have set trials aside: a trial's angles are found by its ids.
        index = {(str(s), str(t)): i for i, (s, t) in enumerate(
            zip(m.table["subject_id"], m.table["trial_id"], strict=True))}  # fmt: skip
        for trial in trials:
            name = f"{trial.subject_id}_{trial.trial_id}"
            path = path_inside(folder, trial.subject_id, f"{trial.trial_id}.{fmt}")
            if fmt == "trc":
                text = trc_text(name, trial.poses.time_s, trial.landmarks_m, rate)
            elif (i := index.get((trial.subject_id, trial.trial_id))) is not None:
                text = mot_text(name, *m.angles(i))
            else:  # set aside by the fit: no angles to export
                continue
            write_text_atomic(path, text)
    except MocapikError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(code=2) from None
    if not quiet:
        typer.echo(f"{len(m.table)} .{fmt} files and {len(m.linkages)} models", err=True)
    typer.echo(str(folder))
