"""The ingest stage's I/O shell: a dataset directory in, cleaned trials and problems out."""

from __future__ import annotations

import pickle
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.anthropometry import Anthropometry, AnthropometryError
from mocapik.atomic import write_bytes_atomic
from mocapik.ingest.calibration import (
    CALIBRATION_COLUMNS,
    MIN_STATIC_S,
)
from mocapik.ingest.cleaning import (
    EDGE_WORDS,
    CleaningParams,
    GapError,
    TrialError,
    TrialPoses,
    clean_records,
    frozen_sensor,
    read_records,
    stopped_mid_motion,
)
from mocapik.ingest.kinds import recording_kind
from mocapik.ingest.landmarks import (
    FT,
    implausible_scale,
    landmark_paths,
    landmark_table_arrays,
    misturned_frame,
    movement_window,
    other_reaches,
    path_speed,
)
from mocapik.ingest.marker_reference import subject_marker_model
from mocapik.ingest.metadata import Dataset, posix_path, read_dataset
from mocapik.ingest.problems import (
    NOTE_COLUMNS,
    REPAIR_COLUMNS,
    SWAPPED,
    Problem,
    Repair,
    note_rows,
    repair_rows,
)
from mocapik.ingest.spec import DatasetSpec
from mocapik.ingest.static_stretch import cleaned_static
from mocapik.ingest.subject_calibration import calibrated_subject
from mocapik.ingest.target_units import unit_slip
from mocapik.ingest.trial import IngestedTrial, end_sample
from mocapik.ingest.window import check_window, held_samples
from mocapik.joints import LANDMARKS
from mocapik.parallel import Execution, map_ordered

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class IngestResult:
    """What ingest hands on: the metadata, every usable trial, every problem found."""

    dataset: Dataset
    trials: list[IngestedTrial]
    anthropometry: dict[str, Anthropometry]
    problems: list[Problem] = field(default_factory=list)
    calibration: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(
        columns=list(CALIBRATION_COLUMNS)))  # fmt: skip


@dataclass(frozen=True, eq=False)
class SubjectIngest:
    """One subject's ingest (what a worker hands back).

    Attributes:
        subject_id: its id.
        trials: its usable trials, in trials.csv order (empty when they went to a folder).
        anthropometry: its measured segment lengths (``None``: the subject was set aside).
        problems: what was set aside, and why.
        repairs: the rows of tables/repairs.csv for its usable trials.
        calibration: its rows of tables/calibration.csv.
        notes: the rows of tables/trial_notes.csv for its usable trials.
    """

    subject_id: str
    trials: list[IngestedTrial]
    anthropometry: Anthropometry | None
    problems: list[Problem]
    repairs: list[tuple[object, ...]] = field(default_factory=list)
    calibration: list[tuple[object, ...]] = field(default_factory=list)
    notes: list[tuple[object, ...]] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class IngestManifest:
    """Ingest written to a folder, one file per subject (what the pipeline caches).

    Attributes:
        dataset: the metadata.
        files: each subject with usable trials, sorted by id: its file in the folder.
        anthropometry: each of those subjects' segment lengths.
        problems: every problem found.
        repairs: tables/repairs.csv: every repair made to a usable trial's records.
        calibration: tables/calibration.csv: each subject's geometry against the template.
        notes: tables/trial_notes.csv: what the readers saw in each usable trial (no repairs).
    """

    dataset: Dataset
    files: dict[str, str]
    anthropometry: dict[str, Anthropometry]
    problems: list[Problem] = field(default_factory=list)
    repairs: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(
        columns=list(REPAIR_COLUMNS)))  # fmt: skip
    calibration: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(
        columns=list(CALIBRATION_COLUMNS)))  # fmt: skip
    notes: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(
        columns=list(NOTE_COLUMNS)))  # fmt: skip

    def subject_trials(self, folder: Path, subject_id: str) -> list[IngestedTrial]:
        """The usable trials of one subject, read from ``folder``."""
        return read_subject_trials(Path(folder) / self.files[subject_id])


def read_subject_trials(path: Path) -> list[IngestedTrial]:
    """One subject's trials as :func:`ingest_to_folder` wrote them."""
    with Path(path).open("rb") as fh:
        trials: list[IngestedTrial] = pickle.load(fh)
    return trials


