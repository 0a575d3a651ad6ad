"""The report's figures as jobs, and a pool that draws them while the pipeline goes on.

Each figure is a :class:`FigureJob`: a drawing function of :mod:`mocapik.report.figures`, named
(so that neither this module nor a process that hands jobs out imports matplotlib), with its
arguments. The job lists come from the stage results each figure needs, so a run with a core
to spare (``--workers`` > 1) hands them to a :class:`FigurePool` as soon as those stages are done:
the figures are drawn beside the stages that follow, which mostly use one core, and the report
stage only collects them. The images are the same bytes wherever they are drawn.
"""

from __future__ import annotations

import multiprocessing
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from multiprocessing.pool import AsyncResult
from typing import Any

import numpy as np
import pandas as pd

from mocapik.measured import MeasuredTrials
from mocapik.parallel import freeze_long_lived
from mocapik.weights import SpeedModel, peak_speeds


@dataclass(frozen=True)
class FigureJob:
    """One figure: ``figures.<draw>(*args)`` gives its PNG bytes.

    Attributes:
        key: names the figure within one report.
        draw: a function of :mod:`mocapik.report.figures`.
        args: its arguments (pickled when drawn in a pool).
        alt: the image's alternative text.
        cost: relative drawing time; the largest are handed out first.
    """

    key: str
    draw: str
    args: tuple[Any, ...]
    alt: str
    cost: float = 1.0


def draw(job: FigureJob) -> bytes:
    """The figure's PNG bytes (imports matplotlib on first use)."""
    return _draw(job.draw, job.args)


def _draw(name: str, args: tuple[Any, ...]) -> bytes:  # what a pool worker is sent
    from mocapik.report import figures

    data: bytes = getattr(figures, name)(*args)
    return data


def residual_jobs(measured: MeasuredTrials) -> list[FigureJob]:
    """Needs the reconstruct stage."""
    return [FigureJob("residuals", "residual_histogram", (measured.residual_rms_mm,),
                      "reconstruction residuals")]  # fmt: skip


def weight_jobs(measured: MeasuredTrials, model: SpeedModel) -> list[FigureJob]:
    """Needs the reconstruct and weights stages."""
    return [FigureJob("weights", "weight_regression", (peak_speeds(measured), measured.table,
                                                        model),
                      "visual weight regression", cost=2.0)]  # fmt: skip


def chosen_trials(table: pd.DataFrame) -> list[int]:
    """An eccentric low far reach and a straight-ahead eye-level one (first subject)."""
    first = table["subject_id"].min()
    mine = table[table["subject_id"] == first]
    picks = []
    ecc = mine[(mine["target_height"] == "low")].sort_values(
        ["target_azimuth_deg", "target_distance_cm"], ascending=False
    )
    if len(ecc):
        picks.append(int(ecc.index[0]))
    ahead = mine[mine["target_height"] == "eye"].sort_values(["target_azimuth_deg",
                                                              "target_distance_cm"])  # fmt: skip
    if len(ahead):
        picks.append(int(ahead.index[0]))
    return picks


def trial_title(table: pd.DataFrame, i: int) -> str:
    """``S01 T043: 90 deg, low, 95 cm``."""
    row = table.iloc[i]
    return (f"{row['subject_id']} {row['trial_id']}: {row['target_azimuth_deg']:.0f} deg, "
            f"{row['target_height']}, {row['target_distance_cm']:.0f} cm")  # fmt: skip


def posture_jobs(measured: MeasuredTrials, simulated_q: dict[str, np.ndarray],
                 n_samples: np.ndarray) -> list[FigureJob]:  # fmt: skip
    """Needs the reconstruct and simulate stages.

    Stick figures, then torso angles, of each of :func:`chosen_trials`.
    """
    jobs = []
    for i in chosen_trials(measured.table):
        row = measured.table.iloc[i]
        k = int(n_samples[i])
        inst = np.linspace(0, k - 1, 4).round().astype(int)
        meas = measured.q_rad[measured.movement(i)]
        postures = {"measured": meas[inst]}
        for model, qs in simulated_q.items():
            postures[model] = qs[i, inst]
        title = trial_title(measured.table, i)
        target = row[["target_x_m", "target_y_m", "target_z_m"]].to_numpy(np.float64)
        jobs.append(FigureJob(f"stick{i}", "stick_figures",
                              (measured.linkages[row["subject_id"]], postures, target,
                               title + " (0, 33, 67, 100 % of the movement)"),
                              "stick figures " + title))  # fmt: skip
        series = {mod: qs[i, :k] for mod, qs in simulated_q.items()}
        jobs.append(FigureJob(f"torso{i}", "torso_series", (meas, series, title),
                              "torso angles " + title))  # fmt: skip
    return jobs


