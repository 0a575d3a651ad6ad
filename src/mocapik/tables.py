"""CSV tables as bytes, in one format everywhere (so runs compare byte for byte)."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import pandas as pd

FLOAT_FORMAT = "%.10g"


def csv_bytes(frame: pd.DataFrame) -> bytes:
    """``frame`` as UTF-8 CSV: no index, Unix line ends, floats to 10 significant digits.

    The bytes pandas' ``to_csv`` gives with ``float_format=FLOAT_FORMAT`` (NaN as an empty
    field). The float columns are formatted here first: pandas formats each value through a
    slower path, and trial_errors.csv (47,040 rows at paper size) took 0.9 s instead of 0.5 s.
    """
    import numpy as np
    import pandas as pd

    columns = {}
    for k, (_, col) in enumerate(frame.items()):
        if isinstance(col.dtype, np.dtype) and col.dtype.kind == "f":  # not nullable floats
            columns[k] = pd.Series([FLOAT_FORMAT % v if v == v else "" for v in col.tolist()],
                                   dtype=object)  # fmt: skip
        else:
            columns[k] = col.reset_index(drop=True)
    formatted = pd.DataFrame(columns)
    formatted.columns = frame.columns
    text: str = formatted.to_csv(index=False, lineterminator="\n", float_format=FLOAT_FORMAT)
    return text.encode()