@dataclass(frozen=True, eq=False)
class SubjectTask:
    """What ingesting one subject needs (small: sent to a worker).

    Attributes:
        spec: the dataset's dataset.toml.
        cleaning: how raw records are repaired.
        landmark_table: the subject's landmarks as (bird index, offset [m]) arrays.
        stature_m: the subject's stature [m].
        rows: the subject's rows of trials.csv (reaches).
        path: where its cleaned trials are written (None: handed back to the caller).
        static_rows: the subject's static trials (rows of trials.csv), for its calibration.
        pointer_rows: the subject's pointer trials, for the landmarks they probe.
    """

    spec: DatasetSpec
    cleaning: CleaningParams
    landmark_table: tuple[Any, Any]
    stature_m: float
    rows: pd.DataFrame
    path: Path | None
    static_rows: pd.DataFrame = field(default_factory=pd.DataFrame)
    pointer_rows: pd.DataFrame = field(default_factory=pd.DataFrame)


WINDOW_MARGIN_S = 0.25  # kept around a given movement window when a gap outside it is cut off
LOST_SENSOR_CUT = "lost_sensor_cut"  # repairs.csv: the rows past a sensor lost to the file's end


def _within(records: FloatArray, onset_s: float, offset_s: float) -> FloatArray:
    """The records (rows :data:`RECORD_COLUMNS`) of a static trial's held stretch and a margin.

    A gap, a flip or a restart outside the stretch trials.csv gives is no reason to set the
    static trial aside: it is not used.
    """
    if not (np.isfinite(onset_s) or np.isfinite(offset_s)):
        return records
    time_s = records[:, 0]  # NaN: a dropout, which the cleaning counts
    return records[~np.isfinite(time_s) | held_samples(time_s, onset_s - WINDOW_MARGIN_S,
                                                 offset_s + WINDOW_MARGIN_S)]


def _static_paths(spec: DatasetSpec, p: CleaningParams, lm_table: tuple[Any, Any],
                  rows: pd.DataFrame, markers: Any = None,
                  ) -> tuple[list[FloatArray], list[TrialPoses], list[Problem],
                             list[tuple[object, ...]]]:  # fmt: skip
    """Landmark paths (T, 11, 3) and bird poses of a subject's static trials, and more.

    Also the problems, and rows of tables/trial_notes.csv (a static trial's stretch left out
    for a gap).
    """
    paths: list[FloatArray] = []
    poses_held: list[TrialPoses] = []
    problems: list[Problem] = []
    notes_out: list[tuple[object, ...]] = []
    for row in rows.itertuples(index=False):
        sid, tid, file = str(row.subject_id), str(row.trial_id), str(row.file)
        try:
            records, notes = read_records(spec.root / file, spec, markers, still=True)
            check_window(float(row.onset_s), float(row.offset_s), records[:, 0])
            records = _within(records, float(row.onset_s), float(row.offset_s))
            poses, left_out = cleaned_static(records, spec, p, notes, MIN_STATIC_S)
            window = held_samples(poses.time_s, float(row.onset_s), float(row.offset_s))
            poses = poses.select(window)
            held = float(poses.time_s[-1] - poses.time_s[0]) if len(poses.time_s) else 0.0
            if held < MIN_STATIC_S:
                raise TrialError(f"a static trial of {held:.2f} s is too short to calibrate "
                                 f"from (at least {MIN_STATIC_S} s; a second or more is "
                                 "usual)")  # fmt: skip
            paths.append(landmark_paths(poses, *lm_table))
            poses_held.append(poses.first_sensors(len(spec.birds)))
            if left_out:
                notes_out.append((sid, tid, f"static trial: {left_out}"))
        except TrialError as exc:
            problems.append(Problem(file, f"static trial: {exc}; the subject's geometry falls "
                                    "back to the stature template", subject_id=sid,
                                    trial_id=tid))  # fmt: skip
        except (OSError, ValueError, KeyError, IndexError, FloatingPointError) as exc:
            problems.append(Problem(file, f"static trial: unexpected problem "
                                    f"({type(exc).__name__}: {exc})", subject_id=sid,
                                    trial_id=tid))  # fmt: skip
    return paths, poses_held, problems, notes_out