def interaction_jobs(errors: pd.DataFrame) -> list[FigureJob]:
    """Needs the evaluate stage."""
    return [
        FigureJob("rms", "interaction_plots", (errors, "rms_deg", "RMS error [deg]"),
                  "RMS error interaction plots", cost=4.0),
        FigureJob("end", "interaction_plots", (errors, "end_error_deg", "end error [deg]"),
                  "end error interaction plots", cost=4.0),
    ]  # fmt: skip


class FigurePool:
    """Worker processes drawing figures; results kept by job key until taken.

    Each worker has at most one job in hand; the others wait here, largest first, where this
    process can take them back (:meth:`steal`) and draw them itself. So whichever process is
    free draws the next figure, and none is left waiting on a queue it cannot reach.

    The workers are forked when the pool is made: make it while this process runs no other
    thread (a fork copies locks other threads may hold).
    """

    def __init__(self, workers: int) -> None:
        self.workers = workers
        freeze_long_lived()
        self._pool = multiprocessing.get_context("fork").Pool(workers)
        self._lock = threading.Lock()
        self._waiting: list[FigureJob] = []  # not handed out yet, largest cost first
        self._sent: dict[str, AsyncResult[bytes]] = {}
        self._busy = 0  # jobs in the workers' hands
        self._closed = False

    def has(self, job: FigureJob) -> bool:
        """Whether ``job`` was submitted (and not taken or stolen yet)."""
        with self._lock:
            return job.key in self._sent or any(j.key == job.key for j in self._waiting)

    def submit(self, jobs: Sequence[FigureJob]) -> None:
        """Queue ``jobs`` (those not queued already); idle workers start on the largest."""
        with self._lock:
            known = set(self._sent) | {j.key for j in self._waiting}
            self._waiting.extend(j for j in jobs if j.key not in known)
            self._waiting.sort(key=lambda j: -j.cost)  # stable: equal costs keep their order
            self._dispatch()

    def steal(self) -> FigureJob | None:
        """The largest job no worker has started, now this caller's to draw (None if none)."""
        with self._lock:
            return self._waiting.pop(0) if self._waiting else None

    def take(self, job: FigureJob) -> bytes:
        """The job's image: drawn already, or once a worker has drawn it."""
        with self._lock:
            if job.key not in self._sent:
                waiting = [j for j in self._waiting if j.key == job.key]
                if not waiting:
                    raise KeyError(f"figure {job.key!r} was not submitted to this pool")
                self._waiting.remove(waiting[0])
                self._send(waiting[0])
            result = self._sent.pop(job.key)
        return result.get()

    def close(self) -> None:
        """Stop the workers (whatever they were drawing is dropped)."""
        with self._lock:
            self._closed = True
        self._pool.terminate()
        self._pool.join()

    @staticmethod
    def available() -> bool:
        """Whether this platform can fork (elsewhere the report draws its figures itself)."""
        return "fork" in multiprocessing.get_all_start_methods()

    def _dispatch(self) -> None:  # with the lock held
        while self._waiting and self._busy < self.workers and not self._closed:
            self._send(self._waiting.pop(0))

    def _send(self, job: FigureJob) -> None:  # with the lock held
        self._busy += 1
        self._sent[job.key] = self._pool.apply_async(_draw, (job.draw, job.args),
                                                     callback=self._done,
                                                     error_callback=self._done)  # fmt: skip

    def _done(self, _result: object) -> None:  # in the pool's result thread
        with self._lock:
            self._busy -= 1
            self._dispatch()
