"""CSV bytes: the same as pandas' own float formatting, whatever the columns hold."""

from __future__ import annotations

import numpy as np
import pandas as pd

from mocapik.csv_bytes import FLOAT_FORMAT, csv_bytes


def _pandas(frame: pd.DataFrame) -> bytes:
    return frame.to_csv(index=False, lineterminator="\n", float_format=FLOAT_FORMAT).encode()


def test_csv_bytes_equal_pandas_float_format() -> None:
    rng = np.random.default_rng(0)
    frame = pd.DataFrame({
        "id": ["a", "b,c", 'q"uote', "", "line\nbreak", None],
        "x": [np.pi, -0.0, np.nan, np.inf, -np.inf, 1e-300],
        "y32": np.array([1 / 3, 2.5, np.nan, 1e20, -7.0, 0.1], dtype=np.float32),
        "n": np.arange(6),
        "flag": [True, False, True, True, False, False],
        "opt": pd.array([1.5, None, 2.0, 3.0, None, 4.0], dtype="Float64"),
    }, index=[5, 3, 1, 0, 2, 4])  # fmt: skip
    frame["z"] = rng.normal(size=6) * 10.0 ** rng.integers(-12, 12, 6)
    assert csv_bytes(frame) == _pandas(frame)


def test_csv_bytes_of_empty_and_duplicate_columns() -> None:
    empty = pd.DataFrame({"a": pd.Series([], dtype=float), "b": pd.Series([], dtype=str)})
    assert csv_bytes(empty) == _pandas(empty)
    dup = pd.DataFrame([[1.25, 2.5], [np.nan, 3.0]], columns=["v", "v"])
    assert csv_bytes(dup) == _pandas(dup)