def _clean_within_window(rows: FloatArray, spec: DatasetSpec, p: CleaningParams,
                         notes: list[str], onset_s: float, offset_s: float,
                         fingertip: Callable[[TrialPoses], FloatArray],
                         declared: bool | None = None) -> TrialPoses:  # fmt: skip
    """:func:`clean_records`, judging a gap too long to fill against the movement window.

    A gap outside the movement window does not sink the trial: the records beyond the window
    (and a margin) are dropped instead, and noted. The window is the one trials.csv gives;
    without one, the one detected on the fingertip path (``fingertip``: a trial's poses to
    its (T, 3) path [m]) of a provisional cleaning that fills every gap. ``declared``: whether
    trials.csv gave the window (None: whether ``onset_s`` and ``offset_s`` are finite).

    Raises:
        TrialError: as :func:`clean_records` (and a gap inside the window).
    """
    try:
        return clean_records(rows, spec, p, notes)
    except GapError as exc:
        if declared is None:
            declared = bool(np.isfinite(onset_s) and np.isfinite(offset_s))
        if not (np.isfinite(onset_s) and np.isfinite(offset_s)):
            provisional = clean_records(rows, spec, replace(p, max_gap_s=np.inf), notes)
            try:
                onset_s, offset_s = movement_window(provisional.time_s, fingertip(provisional),
                                                    p.onset_fraction, p.filter_edge_s)  # fmt: skip
            except TrialError:
                raise exc from None
        lo, hi = onset_s - WINDOW_MARGIN_S, offset_s + WINDOW_MARGIN_S
        # A sensor lost to the file's end (or seen only from some time on): the trial ends
        # (starts) where its records do, as a recording stopped there would, unless that cuts
        # into the window trials.csv gives. A reach then not seen to its end is judged (and
        # named) as one: see missed_target.
        half = 0.5 / spec.sampling_hz
        if exc.edge == "end" and (not declared or offset_s < exc.start_s - half):
            lo, hi = -np.inf, exc.start_s
        if exc.edge == "start" and (not declared or onset_s > exc.end_s + half):
            lo, hi = exc.end_s, np.inf
        if exc.end_s > lo and exc.start_s < hi:
            raise exc from None
        keep = (rows[:, 0] >= lo) & (rows[:, 0] <= hi)
        dropped = int((~keep).sum())
        if exc.edge:
            cut = Repair(f"{dropped} row(s) {'after' if np.isinf(lo) else 'before'} t = "
                         f"{hi if np.isinf(lo) else lo:.3f} s dropped: {exc}", sensor=0,
                         kind=LOST_SENSOR_CUT, number=dropped)  # fmt: skip
        else:
            cut = Repair(f"{dropped} row(s) outside the movement window ({onset_s:g}-"
                         f"{offset_s:g} s, +-{WINDOW_MARGIN_S} s) dropped: a gap there was too "
                         "long to fill", sensor=0, kind="outside_window_dropped",
                         number=dropped)  # fmt: skip
    return _clean_within_window(rows[keep], spec, p, [*notes, cut], onset_s, offset_s,
                                fingertip, declared)  # fmt: skip


def _lost_at_the_end(notes: list[str]) -> str:
    """Why a trial ends early: the gap of a sensor lost to the file's end ("" for none).

    That is what follows " dropped: " in its :data:`LOST_SENSOR_CUT` note (written by
    :func:`_clean_within_window`).
    """
    return next((str(n).split(" dropped: ", 1)[1] for n in notes
                 if getattr(n, "kind", "") == LOST_SENSOR_CUT
                 and EDGE_WORDS["end"] in n), "")  # fmt: skip


