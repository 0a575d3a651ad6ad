"""``mocapik check``: everything a run's ingest would find in a dataset, without running it.

The parameters, dataset.toml and the three tables are checked as a run checks them, then every
listed trial is read and cleaned by the run's own ingest (its workers, nothing written), so each
problem is the one the run would name, with its file, line and column. The fit's quality gate
and the simulations are not run: they need the reconstruction. ``quick`` stops before the raw
files.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mocapik.errors import MocapikError
from mocapik.ingest.problems import UNLISTED, IngestError, Problem, nothing_to_reconstruct
from mocapik.parallel import Execution, map_ordered


@dataclass(frozen=True)
class SubjectCheck:
    """One subject's ingest, as :func:`check_subject` hands it back (small: from a worker).

    Attributes:
        subject_id: its id.
        kept: its reach trials a run would use.
        problems: what the run would set aside, and why.
        calibration: what its linkage comes from (``static``, ``template``, ``segment frames``;
            ``""``: the subject is set aside), and the static posture held.
    """

    subject_id: str
    kept: int
    problems: list[Problem]
    calibration: tuple[str, str] = ("", "")
    turn: tuple[float, float, int] | None = None  # (deg, fit RMS [m], reaches): reach_turn


def check_subject(task: object) -> SubjectCheck:
    """A subject's ingest task run as a run runs it; only what the check reports is kept."""
    from mocapik.ingest.load import SubjectTask, clean_subject

    assert isinstance(task, SubjectTask)
    part = clean_subject(task)
    how = ("", "")
    if part.anthropometry is not None and part.calibration:
        row = part.calibration[0]
        how = (str(row[3]), str(row[-1]))
    return SubjectCheck(part.subject_id, len(part.trials), part.problems, how,
                        reach_turn(part.trials))  # fmt: skip


def reach_turn(trials: list[Any]) -> tuple[float, float, int] | None:
    """The turn [deg] about L's z that carries the fingertip's reach ends onto their targets.

    ``trials``: a subject's ingested reaches (those with a target count). With its fit's RMS
    [m] and the number of reaches, or None where too few or too bunched fix it.
    """
    import numpy as np

    from mocapik.ingest.landmarks import FT
    from mocapik.ingest.reach_heading import turn_from_targets_deg

    ends, targets = [], []
    for t in trials:
        aim = [float(t.info.get(f"target_{a}_m", np.nan)) for a in "xyz"]
        if np.isfinite(aim).all():
            ends.append(t.landmarks_m[t.end_sample, FT])
            targets.append(aim)
    found = turn_from_targets_deg(np.array(ends).reshape(-1, 3), np.array(targets).reshape(-1, 3))
    return None if found is None else (found[0], found[1], len(ends))


TURN_NOTE_DEG = 3.0  # a dataset's L turned this far from the reaches' is worth a note


@dataclass(frozen=True, eq=False)
class CheckReport:
    """What :func:`check_dataset` found.

    Attributes:
        problems: every problem a run would stop for or set a trial aside for, in the order
            found (parameters, dataset.toml, tables, raw files).
        notes: what a run reports but does not hold against the dataset (unlisted raw files).
        summary: for a dataset without problems, the lines of its one-screen summary.
        read_raw: whether the raw files were read (not with ``quick``, nor past a fatal one).
    """

    problems: list[Problem] = field(default_factory=list)
    notes: list[Problem] = field(default_factory=list)
    summary: list[str] = field(default_factory=list)
    read_raw: bool = False


