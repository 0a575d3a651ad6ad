"""The report's figures as jobs, to be drawn in this process or in worker processes.

Each figure is a :class:`FigureJob`: a drawing function of :mod:`mocapik.report.figures`, named
(so that a process that hands jobs out need not import matplotlib), with its arguments. The
images are the same bytes wherever they are drawn.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from mocapik.joints import MANUAL
from mocapik.measured_store import Measured
from mocapik.sim_store import Simulation
from mocapik.weights import SpeedModel, peak_speeds


@dataclass(frozen=True)
class FigureJob:
    """One figure: ``figures.<draw>(*args)`` gives its PNG bytes.

    Attributes:
        key: names the figure within one report.
        draw: a function of :mod:`mocapik.report.figures`.
        args: its arguments (pickled when drawn in a pool).
        alt: the image's alternative text.
    """

    key: str
    draw: str
    args: tuple[Any, ...]
    alt: str


def draw(job: FigureJob) -> bytes:
    """The figure's PNG bytes (imports matplotlib on first use)."""
    return _draw(job.draw, job.args)


def _draw(name: str, args: tuple[Any, ...]) -> bytes:  # what a pool worker is sent
    from mocapik.report import figures

    data: bytes = getattr(figures, name)(*args)
    return data


def residual_jobs(measured: Measured) -> list[FigureJob]:
    """Needs the reconstruct stage."""
    return [FigureJob("residuals", "residual_histogram", (measured.residual_rms_mm,),
                      "reconstruction residuals")]  # fmt: skip


def weight_jobs(measured: Measured, model: SpeedModel) -> list[FigureJob]:
    """Needs the reconstruct and weights stages."""
    speeds = peak_speeds(measured)
    return [FigureJob("weights", "weight_regression", (speeds, measured.table, model),
                      "visual weight regression"),
            FigureJob("manual_weights", "weight_regression",
                      (speeds, measured.table, model, tuple(MANUAL)),
                      "manual weight regression")]  # fmt: skip


def chosen_trials(table: pd.DataFrame) -> list[int]:
    """The paper's example first, then an eccentric, low, far reach (first subject).

    The paper's Figure 3 shows a mid-sagittal, eye-level, near reach.
    """
    first = table["subject_id"].min()
    mine = table[table["subject_id"] == first]
    picks = []
    ahead = mine.assign(off=(mine["target_height"] != "eye").astype(int)).sort_values(
        ["off", "target_azimuth_deg", "target_distance_cm"], kind="stable")  # fmt: skip
    if len(ahead):
        picks.append(int(ahead.index[0]))
    ecc = mine.assign(off=(mine["target_height"] != "low").astype(int)).sort_values(
        ["off", "target_azimuth_deg", "target_distance_cm"], ascending=[True, False, False],
        kind="stable")  # fmt: skip
    if len(ecc) and int(ecc.index[0]) not in picks:
        picks.append(int(ecc.index[0]))
    return picks


def trial_title(table: pd.DataFrame, i: int) -> str:
    """``S01 T043: 90 deg, low, 95 cm``."""
    row = table.iloc[i]
    return (f"{row['subject_id']} {row['trial_id']}: {row['target_azimuth_deg']:.0f} deg, "
            f"{row['target_height']}, {row['target_distance_cm']:.0f} cm")  # fmt: skip


def posture_jobs(measured: Measured, simulated: Simulation) -> list[FigureJob]:
    """Needs the reconstruct and simulate stages.

    Stick figures, then torso angles, of each of :func:`chosen_trials`.
    """
    jobs = []
    for i in chosen_trials(measured.table):
        row = measured.table.iloc[i]
        k = int(simulated.n_samples[i])
        inst = np.linspace(0, k - 1, 4).round().astype(int)
        one = measured.part(i, i + 1)
        meas = one.q_rad[one.movement(0)]
        series = {model: simulated.path(model, i) for model in simulated.models}
        postures = {"measured": meas[inst], **{m: q[inst] for m, q in series.items()}}
        title = trial_title(measured.table, i)
        target = row[["target_x_m", "target_y_m", "target_z_m"]].to_numpy(np.float64)
        models = {m: q for m, q in postures.items() if m != "measured"}
        jobs.append(FigureJob(f"stick{i}", "figure3",
                              (measured.linkages[row["subject_id"]], postures["measured"],
                               models, target,
                               title + " (0, 33, 67, 100 % of the movement)"),
                              "Figure 3: each model and the measurement, " + title))  # fmt: skip
        jobs.append(FigureJob(f"torso{i}", "torso_series", (meas, series, title),
                              "torso angles " + title))  # fmt: skip
    return jobs


def subject_cell_means(errors: pd.DataFrame, column: str) -> pd.Series:
    """Each subject's mean ``column`` per joint, model (the two compared) and target cell.

    What :func:`mocapik.report.figures.interaction_plots` draws from: a few thousand values,
    where ``errors`` has a row per trial, model and joint (a figure worker is not sent that).
    """
    sel = errors[errors["model"].isin(("noncoordinated", "coordinated"))]
    return sel.groupby(["joint", "model", "target_height", "target_distance_cm",
                        "target_azimuth_deg", "subject_id"])[column].mean()  # fmt: skip


def interaction_jobs(errors: pd.DataFrame) -> list[FigureJob]:
    """Needs the evaluate stage."""
    return [
        FigureJob("rms", "interaction_plots",
                  (subject_cell_means(errors, "rms_deg"), "RMS error [deg]"),
                  "RMS error interaction plots"),
        FigureJob("end", "interaction_plots",
                  (subject_cell_means(errors, "end_error_deg"), "end error [deg]"),
                  "end error interaction plots"),
    ]  # fmt: skip


def difference_jobs(differences: pd.DataFrame) -> list[FigureJob]:
    """Needs the statistics stage: the per-subject paired differences of both measures."""
    return [
        FigureJob(f"diff_{measure}", "paired_differences",
                  (differences[differences["measure"] == measure], label),
                  f"per-subject differences, {label}")
        for measure, label in (("rms", "RMS error difference [deg]"),
                               ("end_error", "end error difference [deg]"))
        if (differences["measure"] == measure).any()
    ]  # fmt: skip