def missed_target(paths: FloatArray, end: int, target_m: FloatArray, limit_m: float,
                  time_s: FloatArray | None = None, cut: str = "",
                  frozen: str = "") -> str:  # fmt: skip
    """Why a trial whose fingertip ends far from its target is set aside: what was measured.

    ``paths``: (T, 11, 3) landmark paths [m]; ``end``: the offset's sample; ``target_m``: (3,);
    ``time_s``: (T,) the samples' times [s]. Out of reach only when the target lies beyond the
    arm's length from GH; a recording that ends while the fingertip still moves at a tenth of
    its peak speed or more is said to (a file cut short, or a recording stopped early; ``cut``:
    or why the trial ends there, a sensor lost to the file's end). ``frozen``: a sensor that
    repeats one pose for longer than a gap may last (:func:`frozen_sensor`), said first.
    """
    def at(name: str) -> FloatArray:
        return np.asarray(paths[:, LANDMARKS.index(name)])

    tip = at("FT")[end]
    arm = float(sum(np.median(np.linalg.norm(at(b) - at(a), axis=1))
                    for a, b in (("GH", "EJC"), ("EJC", "WJC"), ("WJC", "FT"))))  # fmt: skip
    from_gh = float(np.linalg.norm(target_m - at("GH")[end]))
    where = ", ".join(f"{v:.2f}" for v in tip)
    listed = ", ".join(f"{v:.2f}" for v in target_m)
    said = (f"the fingertip ends at ({where}) m in L, {np.linalg.norm(tip - target_m):.2f} m "
            f"from the listed target at ({listed}) m (more than {limit_m} m)")
    if frozen:
        return (f"{said}; {frozen}: a sensor that stopped updating, so the fingertip ends where "
                f"it froze (the target is {from_gh:.2f} m from GH, the arm reaches {arm:.2f} m)")
    moving = _moving_at_the_end(at("FT"), time_s) if end == len(paths) - 1 else None
    if moving is not None:  # before the reach is judged: the reach was not seen to its end
        why = (f"the trial ends there because {cut}, so the reach was not seen to its end"
               if cut else "the file is cut short, or the recording stopped before the reach "
               "ended")  # fmt: skip
        return (f"{said}; the recording ends at t = {moving[1]:.3f} s while the fingertip "
                f"still moves at {100 * moving[0]:.0f} cm/s: {why} (the target is "
                f"{from_gh:.2f} m from GH, the arm reaches {arm:.2f} m)")
    if np.isfinite(arm) and from_gh > arm:
        return (f"{said}: the target is out of the subject's reach, {from_gh:.2f} m from GH "
                f"where the arm reaches {arm:.2f} m")
    return (f"{said}; the target is within reach ({from_gh:.2f} m from GH, the arm "
            f"{arm:.2f} m): its coordinates in trials.csv are wrong, or the subject reached "
            "elsewhere")


def _moving_at_the_end(path_m: FloatArray,
                       time_s: FloatArray | None) -> tuple[float, float] | None:  # fmt: skip
    """(speed [m/s], time [s]) of ``path_m`` (T, 3) at its last sample, if still moving.

    Still moving: at a tenth of its peak speed or more. None otherwise, or without times.
    """
    if time_s is None or len(time_s) < 3:
        return None
    speed = path_speed(time_s, path_m)
    last, peak = float(speed[-1]), float(np.nanmax(speed))
    return (last, float(time_s[-1])) if np.isfinite(last) and last >= 0.1 * peak else None


def _movement(onset_s: float, offset_s: float, time_s: FloatArray, fingertip_m: FloatArray,
              rows: FloatArray, spec: DatasetSpec, p: CleaningParams) -> tuple[float, float]:
    """A reach's movement window [s]: trials.csv's (``onset_s``, ``offset_s``), or detected.

    ``time_s`` (T,), ``fingertip_m`` (T, 3): the cleaned trial's samples; ``rows``: its records
    as read.

    Raises:
        TrialError: no movement detected (a frozen sensor named first), or a sensor that
            stopped updating mid-movement before the window ends (its records are stale).
    """
    if not (np.isfinite(onset_s) and np.isfinite(offset_s)):
        try:
            onset_s, offset_s = movement_window(time_s, fingertip_m, p.onset_fraction,
                                                p.filter_edge_s)  # fmt: skip
        except TrialError as exc:
            frozen = frozen_sensor(rows, spec, p)
            raise TrialError(f"{frozen}: a sensor that stopped updating; {exc}"
                             if frozen else str(exc)) from None  # fmt: skip
    stale = stopped_mid_motion(rows, spec, p, offset_s + WINDOW_MARGIN_S)
    if stale:
        raise TrialError(f"{stale} (the movement ends at t = {offset_s:.3f} s)")
    return onset_s, offset_s


