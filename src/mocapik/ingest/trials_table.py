"""trials.csv checked row by row: kinds, targets, files, postures; every problem at once."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.ingest.problems import UNLISTED, Problem
from mocapik.ingest.spec import DatasetSpec
from mocapik.ingest.table_fields import numbers_in, unsafe_id
from mocapik.joints import JOINT_NAMES

TRIAL_COLUMNS = (
    "subject_id", "trial_id", "file", "target_azimuth_deg", "target_height",
    "target_distance_cm", "target_x", "target_y", "target_z", "repetition",
)  # fmt: skip


HEIGHTS = ("eye", "low")
TARGET_FIELDS = ("target_azimuth_deg", "target_height", "target_distance_cm", "target_x",
                 "target_y", "target_z")  # fmt: skip


POSTURES = ("zero", "held")  # what a static trial holds (mocapik.ingest.held_posture)


RAW_SUFFIXES = frozenset({".csv", ".c3d", ".trc"})  # the raw files an unlisted one may be


# trials.csv's kind column: a reach is analysed, a static trial only calibrates its subject, a
# pointer trial gives the landmark its `landmark` column names (kind c3d-markers).
TRIAL_KINDS = ("reach", "static", "pointer")


# A target farther than this from its azimuth label (in trials.csv) contradicts it [deg].
MAX_AZIMUTH_LABEL_ERROR_DEG = 20.0


def _fields(trials: pd.DataFrame,
            problems: list[Problem]) -> tuple[pd.DataFrame, NDArray[np.bool_]]:  # fmt: skip
    """trials.csv's fields parsed (kinds, numbers, text), and the rows a field makes unusable."""
    trials = trials.copy()
    trials["_line"] = np.arange(len(trials)) + 2
    kind = (trials["kind"].astype(str).str.strip() if "kind" in trials
            else pd.Series("", index=trials.index))  # fmt: skip
    trials["kind"] = kind.where(kind != "", "reach")
    numeric = ("target_azimuth_deg", "target_distance_cm", "target_x", "target_y", "target_z",
               "repetition")  # fmt: skip
    # A static or pointer trial has no target: its target columns may be empty. So may a
    # reach's, every one of them: a recording only reconstructed (no model needs its target).
    untargeted = np.logical_and.reduce([trials[c].fillna("").astype(str).str.strip().eq("")
                                        .to_numpy() for c in TARGET_FIELDS])  # fmt: skip
    trials["has_target"] = ~untargeted | trials["kind"].isin(["static", "pointer"])
    no_target = trials["kind"].isin(["static", "pointer"]).to_numpy() | untargeted
    wrong = numbers_in(trials, "trials.csv", numeric, problems, optional=no_target)
    trials.loc[untargeted & (trials["kind"] == "reach").to_numpy(), "repetition"] = (
        trials.loc[untargeted & (trials["kind"] == "reach").to_numpy(), "repetition"].fillna(1.0))
    for col in ("landmark", "posture"):  # the landmark a pointer trial probes; a static's pose
        if col in trials:
            trials[col] = trials[col].fillna("").astype(str).str.strip()
    for col in ("onset_s", "offset_s"):
        if col in trials:
            wrong |= numbers_in(trials, "trials.csv", (col,), problems, optional=True)
        else:
            trials[col] = np.nan
    # A static trial's held angles, where the lab knows them (mocapik.ingest.held_posture).
    declared = tuple(f"{name}_deg" for name in JOINT_NAMES if f"{name}_deg" in trials)
    wrong |= numbers_in(trials, "trials.csv", declared, problems, optional=True)
    return trials, wrong


