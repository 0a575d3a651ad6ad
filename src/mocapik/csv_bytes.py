"""CSV tables as bytes, in one format everywhere (so runs compare byte for byte)."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pathlib import Path

    import pandas as pd

FLOAT_FORMAT = "%.10g"


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    """``frame`` written to ``path`` as :func:`csv_bytes` gives it, in pieces (no copy held)."""
    with open(path, "w", encoding="utf-8", newline="") as fh:
        frame.to_csv(fh, index=False, lineterminator="\n", float_format=FLOAT_FORMAT)


def csv_bytes(frame: pd.DataFrame) -> bytes:
    """``frame`` as UTF-8 CSV: no index, Unix line ends, floats to 10 significant digits.

    NaN is an empty field.
    """
    text: str = frame.to_csv(index=False, lineterminator="\n", float_format=FLOAT_FORMAT)
    return text.encode()