def _other_reaches_note(time_s: FloatArray, fingertip_m: FloatArray, onset_s: float,
                        offset_s: float) -> list[str]:  # fmt: skip
    """A note (for tables/trial_notes.csv) where a file holds reaches besides the one detected."""
    others = other_reaches(time_s, fingertip_m, onset_s, offset_s)
    if not others:
        return []
    when = ", ".join(f"{t:.2f}" for t in others)
    return [f"{len(others)} more reach(es) in the file (peaking at t = {when} s) besides the one "
            f"used, from {onset_s:.3f} to {offset_s:.3f} s (the fastest away from the start): "
            "give onset_s, offset_s in trials.csv to choose another, or one row per reach"]


def _fingertip_path(poses: TrialPoses, index: NDArray[np.int64],
                    offset: FloatArray) -> FloatArray:  # fmt: skip
    """FT's path (T, 3) [m] of a trial's poses."""
    return np.asarray(landmark_paths(poses, index, offset)[:, FT])


def _ingest_trials(spec: DatasetSpec, p: CleaningParams, lm_table: tuple[Any, Any],
                   trials: pd.DataFrame, markers: Any = None,
                   ) -> tuple[list[IngestedTrial], list[Problem]]:  # fmt: skip
    """Ingest some trials (rows of trials.csv) of one subject (``markers``: its reference)."""
    kept: list[IngestedTrial] = []
    problems: list[Problem] = []
    misses: dict[int, float] = {}  # problem index -> |listed target| / |fingertip's end|
    for row in trials.itertuples(index=False):
        sid, tid, file = str(row.subject_id), str(row.trial_id), str(row.file)
        try:
            rows, notes = read_records(spec.root / file, spec, markers)
            check_window(float(row.onset_s), float(row.offset_s), rows[:, 0])
            index, offset = lm_table
            poses = _clean_within_window(
                rows, spec, p, notes, float(row.onset_s), float(row.offset_s),
                partial(_fingertip_path, index=index, offset=offset))  # fmt: skip
            paths = landmark_paths(poses, index, offset)
            why = implausible_scale(paths, None if markers else spec.length_unit) or (
                misturned_frame(paths))  # fmt: skip
            if why is not None:
                raise TrialError(why)
            poses = poses.first_sensors(len(spec.birds))  # the tracks are in the paths now
            onset, offset_s = _movement(float(row.onset_s), float(row.offset_s), poses.time_s,
                                        paths[:, FT], rows, spec, p)  # fmt: skip
            if not (np.isfinite(row.onset_s) and np.isfinite(row.offset_s)):
                poses.notes.extend(_other_reaches_note(poses.time_s, paths[:, FT], onset,
                                                       offset_s))  # fmt: skip
            if offset_s - onset < 10.0 / spec.sampling_hz:
                raise TrialError(f"movement from {onset:.3f} s to {offset_s:.3f} s is shorter "
                                 "than 10 samples")  # fmt: skip
            end = end_sample(poses.time_s, offset_s)
            target = np.array([row.target_x_m, row.target_y_m, row.target_z_m])
            miss = float(np.linalg.norm(paths[end, FT] - target))  # NaN: no target
            if miss > p.max_target_miss_m:
                misses[len(problems)] = float(np.linalg.norm(target)
                                              / np.linalg.norm(paths[end, FT]))  # fmt: skip
                raise TrialError(missed_target(paths, end, target, p.max_target_miss_m,
                                               poses.time_s, _lost_at_the_end(poses.notes),
                                               frozen_sensor(rows, spec, p)))  # fmt: skip
            kept.append(IngestedTrial(sid, tid, poses, paths, onset, offset_s,
                                      dict(zip(trials.columns, row, strict=True))))  # fmt: skip
        except TrialError as exc:
            problems.append(Problem(file, str(exc), subject_id=sid, trial_id=tid))
        except (OSError, ValueError, KeyError, IndexError, FloatingPointError) as exc:
            problems.append(Problem(file, f"unexpected problem ({type(exc).__name__}: {exc})",
                                    subject_id=sid, trial_id=tid))  # fmt: skip
    unit = unit_slip(list(misses.values()), spec.length_unit)
    for k in misses if unit else ():
        problems[k] = replace(problems[k], message=(
            f"{problems[k].message}; every one of the subject's {len(misses)} missed targets "
            f"lies {np.median(list(misses.values())):.2f} times as far from HPT as the "
            f"fingertip ends: are trials.csv's targets in {unit}, not [units].length "
            f"{spec.length_unit!r}?"))  # fmt: skip
    return kept, _swapped_in_reference(problems, len(trials))


