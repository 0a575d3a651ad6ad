"""Fields of the dataset's tables: CSV read as text, numbers checked row by row, safe ids.

Shared by the parsers of dataset.toml, trials.csv and the 6-DOF kinds' tables.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.problems import Problem

if TYPE_CHECKING:  # pandas loads when a table is read, not with dataset.toml
    import pandas as pd

FloatArray = NDArray[np.float64]


ID_COLUMNS = frozenset({"subject_id", "trial_id", "landmark"})


def read_table_csv(root: Path, name: str, required: tuple[str, ...],
                   fatal: list[Problem]) -> pd.DataFrame | None:  # fmt: skip
    """``root/name`` as text fields, ids stripped; None (the problem in ``fatal``) if unusable."""
    import pandas as pd

    path = root / name
    if not path.is_file():
        fatal.append(Problem(name, "missing: every dataset needs it (see "
                             "data_schema/contract.json)", fatal=True))  # fmt: skip
        return None
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False, encoding="utf-8")
    except UnicodeDecodeError as exc:
        fatal.append(Problem(name, f"not UTF-8 text ({exc.reason} at byte {exc.start})",
                             fatal=True))  # fmt: skip
        return None
    except (pd.errors.EmptyDataError, pd.errors.ParserError) as exc:
        fatal.append(Problem(name, f"not a CSV table: {str(exc).strip()}", fatal=True))
        return None
    missing = [c for c in required if c not in frame.columns]
    if missing:
        hint = separator_hint(list(frame.columns), EXPORT_WITH_COMMAS)
        fatal.append(Problem(name, f"missing column(s) {', '.join(missing)}; expected at least "
                             f"{', '.join(required)}{hint}", row=1, fatal=True))  # fmt: skip
        return None
    # A spreadsheet's trailing ",,,," rows are no rows (those inside keep their line numbers).
    keep = len(frame)
    while keep and not frame.iloc[keep - 1].str.strip().ne("").any():
        keep -= 1
    frame = frame.iloc[:keep]
    for col in ID_COLUMNS & set(frame.columns):  # "S01 " is S01: ids are compared as written
        frame[col] = frame[col].str.strip()
    return frame


EXPORT_WITH_COMMAS = "export it again with ',' between fields and '.' in numbers"
LOG_WAYS_OUT = (f"{EXPORT_WITH_COMMAS}, or read it as kind tracker-table, whose "
                "[table].delimiter takes any")  # fmt: skip


def separator_hint(header: tuple[str, ...] | list[str], way_out: str = LOG_WAYS_OUT,
                   expected: str = ",") -> str:  # fmt: skip
    """What to say of a header read as one field holding another separator (else "").

    ``expected``: the separator it was read with (the tracker logs' and the dataset's tables
    are comma-separated with decimal points); ``way_out``: what the user can do (``{sep}``
    there becomes the separator found).
    """
    if len(header) != 1:
        return ""
    sep = next((c for c in (",", ";", "\t", "|") if c != expected and c in header[0]), None)
    if sep is None:
        return ""
    instead = "commas" if expected == "," else f"{expected!r} as [table].delimiter says"
    decimal = " (a spreadsheet's export, perhaps with decimal commas?)" if sep == ";" else ""
    return (f": its fields are separated by {sep!r}, not {instead}{decimal}; "
            f"{way_out.replace('{sep}', repr(sep))}")


def header_hint(header: tuple[str, ...] | list[str], expected: tuple[str, ...] | list[str]) -> str:
    """What to say of a tracker log's first line that is not ``expected`` (else "").

    Another separator (:func:`separator_hint`), a first line of numbers (no header line), or
    the expected names in other letter case.
    """
    hint = separator_hint(header)
    if hint:
        return hint
    fields = [h.strip() for h in header]
    try:
        [float(f) for f in fields]
    except ValueError:
        pass
    else:
        return ": the first line holds numbers: the file has no header line (add it)"
    if sorted(f.lower() for f in fields) == sorted(e.lower() for e in expected):
        return ": the names differ from it only in letter case (they are case-sensitive)"
    return ""


def numbers_in(frame: pd.DataFrame, name: str, columns: tuple[str, ...], bad: list[Problem], *,
             optional: bool | NDArray[np.bool_] = False) -> NDArray[np.bool_]:  # fmt: skip
    """Convert ``columns`` in place to float; rows with text or non-finite values come back True.

    ``optional``: an empty field is NaN, not an error (for every row, or the rows where True).
    """
    import pandas as pd

    wrong = np.zeros(len(frame), dtype=bool)
    for col in columns:
        text = frame[col].astype(str).str.strip()
        values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=np.float64)
        empty = text.eq("").to_numpy()
        not_ok = ~np.isfinite(values) & ~(optional & empty)
        for i in np.flatnonzero(not_ok):
            sid = str(frame["subject_id"].iloc[i]) if "subject_id" in frame else ""
            tid = str(frame["trial_id"].iloc[i]) if "trial_id" in frame else ""
            bad.append(
                Problem(
                    name,
                    f"expected a finite number, got {text.iloc[i]!r}",
                    row=int(i) + 2,
                    column=col,
                    subject_id=sid,
                    trial_id=tid,
                )
            )
        frame[col] = values
        wrong |= not_ok
    return wrong


def unsafe_id(value: str) -> str | None:
    """Why ``value`` cannot be a subject or trial id (it names output files), or None.

    Ids become file and folder names (``mocapik export``): a path separator, a leading dot
    (``..``) or a control character could put a file outside the output folder.
    """
    if not value:
        return "it is empty"
    if "/" in value or "\\" in value:
        return "it has a path separator"
    if value.startswith("."):
        return "it starts with a dot"
    if any(ord(c) < 32 for c in value):
        return "it has a control character"
    return None


def need_key(table: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str,
             fatal: list[Problem]) -> Any:  # fmt: skip
    """``table[key]`` if there and of ``kind``; else None, and the problem in ``fatal``."""
    if key not in table:
        fatal.append(Problem("dataset.toml", f"missing key {where}{key}", fatal=True))
        return None
    value = table[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if not isinstance(value, kind) or (isinstance(value, bool) and bool not in kinds):
        fatal.append(Problem("dataset.toml", f"{where}{key} has the wrong type "
                             f"({type(value).__name__}: {value!r})", fatal=True))  # fmt: skip
        return None
    return value
