"""Measured trials kept on disk a subject per file, so a run's memory does not grow with the study.

Each subject's task writes its reconstructed trials' per-sample arrays to a ``.npz`` in the
reconstruct stage's cache folder (:func:`mocapik.measured.save_measured`); the run keeps in
memory the trial table, the linkages, where each trial's samples are, and each sample's
residual (the report's histogram). The later stages read runs of trials as they need them
(:meth:`StoredMeasured.part`); every figure and table is per trial, so they come out the same
as from the whole arrays at once.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.linkage import Linkage
from mocapik.measured import (
    SAMPLE_ARRAYS,
    MeasuredFile,
    MeasuredTrials,
    TrialSamples,
    concat_measured,
)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class StoredMeasured(TrialSamples):
    """:class:`~mocapik.measured.MeasuredTrials` with the per-sample arrays in files.

    Attributes:
        table: one row per trial (as MeasuredTrials's).
        trial_start: (n + 1,) first sample of each trial, as if the trials were concatenated.
        file_of: (n,) the file (index into ``files``) holding each trial.
        row_in_file: (n,) the trial's first sample in its file.
        files: the files' names in ``folder``.
        linkages, sampling_hz: as MeasuredTrials's.
        residual_rms_mm: (N,) each sample's RMS landmark residual [mm], in memory.
        folder: where the files are.
    """

    table: pd.DataFrame
    trial_start: IntArray
    file_of: IntArray
    row_in_file: IntArray
    files: tuple[str, ...]
    linkages: dict[str, Linkage]
    sampling_hz: float
    residual_rms_mm: FloatArray
    folder: Path

    def part(self, start: int, stop: int) -> MeasuredTrials:
        """Trials ``[start, stop)`` in memory, read from their files."""
        pieces: dict[str, list[np.ndarray]] = {name: [] for name in SAMPLE_ARRAYS}
        for f, a, b in self._runs(start, stop):
            arrays, rows = _read(self.folder / self.files[f]), self._rows_in_file(a, b)
            for name in SAMPLE_ARRAYS:
                value = arrays[name]
                if value is not None:
                    pieces[name].append(value[rows])
        n = stop - start

        def joined(name: str, width: tuple[int, ...]) -> np.ndarray:
            got = pieces[name]
            return np.concatenate(got) if got else np.empty((0, *width))

        landmarks = pieces["residual_landmark_mm"]
        return MeasuredTrials(
            table=self.table.iloc[start:stop].reset_index(drop=True),
            time_s=joined("time_s", ()), q_rad=joined("q_rad", (14,)),
            fingertip_m=joined("fingertip_m", (3,)), residual_rms_mm=joined("residual_rms_mm", ()),
            residual_max_mm=joined("residual_max_mm", ()),
            trial_start=self.trial_start[start : start + n + 1] - self.trial_start[start],
            linkages=self.linkages, sampling_hz=self.sampling_hz,
            residual_landmark_mm=np.concatenate(landmarks) if len(landmarks) == len(
                pieces["q_rad"]) and landmarks else None,
        )  # fmt: skip

    def _runs(self, start: int, stop: int) -> Iterator[tuple[int, int, int]]:
        """``(file, a, b)``: trials ``[a, b)`` of ``[start, stop)`` next to each other in a file."""
        a = start
        for i in range(start + 1, stop + 1):
            if i == stop or self.file_of[i] != self.file_of[a] or (
                    self.row_in_file[i] != self.row_in_file[i - 1]
                    + self.trial_start[i] - self.trial_start[i - 1]):  # fmt: skip
                yield int(self.file_of[a]), a, i
                a = i

    def _rows_in_file(self, a: int, b: int) -> slice:
        """The samples of trials ``[a, b)`` in their file (one of :meth:`_runs`'s)."""
        first = int(self.row_in_file[a])
        return slice(first, first + int(self.trial_start[b] - self.trial_start[a]))

    def chunks(self) -> list[tuple[int, int]]:
        """Runs of trials that share a file, ``[start, stop)``, in order."""
        return [(a, b) for _, a, b in self._runs(0, len(self.table))]

    def times(self, start: int, stop: int) -> FloatArray:
        """(samples,) the sample times [s] of trials ``[start, stop)``, one after another."""
        pieces = [_array(_read(self.folder / self.files[f], ("time_s",)), "time_s")[
            self._rows_in_file(a, b)] for f, a, b in self._runs(start, stop)]  # fmt: skip
        return np.concatenate(pieces) if pieces else np.empty(0)

    def angles(self, i: int) -> tuple[FloatArray, FloatArray]:
        """Trial ``i``'s (k,) sample times [s] and (k, 14) angles [rad]."""
        arrays = _read(self.folder / self.files[int(self.file_of[i])], ("time_s", "q_rad"))
        rows = self._rows_in_file(i, i + 1)
        return _array(arrays, "time_s")[rows], _array(arrays, "q_rad")[rows]

    @cached_property
    def peak_speed_rad_s(self) -> FloatArray:
        """(n, 14) peak |dq/dt| [rad/s] of every trial and joint (as MeasuredTrials's)."""
        out = np.concatenate([self.part(a, b).peak_speed_rad_s for a, b in self.chunks()]
                             ) if len(self.table) else np.empty((0, 14))  # fmt: skip
        out.flags.writeable = False
        return out

    def select(self, keep: NDArray[np.bool_]) -> StoredMeasured:
        """The trials ``keep`` marks, (n,) booleans, in their order (``self`` if all)."""
        if keep.all():
            return self
        index = np.flatnonzero(keep)
        lengths = np.diff(self.trial_start)
        starts = np.concatenate([[0], np.cumsum(lengths[index])]).astype(np.int64)
        return replace(self, table=self.table.iloc[index].reset_index(drop=True),
                       trial_start=starts, file_of=self.file_of[index],
                       row_in_file=self.row_in_file[index],
                       residual_rms_mm=self.residual_rms_mm[np.repeat(keep, lengths)])  # fmt: skip

    def in_memory(self) -> MeasuredTrials:
        """Every trial in memory at once (for tools that want the whole arrays)."""
        return self.part(0, len(self.table))

    def with_folder(self, folder: Path) -> StoredMeasured:
        """The same files found in ``folder`` (the cache may have moved with its output)."""
        return replace(self, folder=Path(folder))


Measured = MeasuredTrials | StoredMeasured  # what the stages after reconstruct read


def stored_measured(parts: list[MeasuredFile], sampling_hz: float) -> StoredMeasured:
    """The subjects' written trials as one :class:`StoredMeasured` (one folder for all)."""
    if not parts:
        empty = concat_measured([], sampling_hz)
        return StoredMeasured(empty.table, empty.trial_start, np.zeros(0, np.int64),
                              np.zeros(0, np.int64), (), {}, float(sampling_hz),
                              np.zeros(0), Path("."))  # fmt: skip
    file_of = np.concatenate([np.full(len(p.table), f) for f, p in enumerate(parts)])
    row_in_file = np.concatenate([p.trial_start[:-1] for p in parts])
    lengths = np.concatenate([np.diff(p.trial_start) for p in parts])
    residual = []
    for p in parts:
        with np.load(p.path) as arrays:
            residual.append(arrays["residual_rms_mm"])
    linkages: dict[str, Linkage] = {}
    for p in parts:
        linkages.update(p.linkages)
    return StoredMeasured(
        table=pd.concat([p.table for p in parts], ignore_index=True),
        trial_start=np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
        file_of=file_of.astype(np.int64), row_in_file=row_in_file.astype(np.int64),
        files=tuple(p.path.name for p in parts), linkages=linkages,
        sampling_hz=float(sampling_hz), residual_rms_mm=np.concatenate(residual),
        folder=parts[0].path.parent,
    )  # fmt: skip


_READ: OrderedDict[tuple[str, int, int, int], dict[str, np.ndarray | None]] = OrderedDict()
_READ_KEPT = 2  # subjects' files kept read: readers go through the trials in order


def _read(path: Path, names: tuple[str, ...] = SAMPLE_ARRAYS) -> dict[str, np.ndarray | None]:
    """A subject's arrays ``names`` (None: not in the file), read as first asked for.

    The last few files' arrays are kept, keyed by the file's identity (a rerun rewrites them).
    """
    st = os.stat(path)
    key = (str(path), st.st_ino, st.st_size, st.st_mtime_ns)
    held = _READ.get(key)
    if held is None:
        held = _READ[key] = {}
        while len(_READ) > _READ_KEPT:
            _READ.popitem(last=False)
    else:
        _READ.move_to_end(key)
    missing = [name for name in names if name not in held]
    if missing:
        with np.load(path) as arrays:
            for name in missing:
                held[name] = arrays[name] if name in arrays.files else None
    return held


def _array(arrays: dict[str, np.ndarray | None], name: str) -> np.ndarray:
    value = arrays[name]
    if value is None:
        raise KeyError(f"{name} is not in the subject's file")
    return value
