"""``mocapik synth``: write a synthetic dataset with its known truth."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

from mocapik.errors import MocapikError
from mocapik.ingest.kinds import KINDS

FORMAT_HELP = "The raw files' kind: " + "; ".join(
    f"{kind.name} ({kind.holds})" for kind in KINDS.values()) + "."


def synth(
    out: Path = typer.Argument(..., help="New dataset folder (must not exist or be empty)."),
    subjects: int = typer.Option(10, "--subjects", help="Number of subjects."),
    repetitions: int = typer.Option(3, "--repetitions", help="Repetitions of each target."),
    seed: int = typer.Option(0, "--seed", help="Random seed: same seed, same bytes."),
    truth: str = typer.Option(
        "coordinated", "--truth",
        help="coordinated (Eq. 9), noncoordinated (sequential) or joint-space (neither model: "
             "per-joint minimum-jerk paths to an end posture of a rule of its own)."
    ),
    artifacts: str = typer.Option("none", "--artifacts", help="none or realistic."),
    length_unit: str = typer.Option("in", "--length-unit", help="in, cm, mm or m."),
    fmt: str = typer.Option(
        "flock-of-birds", "--format",
        help=FORMAT_HELP),
    noise: bool = typer.Option(
        True, "--noise/--no-noise", help="Tracker noise and landmark digitising error."
    ),
    digitising: bool = typer.Option(
        True, "--digitising/--no-digitising",
        help="With --noise, the landmarks' 2 mm digitising error; --no-digitising keeps the "
             "tracker noise alone (the same samples otherwise)."),
    geometry: str = typer.Option(
        "departing", "--geometry",
        help="departing: joint centres and head landmarks off the stature template by cm, as "
             "real subjects' are; template: every subject the template scaled."),
    static: bool = typer.Option(
        True, "--static/--no-static",
        help="One static trial per subject (the zero posture held 2 s, kind = static) to "
             "calibrate from."),
    skin_motion_mm: float = typer.Option(
        0.0, "--skin-motion", metavar="MM_PER_RAD",
        help="c3d-markers: a soft-tissue artefact; every marker slides on its segment by this "
             "RMS in mm per radian the segment turns from the zero posture relative to its "
             "parent, along a direction of its own (0: rigid clusters)."),
    occlusion: float = typer.Option(
        0.0, "--occlusion", metavar="SHARE",
        help="c3d-markers: the share of marker samples missing at random (0.05: 5 %), as "
             "optical systems lose markers to occlusion."),
    occlusion_run_s: float = typer.Option(
        0.0, "--occlusion-run", metavar="SECONDS",
        help="c3d-markers, with --occlusion: each marker hidden in runs this long on average "
             "(an arm crossing a camera's view); 0: every sample drawn on its own."),
    static_posture: str = typer.Option(
        "zero", "--static-posture",
        help="What the static trial holds: zero (upright, arm hanging, looking ahead), seated "
             "(leaning forward, upper arm forward, elbow at 75 degrees, head down) or t-pose "
             "(the arm abducted 90 degrees, straight); trials.csv says posture = held for "
             "either of the last two."),
    marker_set: str = typer.Option(
        "clusters", "--marker-set",
        help="c3d-markers: clusters (4 markers per segment and one at each landmark), "
             "plug-in-gait (Vicon Plug-in Gait's upper-body labels and places, the pelvis's "
             "markers on the seat) or plug-in-gait-no-pelvis."),
    square: bool = typer.Option(
        False, "--square-sensors",
        help="Mount every sensor square to the transmitter at the zero posture: a static trial "
             "held there reads every angle near 0, as sensors mounted square do."),
    exact: bool = typer.Option(
        False, "--exact", help="Tests: every trial by the mean W and alpha 1, no noise."
    ),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Generate subjects, reaches, tracker records and the truth, per the data contract."""
    from mocapik.synth import SynthOptions, generate, write_dataset

    try:
        options = SynthOptions(
            subjects=subjects, repetitions=repetitions, seed=seed,
            truth=truth, artifacts=artifacts, length_unit=length_unit, noise=noise, exact=exact,  # type: ignore[arg-type]
            format=fmt, geometry=geometry, static=static, digitising=digitising,  # type: ignore[arg-type]
            skin_motion_m_per_rad=skin_motion_mm / 1000.0, occlusion=occlusion,
            occlusion_run_s=occlusion_run_s,
            square_sensors=square, static_posture=static_posture,  # type: ignore[arg-type]
            marker_set=marker_set,  # type: ignore[arg-type]
        )  # fmt: skip
        dataset = generate(options)
        with Progress(
            "[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
            TimeRemainingColumn(), disable=quiet, transient=True,
        ) as bar:  # fmt: skip
            task = bar.add_task("writing trials", total=len(dataset.specs))
            write_dataset(dataset, out, progress=lambda done, _: bar.update(task, completed=done))
    except MocapikError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(code=2) from None
    typer.echo(str(out))