def check_trials(spec: DatasetSpec, subjects: pd.DataFrame, trials: pd.DataFrame,
                 bad_subjects: Mapping[str, str], problems: list[Problem],
                 fatal: list[Problem]) -> pd.DataFrame:  # fmt: skip
    """trials.csv's usable rows (numbers parsed, targets in [m]); the others in ``problems``.

    ``bad_subjects``: subject -> the tables (subjects.csv, landmarks.csv) whose rows for it
    are unusable; its trials are set aside naming them.
    """
    trials, wrong = _fields(trials, problems)
    key = trials["subject_id"] + "/" + trials["trial_id"]
    for i in np.flatnonzero(key.duplicated().to_numpy()):
        fatal.append(Problem("trials.csv", f"trial {key.iloc[i]} appears more than once",
                             row=int(i) + 2, column="trial_id", fatal=True))  # fmt: skip
    known = set(subjects["subject_id"])
    keep = ~wrong
    first_listing: dict[Path, tuple[str, str, int]] = {}
    root = spec.root.resolve()
    contradicted = judged = 0
    for k, row in enumerate(trials.itertuples(index=False)):
        sid, tid, line = str(row.subject_id), str(row.trial_id), k + 2

        def reject(message: str, column: str | None = None) -> None:
            problems.append(Problem("trials.csv", message, row=line, column=column,  # noqa: B023
                                    subject_id=sid, trial_id=tid))  # noqa: B023  # fmt: skip
            keep[k] = False  # noqa: B023

        why = unsafe_id(tid)
        if why is not None:
            reject(f"trial_id {tid!r} cannot name files ({why}): expected letters, digits, "
                   "'-', '_' or '.' not first", "trial_id")
        if sid not in known:
            reject(f"subject {sid!r} is not in subjects.csv", "subject_id")
        elif sid in bad_subjects:
            keep[k] = False
            problems.append(Problem(str(row.file), f"set aside: subject {sid} in "
                                    f"{bad_subjects[sid]} cannot be used (said with its line)",
                                    subject_id=sid, trial_id=tid))  # fmt: skip
        for message, column in _row_problems(spec, row):
            reject(message, column)
        why = _azimuth_problem(spec, row)
        if why is not None:
            reject(why, "target_azimuth_deg")
            contradicted += 1
        judged += row.kind == "reach" and np.isfinite(row.target_azimuth_deg)
        why = _file_problem(spec.root, str(row.file), root, first_listing, (sid, tid, line),
                            row.kind != "reach", bool(keep[k]))  # fmt: skip
        if why is not None:
            reject(why, "file")
    if judged >= 3 and contradicted > judged / 2:
        hip = ", ".join(f"{v / spec.metres_per_unit:g}" for v in spec.hip_point_m)
        fatal.append(Problem("dataset.toml", f"[seat].hip_point = [{hip}] ({spec.length_unit}): "
                             f"seen from it, the targets of {contradicted} of {judged} reach "
                             "trials lie at other azimuths than trials.csv labels them: the hip "
                             "point is not where the subjects sit, or the targets' coordinates "
                             "are not in the lab frame L", fatal=True))  # fmt: skip
    trials = trials[keep].copy()
    m = spec.metres_per_unit
    for axis in "xyz":
        trials[f"target_{axis}_m"] = trials[f"target_{axis}"] * m
    far = np.linalg.norm(trials[["target_x_m", "target_y_m", "target_z_m"]].to_numpy(), axis=1)
    for i in np.flatnonzero(far > 3.0):
        r = trials.iloc[i]
        problems.append(
            Problem(
                "trials.csv",
                f"target {far[i]:.1f} m from the hip point is not "
                f"a seated reach; is [units].length = {spec.length_unit!r} "
                "right?",
                row=int(r["_line"]),
                column="target_x",
                subject_id=str(r["subject_id"]),
                trial_id=str(r["trial_id"]),
            )
        )
    trials = trials[~(far > 3.0)]
    trials["repetition"] = trials["repetition"].fillna(0).astype(np.int64)
    return trials.reset_index(drop=True)


def _row_problems(spec: DatasetSpec, row: Any) -> list[tuple[str, str]]:
    """(message, column) for what is wrong with a row's kind, target height and repetition."""
    out: list[tuple[str, str]] = []
    if row.kind not in TRIAL_KINDS:
        out.append((f"kind must be {' or '.join(TRIAL_KINDS)} (or empty for reach), got "
                    f"{row.kind!r}", "kind"))  # fmt: skip
    if row.kind == "pointer":
        why = _pointer_problem(spec, str(getattr(row, "landmark", "")))
        if why is not None:
            out.append((why, "landmark" if "landmark" in why else "kind"))
    elif row.kind == "reach" and row.has_target and str(row.target_height) not in HEIGHTS:
        out.append((f"target_height must be eye or low, got {row.target_height!r}",
                    "target_height"))  # fmt: skip
    posture = str(getattr(row, "posture", ""))
    if row.kind == "static" and posture not in ("", *POSTURES):
        out.append((f"posture must be {' or '.join(POSTURES)} (or empty for zero), got "
                    f"{posture!r}", "posture"))  # fmt: skip
    elif row.kind != "static" and posture:
        out.append(("posture is for a static trial (kind = static): what it held", "posture"))
    if np.isfinite(row.repetition) and row.repetition % 1 != 0:
        out.append((f"repetition must be a whole number, got {float(row.repetition):g}",
                    "repetition"))  # fmt: skip
    return out