def _swapped_in_reference(problems: list[Problem], reaches: int) -> list[Problem]:
    """``problems``, a swap that most of a subject's ``reaches`` share blamed on the reference.

    Two labels of one cluster exchanged in the reference posture's file (the static trial) make
    every reach look swapped; each such reason then says that file is the likelier culprit.
    """
    found = [(k, m.groups()) for k, p in enumerate(problems) if (m := SWAPPED.search(p.message))]
    if not found:
        return problems
    common, count = Counter(g for _, g in found).most_common(1)[0]
    if count < 3 or count < 0.8 * reaches:
        return problems
    out = list(problems)
    for k, groups in found:
        if groups == common:
            out[k] = replace(out[k], message=f"{out[k].message}; {count} of the subject's "
                             f"{reaches} reaches exchange them alike: the reference posture's "
                             "file more likely has them swapped")  # fmt: skip
    return out


def ingest_one_subject(task: SubjectTask) -> SubjectIngest:
    """Ingest one subject; runs in a worker process.

    With a file, the subject's trials are written there (atomically) and not handed back, so a
    worker holds one subject's records at a time.
    """
    return store_subject(clean_subject(task), task.path)


def store_subject(part: SubjectIngest, path: Path | None) -> SubjectIngest:
    """``part`` with its trials written to ``path`` (atomically) and dropped; as is for None."""
    if path is None or not part.trials:
        return part
    write_bytes_atomic(path, pickle.dumps(part.trials, protocol=5))
    return SubjectIngest(part.subject_id, [], part.anthropometry, part.problems, part.repairs,
                         part.calibration, part.notes)  # fmt: skip


def clean_subject(task: SubjectTask) -> SubjectIngest:
    """One subject's usable trials, segment lengths and problems (nothing written)."""
    spec, rows = task.spec, task.rows
    sid = str(rows["subject_id"].iloc[0])
    markers, lm_table = None, task.landmark_table
    if spec.markers is not None:
        try:
            markers = subject_marker_model(spec, task.static_rows, rows, task.pointer_rows)
        except TrialError as exc:
            return SubjectIngest(sid, [], None, [
                Problem(str(r.file), f"subject {sid}: {exc}", subject_id=sid,
                        trial_id=str(r.trial_id))
                for r in rows.itertuples(index=False)])  # fmt: skip
        lm_table = markers.landmark_table
    kept, problems = _ingest_trials(spec, task.cleaning, lm_table, rows, markers)
    anthropometry: Anthropometry | None = None
    calibration: list[tuple[object, ...]] = []
    if kept:
        static, held, static_problems, static_notes = _static_paths(
            spec, task.cleaning, lm_table, task.static_rows, markers)  # fmt: skip
        problems += static_problems
        try:
            kept, calibrated = calibrated_subject(spec, sid, task.stature_m, task.static_rows,
                                                  markers, lm_table, kept, static, held)
            anthropometry, calibration = calibrated.anthropometry, calibrated.rows
        except (TrialError, AnthropometryError) as exc:
            problems += [Problem(str(t.info["file"]), f"subject {sid}: {exc}", subject_id=sid,
                                 trial_id=t.trial_id) for t in kept]  # fmt: skip
            kept = []
        except (ValueError, KeyError, IndexError, FloatingPointError) as exc:  # as for a trial
            problems += [Problem(str(t.info["file"]), f"subject {sid}: calibration: unexpected "
                                 f"problem ({type(exc).__name__}: {exc})", subject_id=sid,
                                 trial_id=t.trial_id) for t in kept]  # fmt: skip
            kept = []
    repairs = [row for t in kept for row in repair_rows(t.subject_id, t.trial_id, t.poses.notes)]
    notes = [row for t in kept for row in note_rows(t.subject_id, t.trial_id, t.poses.notes)]
    if kept and anthropometry is not None:
        notes = static_notes + notes
    return SubjectIngest(sid, kept, anthropometry, problems, repairs, calibration, notes)


