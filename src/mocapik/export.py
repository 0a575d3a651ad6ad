"""OpenSim files: landmark paths as .trc, joint angles as .mot (pure text builders).

``.trc``: OpenSim's marker file (tab-separated; positions in metres, ``Units m``).
``.mot``: OpenSim's motion file (``inDegrees=yes``), one column per coordinate named as the
joint column names, which are the coordinate names of :func:`mocapik.osim.to_osim`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mocapik.joints import JOINT_NAMES, LANDMARKS

FloatArray = NDArray[np.float64]


def _rows(values: FloatArray) -> list[str]:
    return ["\t".join(repr(float(v)) for v in row) for row in values]


def trc_text(name: str, time_s: FloatArray, landmarks_m: FloatArray, rate_hz: float,
             labels: tuple[str, ...] = LANDMARKS) -> str:  # fmt: skip
    """A .trc file of landmark paths (T, 11, 3) [m] in ``L`` at ``time_s`` (T,).

    ``labels``: the markers' names, for other points than the 11 landmarks (T, len(labels), 3).
    """
    n = len(time_s)
    names = list(labels)
    rate_hz = float(rate_hz)  # a numpy float's repr is not a number to OpenSim
    head = [
        f"PathFileType\t4\t(X/Y/Z)\t{name}.trc",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
        "\tOrigNumFrames",
        f"{rate_hz!r}\t{rate_hz!r}\t{n}\t{len(names)}\tm\t{rate_hz!r}\t1\t{n}",
        "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t",
        "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(len(names))),
        "",
    ]
    data = np.column_stack([np.arange(1, n + 1), time_s, landmarks_m.reshape(n, -1)])
    # Times on a uniform base carry float noise (0.018000000000000002); 1 ns is far below
    # any tracker's resolution.
    data[:, 1] = np.round(data[:, 1], 9)
    body = [f"{int(r[0])}\t" + "\t".join(repr(float(v)) for v in r[1:]) for r in data]
    return "\n".join(head + body) + "\n"


def mot_text(name: str, time_s: FloatArray, q_rad: FloatArray) -> str:
    """A .mot file of joint angles (T, 14) [rad], written in degrees."""
    head = [name, "version=1", f"nRows={len(time_s)}", f"nColumns={1 + len(JOINT_NAMES)}",
            "inDegrees=yes", "endheader", "time\t" + "\t".join(JOINT_NAMES)]  # fmt: skip
    data = np.column_stack([time_s, np.rad2deg(q_rad)])
    return "\n".join(head + _rows(data)) + "\n"
