"""``mocapik predict``: simulate a reach to a new target for a measured subject."""

from __future__ import annotations

from pathlib import Path

import typer

from mocapik.errors import MocapikError


def predict_command(
    subject: str = typer.Option(..., "--subject", help="DATASET:ID, a measured subject."),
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
    from mocapik.engine.params import MODELS
    from mocapik.export import mot_text
    from mocapik.pipeline.config import load_config, stage_params
    from mocapik.pipeline.runner import load_stage
    from mocapik.predict import predict_reach, prediction_frame
    from mocapik.report.figures import stick_figures
    from mocapik.tables import csv_bytes

    try:
        dataset, sep, sid = subject.rpartition(":")
        if not sep or not dataset or not sid:
            raise MocapikError(f"--subject must be DATASET:ID, got {subject!r}")
        if model not in MODELS:
            raise MocapikError(f"--model must be one of {', '.join(MODELS)}, got {model!r}")
        run(dataset, out, until="weights")
        rec = load_stage(Path(dataset), out, "reconstruct")
        wts = load_stage(Path(dataset), out, "weights")
        params = stage_params(load_config()).simulate
        pred = predict_reach(rec.measured, wts.model, sid, np.asarray(target), model,  # type: ignore[arg-type]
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
    if not quiet:
        typer.echo(f"azimuth {pred.azimuth_deg:.1f} deg, low {pred.low:.2f}, far {pred.far:.2f}; "
                   f"movement time {pred.movement_time_s:.2f} s; fingertip misses the target by "
                   f"{pred.fingertip_error_end_m * 1000:.1f} mm; flags {pred.flags}",
                   err=True)  # fmt: skip
    typer.echo(str(folder / f"{name}.csv"))