@dataclass(frozen=True, eq=False)
class SubjectTasks:
    """Every subject's ingest task, and what their results are assembled with.

    Attributes:
        dataset: the metadata.
        files: each task's file name in the folder (sorted by subject id, as the tasks).
        tasks: one per subject, for :func:`ingest_one_subject`.
        trials_done: (n_subjects,) trials done once the first k + 1 subjects are.
    """

    dataset: Dataset
    files: list[str]
    tasks: list[SubjectTask]
    trials_done: NDArray[np.int64]


def subject_tasks(root: Path, params: CleaningParams | None = None,
                  folder: Path | None = None) -> SubjectTasks:  # fmt: skip
    """Read and validate the metadata, and make one ingest task per subject (by subject id).

    ``folder``: where each subject's trials are written (None: handed back).
    """
    p = params if params is not None else CleaningParams()
    ds = read_dataset(Path(root))
    birds = tuple(sorted(ds.spec.birds))
    groups = ds.subject_rows()
    lm_tables: dict[str, Any] = {
        str(sid): landmark_table_arrays(tab, birds, ds.spec.hip_point_m, ds.spec.tracks)
        for sid, tab in ds.landmarks.groupby("subject_id", sort=True)
        if str(sid) in groups  # subjects with bad landmarks have no trials left
    }
    if ds.spec.markers is not None:  # the markers define them, per subject, in its task
        lm_tables = {sid: None for sid in groups}
    stature = dict(zip(ds.subjects["subject_id"].astype(str),
                       ds.subjects["stature_m"].astype(float), strict=True))  # fmt: skip
    files = [f"subject-{k:05d}.pkl" for k in range(len(groups))]
    static, pointer = ds.static_trials, ds.pointer_trials

    def mine(table: pd.DataFrame, sid: str) -> pd.DataFrame:
        return table[table["subject_id"] == sid] if len(table) else table

    tasks = [SubjectTask(ds.spec, p, lm_tables[sid], stature[sid], ds.trials.iloc[idx],
                         None if folder is None else Path(folder) / file, mine(static, sid),
                         mine(pointer, sid))
             for file, (sid, idx) in zip(files, groups.items(), strict=True)]  # fmt: skip
    done = np.cumsum([len(idx) for idx in groups.values()]).astype(np.int64)
    return SubjectTasks(ds, files, tasks, done)


def trials_progress(work: SubjectTasks, progress: Callable[[int, int], None] | None,
                    ) -> Callable[[int, int], None]:  # fmt: skip
    """A (subjects done, subjects) callback that calls ``progress`` with (trials done, trials)."""
    n_trials = len(work.dataset.trials)

    def subjects_done(done: int, _total: int) -> None:
        if progress is not None:
            progress(int(work.trials_done[done - 1]), n_trials)

    return subjects_done


def ingest_subjects(
    root: Path,
    params: CleaningParams | None = None,
    progress: Callable[[int, int], None] | None = None,
    execution: Execution | None = None,
    folder: Path | None = None,
) -> tuple[Dataset, list[tuple[str, SubjectIngest]], list[Problem]]:
    """Ingest every subject (one task each, run as ``execution`` says).

    Returns the metadata, each subject's file name and ingest (sorted by subject id), and the
    problems of the dataset as a whole. ``progress`` is called with (trials done, trials);
    ``folder`` as in :func:`subject_tasks`.
    """
    work = subject_tasks(root, params, folder)
    parts = map_ordered(ingest_one_subject, work.tasks, execution or Execution(),
                        trials_progress(work, progress))  # fmt: skip
    return work.dataset, list(zip(work.files, parts, strict=True)), list(work.dataset.problems)


