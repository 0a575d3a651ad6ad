"""Read and validate a dataset directory's metadata: dataset.toml and the tables.

Every problem is collected in one pass. Problems that make the dataset unusable (no or broken
dataset.toml, an unknown unit, a missing or malformed table) are fatal; problems of one trial or
one subject set those trials aside. Positions are converted to [m] here; nothing else is.
dataset.toml is :mod:`mocapik.ingest.dataset_toml`'s, the 6-DOF kinds' tables
:mod:`mocapik.ingest.sensor_tables`', trials.csv :mod:`mocapik.ingest.trials_table`'s; this
module reads subjects.csv and puts them together.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.ingest.dataset_toml import (
    INCLUDING_TABLES,
    MARKER_KINDS,
    TRACKER_KINDS,
    IncludeError,
    included_files,
    read_spec,
)
from mocapik.ingest.problems import IngestError, Problem
from mocapik.ingest.sensor_tables import LANDMARK_COLUMNS, check_landmarks
from mocapik.ingest.spec import METRES_PER_UNIT, RADIANS_PER_UNIT, DatasetSpec
from mocapik.ingest.table_fields import numbers_in, read_table_csv, unsafe_id
from mocapik.ingest.trials_table import TRIAL_COLUMNS, TRIAL_KINDS, check_trials, unlisted_raw_files

FloatArray = NDArray[np.float64]

SUBJECT_COLUMNS = ("subject_id", "sex", "age_years", "stature_cm")


@dataclass(frozen=True, eq=False)
class Dataset:
    """A validated dataset's metadata; positions in [m] in ``L`` (targets) or bird frames.

    Attributes:
        spec: dataset.toml.
        subjects: subjects.csv (``stature_m`` added).
        landmarks: landmarks.csv with ``x_m, y_m, z_m`` (bird frame) and ``bird`` as Int64.
        trials: trials.csv with ``target_x_m, target_y_m, target_z_m`` and ``onset_s,
            offset_s`` (NaN when not given), only the usable reach trials.
        static_trials: the usable static trials (``kind = static``), the same columns.
        pointer_trials: the usable pointer trials (``kind = pointer``), with ``landmark``.
        problems: every non-fatal problem found (their trials are not in ``trials``).
    """

    spec: DatasetSpec
    subjects: pd.DataFrame
    landmarks: pd.DataFrame
    trials: pd.DataFrame
    problems: list[Problem] = field(default_factory=list)
    n_trials_listed: int = 0  # reach trials listed in trials.csv
    static_trials: pd.DataFrame = field(default_factory=pd.DataFrame)
    n_static_listed: int = 0  # static trials listed in trials.csv
    pointer_trials: pd.DataFrame = field(default_factory=pd.DataFrame)
    n_pointer_listed: int = 0  # pointer trials listed in trials.csv
    reach_keys: frozenset[tuple[str, str]] = frozenset()  # (subject, trial) of every reach listed

    def subject_rows(self) -> dict[str, NDArray[np.intp]]:
        """Each subject's rows of ``trials`` (positions, in trials.csv order), by subject id.

        The order in which ingest hands the subjects out, and the raw files are read ahead.
        """
        groups = self.trials.groupby("subject_id", sort=True).indices.items()
        return {str(sid): np.sort(idx) for sid, idx in sorted(groups)}


def read_dataset(root: Path) -> Dataset:
    """Read and validate every metadata file of the dataset at ``root``.

    Raises:
        IngestError: a fatal problem (listed in full).
    """
    spec = read_spec(root)
    root = spec.root
    fatal: list[Problem] = []
    subjects = read_table_csv(root, "subjects.csv", SUBJECT_COLUMNS, fatal)
    if spec.kind in MARKER_KINDS and not (root / "landmarks.csv").is_file():
        landmarks: pd.DataFrame | None = pd.DataFrame(columns=list(LANDMARK_COLUMNS))
    else:
        landmarks = read_table_csv(root, "landmarks.csv", LANDMARK_COLUMNS, fatal)
    trials = read_table_csv(root, "trials.csv", TRIAL_COLUMNS, fatal)
    if fatal:
        raise IngestError(fatal)
    assert subjects is not None and landmarks is not None and trials is not None
    trials["file"] = [posix_path(root, str(f)) for f in trials["file"]]
    problems: list[Problem] = []
    bad_subjects = dict.fromkeys(_check_subjects(subjects, problems, fatal), "subjects.csv")
    if spec.markers is None:  # the marker kinds define landmarks in [markers]
        for sid in check_landmarks(spec, subjects, landmarks, problems):
            bad_subjects[sid] = ("subjects.csv and landmarks.csv" if sid in bad_subjects
                                 else "landmarks.csv")  # fmt: skip
    listed = [str(f) for f in trials["file"]]
    kinds = trials["kind"].str.strip() if "kind" in trials else pd.Series(dtype=str)
    n_static, n_pointer = int(kinds.eq("static").sum()), int(kinds.eq("pointer").sum())
    reach = ~kinds.isin(["static", "pointer"]) if len(kinds) else pd.Series(True, trials.index)
    reach_keys = frozenset(zip(trials["subject_id"][reach].astype(str),
                               trials["trial_id"][reach].astype(str), strict=True))  # fmt: skip
    trials = check_trials(spec, subjects, trials, bad_subjects, problems, fatal)
    if fatal:
        raise IngestError(fatal)
    unlisted_raw_files(spec.root, listed, problems)
    static = (trials["kind"] == "static").to_numpy()
    pointer = (trials["kind"] == "pointer").to_numpy()
    return Dataset(spec, subjects, landmarks,
                   trials[~static & ~pointer].reset_index(drop=True), problems,
                   len(listed) - n_static - n_pointer, trials[static].reset_index(drop=True),
                   n_static, trials[pointer].reset_index(drop=True), n_pointer,
                   reach_keys)  # fmt: skip


def _check_subjects(subjects: pd.DataFrame, problems: list[Problem],
                    fatal: list[Problem]) -> set[str]:  # fmt: skip
    bad_ids: set[str] = set()
    for line, sid in enumerate(subjects["subject_id"].astype(str), start=2):
        why = unsafe_id(sid)
        if why is not None:
            problems.append(Problem("subjects.csv", f"subject_id {sid!r} cannot name files "
                                    f"({why}): expected letters, digits, '-', '_' or '.' not "
                                    "first; its trials are set aside", row=line,
                                    column="subject_id", subject_id=sid))  # fmt: skip
            bad_ids.add(sid)
    dup = subjects["subject_id"][subjects["subject_id"].duplicated()]
    for i, sid in dup.items():
        fatal.append(Problem("subjects.csv", f"subject_id {sid!r} appears more than once",
                             row=int(str(i)) + 2, column="subject_id", fatal=True))  # fmt: skip
    if subjects.empty:
        fatal.append(Problem("subjects.csv", "no subjects", fatal=True))
    wrong = numbers_in(subjects, "subjects.csv", ("stature_cm",), problems)
    bad = set(subjects["subject_id"][wrong])
    stature = subjects["stature_cm"].to_numpy()
    for i in np.flatnonzero(~wrong & ((stature < 100.0) | (stature > 250.0))):
        sid = str(subjects["subject_id"].iloc[i])
        problems.append(Problem("subjects.csv", f"stature_cm {stature[i]} is outside 100..250 cm"
                                f"{_stature_unit_hint(float(stature[i]))}", row=int(i) + 2,
                                column="stature_cm", subject_id=sid))  # fmt: skip
        bad.add(sid)
    subjects["stature_m"] = stature / 100.0
    return bad | bad_ids


def _stature_unit_hint(stature: float) -> str:
    """``: in metres? ...`` where another unit makes a stature a person's, else ``""``."""
    for unit, cm_per_unit in (("metres", 100.0), ("inches", 2.54), ("mm", 0.1)):
        if 100.0 <= stature * cm_per_unit <= 250.0:
            return f": in {unit}? give {stature * cm_per_unit:.1f} (stature_cm is in cm)"
    return ""


def posix_path(root: Path, file: str) -> str:
    """trials.csv's ``file`` with a Windows export's backslashes read as separators.

    A path that exists as written is kept (a backslash may be part of a POSIX file name).
    """
    if "\\" not in file or (root / file).exists():
        return file
    return file.replace("\\", "/")


# Re-exported: what callers outside ingest take from here.
__all__ = ["INCLUDING_TABLES", "LANDMARK_COLUMNS", "MARKER_KINDS", "METRES_PER_UNIT",
           "RADIANS_PER_UNIT", "TRACKER_KINDS", "TRIAL_COLUMNS", "TRIAL_KINDS", "Dataset",
           "DatasetSpec", "IncludeError", "IngestError", "included_files", "read_dataset",
           "read_spec", "unsafe_id"]  # fmt: skip
