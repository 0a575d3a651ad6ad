"""``mocapik predict``: simulate a reach to a new target for a measured subject."""

from __future__ import annotations

from pathlib import Path

import typer

from mocapik.errors import MocapikError


def predict_command(
    subject: str = typer.Option(..., "--subject", help=(
        "DATASET:ID, a measured subject; builtin:ID (or ID alone) for the built-in dataset.")),
    target: tuple[float, float, float] = typer.Option(
        ..., "--target", help="Target X Y Z in the lab frame L [m] (x forward, y left, z up)."
    ),
    model: str = typer.Option("coordinated", "--model", help="manual, visual or coordinated."),
    out: Path = typer.Option(..., "--out", help="Output folder (also the run cache)."),
    quiet: bool = typer.Option(False, "--quiet", help="No summary."),
) -> None:
    """Predict the joint angles of a reach nobody measured: CSV, .mot and a stick figure."""
    import numpy as np

    from mocapik.api import run
    from mocapik.atomic import path_inside, write_bytes_atomic, write_text_atomic
    from mocapik.csv_bytes import csv_bytes
    from mocapik.engine.params import MODELS, Flag
    from mocapik.export import mot_text
    from mocapik.pipeline.config import load_config, stage_params
    from mocapik.pipeline.runner import load_stage
    from mocapik.predict import predict_reach, prediction_frame
    from mocapik.report.figures import stick_figures

    try:
        from mocapik.api import resolve_dataset

        where, _, sid = subject.rpartition(":")
        if not sid:
            raise MocapikError(f"--subject must be DATASET:ID (or builtin:ID), got {subject!r}")
        dataset = str(resolve_dataset(None if where in ("", "builtin") else where))
        if model not in MODELS:
            raise MocapikError(f"--model must be one of {', '.join(MODELS)}, got {model!r}")
        run(dataset, out, until="weights")
        rec = load_stage(Path(dataset), out, "reconstruct")
        wts = load_stage(Path(dataset), out, "weights")
        params = stage_params(load_config()).simulate
        pred = predict_reach(rec.measured.in_memory(), wts.model, sid, np.asarray(target), model,  # type: ignore[arg-type]
                             params)  # fmt: skip
        x, y, z = target
        name = f"{sid}_{model}_x{x:+.3f}_y{y:+.3f}_z{z:+.3f}".replace(".", "p")
        folder = out / "predictions"
        frame = prediction_frame(pred)
        write_bytes_atomic(path_inside(folder, f"{name}.csv"), csv_bytes(frame))
        write_text_atomic(path_inside(folder, f"{name}.mot"),
                          mot_text(name, pred.time_s, pred.q_rad))  # fmt: skip
        k = len(pred.q_rad)
        inst = np.linspace(0, k - 1, 4).round().astype(int)
        title = f"{sid}: predicted reach ({model}), {pred.movement_time_s:.2f} s"
        png = stick_figures(rec.measured.linkages[sid], {model: pred.q_rad[inst]}, pred.target_m,
                            title)  # fmt: skip
        write_bytes_atomic(path_inside(folder, f"{name}.png"), png)
    except MocapikError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(code=2) from None
    flags = Flag(pred.flags).name or "none"
    miss_mm = pred.fingertip_error_end_m * 1000
    if not quiet:
        typer.echo(f"azimuth {pred.azimuth_deg:.1f} deg, low {pred.low:.2f}, far {pred.far:.2f}; "
                   f"movement time {pred.movement_time_s:.2f} s; fingertip misses the target by "
                   f"{miss_mm:.1f} mm; flags {flags}", err=True)  # fmt: skip
    typer.echo(str(folder / f"{name}.csv"))
    if miss_mm > params.tolerance_m * 1000:
        typer.echo(f"error: the target is out of reach: the fingertip ends {miss_mm:.0f} mm from "
                   f"it (more than simulate.tolerance_m = {params.tolerance_m * 1000:.0f} mm); "
                   "the files show the closest reach", err=True)  # fmt: skip
        raise typer.Exit(code=1)