def manifest(ds: Dataset, parts: list[tuple[str, SubjectIngest]],
             problems: list[Problem]) -> IngestManifest:  # fmt: skip
    """The manifest of subjects ingested to a folder (``parts`` as :func:`ingest_subjects`'s)."""
    used = [(file, part) for file, part in parts if part.anthropometry is not None]
    return IngestManifest(
        dataset=ds,
        files={part.subject_id: file for file, part in used},
        anthropometry={part.subject_id: part.anthropometry for _, part in used
                       if part.anthropometry is not None},
        problems=problems + [q for _, part in parts for q in part.problems],
        repairs=pd.DataFrame([r for _, part in parts for r in part.repairs],
                             columns=list(REPAIR_COLUMNS)),
        calibration=calibration_table(parts),
        notes=pd.DataFrame([r for _, part in parts if part.anthropometry is not None
                            for r in part.notes], columns=list(NOTE_COLUMNS)),
    )  # fmt: skip


def calibration_table(parts: list[tuple[str, SubjectIngest]]) -> pd.DataFrame:
    """tables/calibration.csv: every used subject's rows (:data:`CALIBRATION_COLUMNS`)."""
    return pd.DataFrame([r for _, part in parts if part.anthropometry is not None
                         for r in part.calibration], columns=list(CALIBRATION_COLUMNS))


def ingest(
    root: Path,
    params: CleaningParams | None = None,
    progress: Callable[[int, int], None] | None = None,
    execution: Execution | None = None,
) -> IngestResult:
    """Read, validate and clean a dataset; one bad trial is set aside, never fatal.

    Subjects are cleaned in worker processes when ``execution`` says so; the result does not
    depend on it. Trials are in subject-id order, then trials.csv order. ``progress`` is called
    with (trials done, trials). The whole dataset is held in memory: the pipeline streams it
    to a folder instead (:func:`ingest_to_folder`).

    Raises:
        IngestError: the dataset as a whole cannot be used (listing every fatal problem).
    """
    ds, parts, problems = ingest_subjects(root, params, progress, execution)
    kept = [t for _, part in parts for t in part.trials]
    anthropometry = {part.subject_id: part.anthropometry for _, part in parts
                     if part.anthropometry is not None}  # fmt: skip
    return IngestResult(ds, kept, anthropometry,
                        problems + [q for _, part in parts for q in part.problems],
                        calibration_table(parts))  # fmt: skip


def ingest_to_folder(
    root: Path,
    folder: Path,
    params: CleaningParams | None = None,
    progress: Callable[[int, int], None] | None = None,
    execution: Execution | None = None,
) -> IngestManifest:
    """:func:`ingest`, each subject's trials written to ``folder`` as soon as it is cleaned.

    Memory holds one subject per worker, whatever the dataset's size. With a Dask scheduler,
    ``folder`` must be on a filesystem the workers share.
    """
    Path(folder).mkdir(parents=True, exist_ok=True)
    ds, parts, problems = ingest_subjects(root, params, progress, execution, Path(folder))
    return manifest(ds, parts, problems)


def first_time_step(spec: DatasetSpec) -> tuple[str, float] | None:
    """The first readable listed raw file and its median time step [s], or None.

    For messages that must say what the time stamps are before blaming what follows from the
    declared rate (a cut-off above the Nyquist frequency of a rate declared 10 times too low).
    """
    from mocapik.ingest.markers import MarkerError

    kind = recording_kind(spec.kind)
    try:
        files = pd.read_csv(spec.root / "trials.csv", dtype=str, keep_default_na=False)["file"]
    except (OSError, ValueError, KeyError):
        return None
    for file in (posix_path(spec.root, str(f)) for f in files[:5]):
        try:
            if kind.read_file is None:
                rows, _ = read_records(spec.root / file, spec)
                time_s = rows[rows[:, 1] == rows[0, 1], 0]
            else:
                time_s = kind.read_file(spec.root / file, spec.markers).time_s
        except (TrialError, MarkerError, OSError, ValueError, IndexError):
            continue
        steps = np.diff(np.sort(time_s[np.isfinite(time_s)]))
        if len(steps[steps > 0]):
            return str(file), float(np.median(steps[steps > 0]))
    return None

