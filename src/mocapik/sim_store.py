"""Simulated angles kept on disk in runs of trials, so a run's memory does not grow with the study.

The simulate stage writes each run of :data:`CHUNK_TRIALS` trials' angles to a ``.npy`` file
in its cache folder and keeps in memory only what is per trial (lengths, flags, errors). The
later stages read one run at a time (:meth:`StoredSimulation.part`); every figure and table
is per trial, so they come out the same as from the whole array at once.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mocapik.simulation import SimulatedTrials, movement_rows

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Trials per file: 400 trials' angles under three models are some 20 MB.
CHUNK_TRIALS = 400

def chunk_bounds(n_trials: int, size: int = CHUNK_TRIALS) -> IntArray:
    """(c + 1,) the first trial of each run of ``size`` trials, then ``n_trials``."""
    return np.unique(np.r_[np.arange(0, n_trials, size), n_trials]).astype(np.int64)


@dataclass(frozen=True, eq=False)
class StoredSimulation:
    """:class:`~mocapik.simulation.SimulatedTrials` with the angles in files, a run at a time.

    Attributes:
        models, n_samples, flags, max_error_m, max_error_image: as SimulatedTrials's, every trial.
        bounds: (c + 1,) the first trial of each file, then the number of trials.
        folder: where the files are (``q_00000.npy`` ...: (models, trials, T, 14) [rad]).
    """

    models: tuple[str, ...]
    n_samples: IntArray
    flags: IntArray
    max_error_m: FloatArray
    max_error_image: FloatArray
    bounds: IntArray
    folder: Path

    def chunks(self) -> list[tuple[int, int]]:
        """Each file's trials, ``[start, stop)``, in order."""
        return [(int(a), int(b)) for a, b in itertools.pairwise(self.bounds)]

    def part(self, start: int, stop: int) -> SimulatedTrials:
        """Trials ``[start, stop)`` in memory (padded with each trial's last posture)."""
        q = np.stack([self._angles(m, start, stop) for m in range(len(self.models))])
        return SimulatedTrials(self.models, q, self.n_samples[start:stop],
                               self.flags[:, start:stop], self.max_error_m[:, start:stop],
                               self.max_error_image[:, start:stop])  # fmt: skip

    def _angles(self, model: int, start: int, stop: int) -> FloatArray:
        """(stop - start, T, 14) trials ``[start, stop)`` under ``models[model]`` [rad].

        Only those trials and that model are read (the files are mapped, not loaded).
        """
        runs = [(c, max(start, a), min(stop, b)) for c, (a, b) in enumerate(self.chunks())
                if b > start and a < stop]  # fmt: skip
        maps = [np.load(_file(self.folder, c), mmap_mode="r") for c, _, _ in runs]
        t_max = max((int(q.shape[2]) for q in maps), default=1)
        out = np.empty((max(stop - start, 0), t_max, 14))
        for (c, a, b), q in zip(runs, maps, strict=True):
            first = int(self.bounds[c])
            out[a - start : b - start] = _padded(q[model, a - first : b - first], t_max)
        return out

    def movement_rows(self, model: int, start: int, stop: int) -> FloatArray:
        """(samples, 14) trials ``[start, stop)``'s movements under ``models[model]``, end to end.

        Taken from each file's mapped angles as they are: no padded copy of the trials.
        """
        n = self.n_samples
        out = np.empty((int(n[start:stop].sum()), 14))
        at = 0
        for c, (a, b) in enumerate(self.chunks()):
            lo, hi = max(start, a), min(stop, b)
            if hi <= lo:
                continue
            q = np.load(_file(self.folder, c), mmap_mode="r")[model, lo - a : hi - a]
            rows = movement_rows(q, n[lo:hi])
            out[at : at + len(rows)] = rows
            at += len(rows)
        return out

    def path(self, model: str, i: int) -> FloatArray:
        """(n_samples[i], 14) trial ``i``'s angles under ``model`` [rad]."""
        return self.part(i, i + 1).path(model, 0)

    def with_folder(self, folder: Path) -> StoredSimulation:
        """The same files found in ``folder`` (the cache may have moved with its output)."""
        return replace(self, folder=Path(folder))


def _file(folder: Path, chunk: int) -> Path:
    return folder / f"q_{chunk:05d}.npy"


def _padded(q: FloatArray, t_max: int) -> FloatArray:
    """(n, T, 14) angles padded along T to ``t_max`` with the last posture."""
    if q.shape[1] == t_max:
        return q
    return np.concatenate([q, np.repeat(q[:, -1:], t_max - q.shape[1], axis=1)], axis=1)


Simulation = SimulatedTrials | StoredSimulation  # what the later stages read


def store_simulation(n_trials: int, models: tuple[str, ...],
                     simulate_part: Callable[[int, int], SimulatedTrials], folder: Path,
                     size: int = CHUNK_TRIALS) -> StoredSimulation:  # fmt: skip
    """Simulate trials ``[0, n_trials)`` a run at a time, each run's angles saved in ``folder``.

    ``simulate_part(start, stop)``: those trials simulated (in memory) under ``models``.
    """
    folder.mkdir(parents=True, exist_ok=True)
    bounds = chunk_bounds(n_trials, size)
    parts = []
    for c, (a, b) in enumerate(itertools.pairwise(bounds)):
        sim = simulate_part(int(a), int(b))
        np.save(_file(folder, c), sim.q_rad)
        parts.append(replace(sim, q_rad=np.empty((len(sim.models), 0, 0, 14))))

    def joined(name: str, axis: int) -> np.ndarray:
        empty = np.empty(0) if axis == 0 else np.empty((len(models), 0))
        return np.concatenate([getattr(p, name) for p in parts], axis=axis) if parts else empty

    return StoredSimulation(models, joined("n_samples", 0).astype(np.int64),
                            joined("flags", 1).astype(np.int64), joined("max_error_m", 1),
                            joined("max_error_image", 1), bounds, folder)  # fmt: skip


def parts(sim: Simulation) -> Iterator[tuple[int, int, SimulatedTrials]]:
    """Each run of trials, ``(start, stop, its simulation in memory)``, in order."""
    for a, b in sim.chunks():
        yield a, b, sim.part(a, b)
