"""One C3D reader for both optical kinds: POINT (markers) and ROTATION (segment poses).

Read through ezc3d's own classes, not its Python dictionaries: building those (every parameter,
the camera masks, analogs) costs a third again of the parse, and only POINT and ROTATION are
used. Lengths in [m] (POINT:UNITS, mm when absent); a marker sample whose residual is negative,
or that sits at exactly (0, 0, 0), was not seen (NaN).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapik.errors import MocapikError
from mocapik.ingest.spec import METRES_PER_UNIT

FloatArray = NDArray[np.float64]


class C3DError(MocapikError):
    """The file is no C3D file ezc3d can read, or lacks what was asked for."""


@dataclass(frozen=True, eq=False)
class C3DContent:
    """What a C3D file holds of POINT and ROTATION.

    Attributes:
        point_labels: the markers' labels, as written (LABELS, LABELS2, ...).
        points_m: (3, M, T) marker positions [m], NaN where not seen.
        point_rate_hz: POINT:RATE [Hz].
        rotation_labels: the segments' labels (ROTATION:LABELS), or () without the group.
        rotations: (4, 4, S, T) segment poses, translations in [m], or None without the group.
        rotation_rate_hz: ROTATION:RATE [Hz] (NaN without the group).
        point_unit: the length unit the numbers were read in: POINT:UNITS, or where that is
            empty or absent ``unit_if_absent`` (:func:`read_c3d`).
        unit_declared: whether POINT:UNITS gave it.
    """

    point_labels: tuple[str, ...]
    points_m: FloatArray
    point_rate_hz: float
    rotation_labels: tuple[str, ...] = ()
    rotations: FloatArray | None = None
    rotation_rate_hz: float = float("nan")
    point_unit: str = "mm"
    unit_declared: bool = True


def read_c3d(path: Path, *, rotations: bool = False, unit_if_absent: str = "mm") -> C3DContent:
    """A C3D file's markers (and, with ``rotations``, its ROTATION group).

    ``unit_if_absent``: the length unit where POINT:UNITS is empty or absent (C3D's own
    default is mm; files written by scripts often leave it empty over metres). A declared
    unit is always the file's.

    Raises:
        C3DError: not readable, or an unknown POINT:UNITS.
    """
    from ezc3d import ezc3d as c3d_lib

    try:
        c3d = c3d_lib.c3d(str(path), c3d_lib.Options())
    except (RuntimeError, OSError, ValueError) as exc:
        raise C3DError(f"not a readable C3D file ({exc})") from None
    params = c3d.parameters()
    point = params.group("POINT")
    declared, frames = declared_frames(path), int(c3d.header().nbFrames())
    if declared is not None and frames < declared:
        raise C3DError(f"the file is cut short: its header lists {declared} frames, {frames} "
                       "are in it (an interrupted copy or export?)")  # fmt: skip

    def strings(group: Any, name: str) -> list[str]:
        return list(group.parameter(name).valuesAsString()) if group.isParameter(name) else []

    declared_unit = (strings(point, "UNITS") or [""])[0].strip()
    unit = declared_unit or unit_if_absent
    if unit not in METRES_PER_UNIT:
        raise C3DError(f"POINT:UNITS {unit!r} is not a length unit mocapik knows "
                       f"({', '.join(METRES_PER_UNIT)})")  # fmt: skip
    metres = METRES_PER_UNIT[unit]
    labels = strings(point, "LABELS") + strings(point, "LABELS2") + strings(point, "LABELS3")
    xyz = np.asarray(c3d.get_points()[:3], dtype=np.float64)  # (3, M, T)
    if xyz.shape[1]:
        residual = c3d.get_point_residuals()[0]  # (M, T); < 0: not seen
        # So is a sample at exactly (0, 0, 0), the lab origin: exporters that drop the
        # residual write a gap as zeros (ezc3d#128).
        unseen = (residual < 0) | np.all(xyz == 0.0, axis=0)
        xyz = np.where(unseen[None], np.nan, xyz) * metres
    rate = float(point.parameter("RATE").valuesAsDouble()[0]) if point.isParameter("RATE") else (
        float("nan"))  # fmt: skip
    content = C3DContent(tuple(labels[: xyz.shape[1]]), xyz, rate, point_unit=unit,
                         unit_declared=bool(declared_unit))  # fmt: skip
    if not rotations or not params.isGroup("ROTATION"):
        return content
    group = params.group("ROTATION")
    poses = np.array(c3d.get_rotations(), dtype=np.float64)  # (4, 4, S, T)
    poses[:3, 3] *= metres
    return C3DContent(content.point_labels, content.points_m, content.point_rate_hz,
                      tuple(strings(group, "LABELS")[: poses.shape[2]]), poses,
                      float(group.parameter("RATE").valuesAsDouble()[0]), unit,
                      bool(declared_unit))  # fmt: skip


MIPS_PROCESSOR = 86  # C3D's processor byte (83 + type): 84 Intel, 85 DEC, 86 MIPS (big-endian)


def declared_frames(path: Path) -> int | None:
    """The frame count a C3D file's header declares (its first and last frame), read raw.

    ezc3d reads a file cut short without a word and reports the frames it found; the header's
    own count tells. None where it cannot: the header's 16-bit last frame saturated (65535,
    the count is then in POINT:FRAMES, which ezc3d rewrites) or the file is too short to say.
    """
    with path.open("rb") as f:
        header = f.read(512)
        if len(header) < 12 or header[1] != 0x50:
            return None
        f.seek(512 * (header[0] - 1) + 3)
        processor = f.read(1)
    order = ">" if processor and processor[0] == MIPS_PROCESSOR else "<"
    first, last = struct.unpack(order + "HH", header[6:10])
    if last == 0xFFFF or last < first:
        return None
    return int(last - first + 1)
