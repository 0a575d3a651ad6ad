"""Problems found in a dataset: where (file, row, column), what was expected, and how bad.

A fatal problem stops the run before any work (:class:`IngestError` lists every one found);
any other sets one trial (or one subject's trials) aside into quarantine, and the run goes on.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mocapik.errors import MocapikError

if TYPE_CHECKING:  # pandas loads when a table is read, not with dataset.toml
    import pandas as pd

QUARANTINE_COLUMNS = ("subject_id", "trial_id", "file", "stage", "reason")
REPAIR_COLUMNS = ("subject_id", "trial_id", "sensor", "kind", "count", "seconds")
# tables/trial_notes.csv: what a reader saw in a trial that is no repair (a cluster's rigid-fit
# residual, the turns a followed pelvis took off).
NOTE_COLUMNS = ("subject_id", "trial_id", "note")
UNLISTED = "raw file not listed in trials.csv: ignored"  # a file's problem, not a trial's


def nothing_to_reconstruct(reaches_listed: int) -> str:
    """Why a run stops after an ingest that kept no trial (``mocapik check`` says the same)."""
    if reaches_listed == 0:
        return ("no reach trial is listed (kind reach, or empty): there is nothing to "
                "reconstruct")  # fmt: skip
    return "every listed trial was set aside at ingest: there is nothing to reconstruct"


class Repair(str):
    """A repair made to a trial's records: its note for people, and its row of repairs.csv.

    Attributes:
        sensor: the sensor (bird) number, 0 for the file as a whole.
        kind: what was repaired (``gaps_filled``, ``repeats_collapsed``, ...).
        number: how many rows or events (the table's ``count``).
        seconds: how long, for gaps [s] (0 otherwise).
    """

    sensor: int
    kind: str
    number: int
    seconds: float

    def __new__(cls, text: str, *, sensor: int, kind: str, number: int,
                seconds: float = 0.0) -> Repair:  # fmt: skip
        """The note ``text``, and what was repaired (see the class docstring)."""
        self = super().__new__(cls, text)
        self.sensor, self.kind, self.number = int(sensor), kind, int(number)
        self.seconds = float(seconds)
        return self

    def __reduce__(self) -> tuple[object, ...]:
        return (_repair, (str(self), self.sensor, self.kind, self.number, self.seconds))


def _repair(text: str, sensor: int, kind: str, number: int, seconds: float) -> Repair:
    return Repair(text, sensor=sensor, kind=kind, number=number, seconds=seconds)


def repair_rows(subject_id: str, trial_id: str, notes: list[str]) -> list[tuple[object, ...]]:
    """The rows of ``tables/repairs.csv`` for one trial's notes (the repairs among them)."""
    return [(subject_id, trial_id, n.sensor, n.kind, n.number, n.seconds)
            for n in notes if isinstance(n, Repair)]  # fmt: skip


def note_rows(subject_id: str, trial_id: str, notes: list[str]) -> list[tuple[object, ...]]:
    """The rows of ``tables/trial_notes.csv`` for one trial's notes (those not repairs)."""
    return [(subject_id, trial_id, str(n)) for n in notes if not isinstance(n, Repair)]


@dataclass(frozen=True)
class Problem:
    """One thing wrong with the input.

    Attributes:
        file: path relative to the dataset directory.
        message: what is wrong and what was expected.
        row: 1-based line number in the file (the header is line 1), or None.
        column: the column's name, or None.
        subject_id, trial_id: what it concerns ("" for the whole dataset / subject).
        fatal: True if the run cannot go on.
        stage: the pipeline stage that found it.
    """

    file: str
    message: str
    row: int | None = None
    column: str | None = None
    subject_id: str = ""
    trial_id: str = ""
    fatal: bool = False
    stage: str = "ingest"

    def __str__(self) -> str:
        where = self.file
        if self.row is not None:
            where += f", line {self.row}"
        if self.column is not None:
            where += f", column {self.column!r}"
        return f"{where}: {self.message}"


class IngestError(MocapikError):
    """The dataset cannot be read at all; ``problems`` lists every fatal problem found."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems
        lines = [str(p) for p in problems]
        head = f"the dataset cannot be used ({len(lines)} problem{'s' * (len(lines) != 1)})"
        super().__init__(head + ":\n  " + "\n  ".join(lines))

    def __reduce__(self) -> tuple[type[IngestError], tuple[list[Problem]]]:
        return (IngestError, (self.problems,))  # pickled (from a worker) by its problems


def quarantine_frame(problems: list[Problem]) -> pd.DataFrame:
    """The quarantine table (the data contract's columns), one row per trial or file set aside."""
    import pandas as pd

    rows = [(p.subject_id, p.trial_id, p.file, p.stage, str(p)) for p in problems if not p.fatal]
    frame = pd.DataFrame(rows, columns=list(QUARANTINE_COLUMNS))
    return frame.sort_values(["subject_id", "trial_id", "file", "stage"], kind="stable")


# How a cluster's reason (markers._misshapen) names two labels whose exchange fits it
# (segment, label, label): read where the subject's reaches are compared, without importing
# the marker machinery (and numba) into a tracker dataset's workers.
SWAPPED = re.compile(r"the (\w+) cluster does not keep .*: (\S+) and (\S+) look swapped in "
                     r"this file")