def _azimuth_problem(spec: DatasetSpec, row: Any) -> str | None:
    """A target whose position contradicts its azimuth label, or None."""
    hip, unit = spec.hip_point_m, spec.metres_per_unit
    azimuth = float(np.degrees(np.arctan2(-(row.target_y * unit - hip[1]),
                                          row.target_x * unit - hip[0])))  # fmt: skip
    if (np.isfinite(azimuth) and np.isfinite(row.target_azimuth_deg)
            and abs(azimuth - row.target_azimuth_deg) > MAX_AZIMUTH_LABEL_ERROR_DEG):
        return (f"target_azimuth_deg is {row.target_azimuth_deg:g} but the target's position "
                f"(target_x, target_y) lies at {azimuth:.0f} degrees azimuth from the hip point "
                "(0 = straight ahead, + to the right): the label or the coordinates are wrong")
    return None


def _pointer_problem(spec: DatasetSpec, landmark: str) -> str | None:
    """Why a pointer trial's row cannot be used, or None."""
    probed = getattr(spec.markers, "probed", ())
    if spec.kind != "c3d-markers":
        return (f"a pointer trial is for kind c3d-markers (a wand's markers); with kind "
                f"{spec.kind!r} landmarks are digitised in landmarks.csv")  # fmt: skip
    if landmark not in probed:
        marked = f"the probed ones are {', '.join(probed)}" if probed else "none is"
        return (f"landmark {landmark!r} of a pointer trial must be one [markers.landmarks] "
                f"marks {{pointer = true}}; {marked}")  # fmt: skip
    return None


def _file_problem(dataset: Path, file: str, root: Path,
                  first_listing: dict[Path, tuple[str, str, int]], listing: tuple[str, str, int],
                  static: bool, usable: bool) -> str | None:  # fmt: skip
    """Why trials.csv's ``file`` cannot be read as this trial's, or None.

    A reach's file is noted in ``first_listing`` when its row is otherwise ``usable``, so that
    a second reach of it is refused (a listing set aside for its row analyses nothing).
    """
    resolved = _resolved(dataset / file)
    if resolved is None:
        return f"raw file {file} is a symbolic link that loops"
    if not resolved.is_relative_to(root):
        return f"file {file!r} points outside the dataset directory"
    if not resolved.is_file():
        if resolved.exists():
            what = "a folder" if resolved.is_dir() else "no regular file (a FIFO, socket, device)"
            return f"raw file {file} is listed but is {what}: a trial's file is a regular file"
        twin = _case_twin(dataset, file)
        return f"raw file {file} is listed but does not exist" + (
            f"; {twin} does (file names are case-sensitive here)" if twin else "")
    if static:  # a static trial may be a still stretch of a reach's file (onset_s..offset_s)
        return None
    if resolved in first_listing:
        first_sid, first_tid, first_line = first_listing[resolved]
        return (f"raw file {file} is already listed as trial {first_sid}/{first_tid} (line "
                f"{first_line}): a recording is analysed once")  # fmt: skip
    if usable:
        first_listing[resolved] = listing
    return None


def _case_twin(dataset: Path, file: str) -> str | None:
    """The path under ``dataset`` that spells ``file`` in other letter case, if one exists."""
    here, parts = dataset, []
    for part in Path(file).parts:
        if (here / part).exists():
            here, found = here / part, part
        else:
            try:
                found = next(p.name for p in sorted(here.iterdir())
                             if p.name.lower() == part.lower())  # fmt: skip
            except (OSError, StopIteration):
                return None
            here = here / found
        parts.append(found)
    return "/".join(parts)


def _resolved(path: Path) -> Path | None:
    """``path`` with every link followed; None for a link that loops."""
    try:
        resolved = path.resolve()
        resolved.is_file()  # a loop shows here on some Pythons
    except (RuntimeError, OSError):
        return None
    return resolved


def unlisted_raw_files(root: Path, files: list[str], problems: list[Problem]) -> None:
    """Each raw file under raw/ (.csv, .c3d, .trc) that trials.csv does not list, as a note."""
    listed = {_resolved(root / f) for f in files}
    raw = root / "raw"
    if not raw.is_dir():
        return
    for path in sorted(raw.rglob("*")):
        if path.suffix.lower() not in RAW_SUFFIXES:
            continue
        if _resolved(path) not in listed:
            rel = path.relative_to(root).as_posix()
            problems.append(
                Problem(
                    rel,
                    UNLISTED,
                    subject_id=path.parent.name,
                    trial_id=path.stem,
                )
            )