def check_dataset(root: Path, config_file: Path | None = None, overrides: list[str] | None = None,
                  *, quick: bool = False, execution: Execution | None = None,
                  progress: Callable[[int, int], None] | None = None) -> CheckReport:  # fmt: skip
    """Every problem a run of ``root`` with these parameters would meet at ingest, at once.

    ``progress``: (subjects done, subjects), while the raw files are read.
    """
    from mocapik.ingest.load import first_time_step, subject_tasks
    from mocapik.pipeline.config import check_for_dataset, load_config, stage_params

    problems: list[Problem] = []
    try:
        config = load_config(config_file, overrides)
        params = stage_params(config)
    except MocapikError as exc:
        return CheckReport([Problem("parameters", str(exc), fatal=True)])
    try:
        work = subject_tasks(Path(root), params.ingest)
    except IngestError as exc:
        return CheckReport(list(exc.problems))
    ds = work.dataset
    try:
        check_for_dataset(config, ds.spec.sampling_hz, lambda: first_time_step(ds.spec))
    except MocapikError as exc:
        return CheckReport([Problem("parameters", str(exc), fatal=True)])
    notes = [p for p in ds.problems if p.message == UNLISTED]
    problems = [p for p in ds.problems if p.message != UNLISTED]
    if quick:
        return CheckReport(problems, notes, [] if problems else _summary(ds, None), False)
    parts = map_ordered(check_subject, work.tasks, execution or Execution(), progress)
    problems += [p for part in parts for p in part.problems]
    notes += [_turn_note(part) for part in parts
              if part.turn is not None and abs(part.turn[0]) > TURN_NOTE_DEG]  # fmt: skip
    if not any(part.kept for part in parts):  # the run stops there, as it says
        problems.append(Problem("trials.csv", nothing_to_reconstruct(ds.n_trials_listed),
                                fatal=True))  # fmt: skip
    return CheckReport(problems, notes, [] if problems else _summary(ds, parts), True)


def _turn_note(part: SubjectCheck) -> Problem:
    """The note that a subject's reaches put L's heading elsewhere than dataset.toml does."""
    assert part.turn is not None
    deg, rms, n = part.turn
    return Problem("dataset.toml", (
        f"subject {part.subject_id}: turned {abs(deg):.1f} degrees "
        f"{'counter-clockwise' if deg > 0 else 'clockwise'} about L's z (seen from above), the "
        f"fingertip's ends in its {n} reaches fall on their targets (within {100 * rms:.1f} cm "
        "RMS): [transmitter].rotation turns the lab that much off the targets' frame, or "
        "trials.csv's targets are in another frame (a heading off turns the torso's and "
        "shoulder's angles by about as much)"), subject_id=part.subject_id)  # fmt: skip


def _untargeted(ds: object) -> str:
    """`` (K without a target: joint angles only)`` when some usable reaches have none."""
    trials = getattr(ds, "trials", None)
    if trials is None or "has_target" not in trials or not len(trials):
        return ""
    k = int((~trials["has_target"].astype(bool)).sum())
    return f" ({k} without a target: joint angles only, not modelled)" if k else ""


def _summary(ds: object, parts: list[SubjectCheck] | None) -> list[str]:
    """The one-screen summary: the recording, the design, what calibrates each subject."""
    from mocapik.ingest.metadata import Dataset

    assert isinstance(ds, Dataset)
    spec = ds.spec
    lines = [f"dataset {spec.name!r}: {spec.kind}, {spec.sampling_hz:g} Hz, lengths in "
             f"{spec.length_unit}, angles in {spec.angle_unit}",
             f"subjects {len(ds.subjects)}; trials: {ds.n_trials_listed} reach{_untargeted(ds)}, "
             f"{ds.n_static_listed} static, {ds.n_pointer_listed} pointer",
             "models: " + ("manual, visual and coordinated" if spec.head_observed else
                           "the manual model alone (no sensor on the head)")]  # fmt: skip
    if parts is None:
        static = set(ds.static_trials["subject_id"]) if len(ds.static_trials) else set()
        lines += [f"  {sid}: {'its static trial' if sid in static else 'no static trial'} "
                  "(raw files not read: --quick)" for sid in sorted(ds.subject_rows())]
        return lines
    for part in parts:
        source, posture = part.calibration
        how = {"static": f"its static trial ({posture})", "template": "the template's "
               "directions with its reaches' lengths (no static trial)"}.get(source, source)
        fit = part.turn
        turn = "" if fit is None or abs(fit[0]) > TURN_NOTE_DEG else (
            f"; its reaches end on their targets in L as given (the turn that fits them best "
            f"{abs(fit[0]):.1f} degrees, within {100 * fit[1]:.1f} cm RMS)")  # fmt: skip
        lines.append(f"  {part.subject_id}: {part.kept} reach trials, calibrated from {how}{turn}")
    static = set(ds.static_trials["subject_id"].astype(str)) if len(ds.static_trials) else set()
    checked = {part.subject_id for part in parts}
    for sid in sorted(set(ds.subjects["subject_id"].astype(str)) - checked):
        only = " (a static trial only)" if sid in static else ""
        lines.append(f"  {sid}: no reach trial listed{only}: it takes no part in the run")
    return lines
