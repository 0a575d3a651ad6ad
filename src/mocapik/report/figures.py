"""The report's figures, each a function of arrays and tables returning PNG bytes.

matplotlib's Agg backend only (no screen needed); every figure is closed after saving.
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from mocapik.evaluate import normalise_time
from mocapik.joints import JOINT_IDS, JOINT_NAMES, LANDMARKS, VISUAL
from mocapik.linkage import Linkage, forward_kinematics
from mocapik.weights import SpeedModel, design, peak_speeds

FloatArray = NDArray[np.float64]
# Okabe & Ito's colour-blind-safe palette.
MODEL_COLOURS = {"measured": "black", "manual": "#0072B2", "visual": "#009E73",
                 "coordinated": "#D55E00", "noncoordinated": "#0072B2"}  # fmt: skip
EYE = LANDMARKS.index("EYE")
GAZE_LINE_M = 0.25  # the head's line of sight is drawn this long from the eye
CHAINS = (("HPT", "T1", "SC", "GH", "EJC", "WJC", "FT"), ("T1", "HNJ", "EYE"), ("HNJ", "TRL"))


def png(fig: Figure, *, laid_out: bool = False) -> bytes:
    """The figure as PNG bytes (and closed).

    ``laid_out``: the figure has its layout already (``subplots_adjust``), so it is saved as it is
    rather than cropped to its contents, which costs a second full draw (measured: 40 % of the
    time of a 14-panel figure).
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches=None if laid_out else "tight",
                metadata={"Software": None})  # fmt: skip
    plt.close(fig)
    return buf.getvalue()


def stick_figures(linkage: Linkage, postures: dict[str, FloatArray], target_m: FloatArray,
                  title: str) -> bytes:  # fmt: skip
    """Sagittal (x-z) and top (x-y) views of postures (model -> (k, 14)) at k instants."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6))
    for ax, (a, b), label in ((axes[0], (0, 2), "sagittal (x forward, z up)"),
                              (axes[1], (0, 1), "top (x forward, y left)")):  # fmt: skip
        for model, q in postures.items():
            _draw_postures(ax, linkage, q, a, b, MODEL_COLOURS[model], model, gaze=False)
        ax.plot(target_m[a], target_m[b], marker="*", color="goldenrod", ms=14, ls="none",
                label="target")  # fmt: skip
        ax.set_aspect("equal")
        ax.set_title(label)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]" if b == 2 else "y [m]")
        ax.grid(alpha=0.3)
    axes[1].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    return png(fig)


def figure3(linkage: Linkage, measured: FloatArray, models: dict[str, FloatArray],
            target_m: FloatArray, title: str) -> bytes:  # fmt: skip
    """The paper's Figure 3: one column per model (A manual, B visual, C coordinated).

    Each shows the measured postures (black) and the model's (its colour) at the same
    instants, faint to strong over the movement, with the line of sight from the eye; top
    row side view (x forward, z up), bottom row from above (x forward, y left).
    ``measured`` and each model's postures: (k, 14) [rad].
    """
    names = [m for m in ("manual", "visual", "coordinated") if m in models]
    fig, axes = plt.subplots(2, len(names), figsize=(4.2 * len(names), 7.4), squeeze=False)
    for c, model in enumerate(names):
        for r, (a, b) in enumerate(((0, 2), (0, 1))):
            ax = axes[r, c]
            for which, q in (("measured", measured), (model, models[model])):
                _draw_postures(ax, linkage, q, a, b, MODEL_COLOURS[which], which)
            ax.plot(target_m[a], target_m[b], marker="*", color="#E69F00", ms=13, ls="none",
                    label="target")  # fmt: skip
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.3)
            ax.set_xlabel("x [m]", fontsize=8)
            ax.set_ylabel("z [m]" if b == 2 else "y [m]", fontsize=8)
            ax.tick_params(labelsize=7)
        axes[0, c].set_title(f"{'ABC'[c]}  {model}", fontsize=10, loc="left")
        axes[1, c].legend(fontsize=7, loc="lower left")
    fig.suptitle(title, fontsize=10, y=0.99)
    fig.subplots_adjust(left=0.07, right=0.99, bottom=0.07, top=0.92, wspace=0.3, hspace=0.22)
    return png(fig, laid_out=True)


def _draw_postures(ax: Axes, linkage: Linkage, q: FloatArray, a: int, b: int, colour: str,
                   label: str, *, gaze: bool = True) -> None:  # fmt: skip
    """Postures (k, 14) [rad] as stick figures on axes ``a`` and ``b`` of ``L``.

    Faint to strong over the postures; with ``gaze``, each one's line of sight from the eye.
    """
    pos, rot = forward_kinematics(linkage, q)
    k = len(q)
    for i in range(k):
        alpha = 0.25 + 0.75 * (i + 1) / k
        for chain in CHAINS:
            idx = [LANDMARKS.index(n) for n in chain]
            ax.plot(pos[i, idx, a], pos[i, idx, b], color=colour, alpha=alpha, lw=1.4,
                    label=label if (i == k - 1 and chain is CHAINS[0]) else None)  # fmt: skip
        if not gaze:
            continue
        sight = pos[i, EYE] + GAZE_LINE_M * rot[i, EYE][:, 2]  # the eye looks along its +z
        ax.plot([pos[i, EYE, a], sight[a]], [pos[i, EYE, b], sight[b]], color=colour,
                alpha=alpha, lw=0.9, ls=":", label="line of sight" if (i == k - 1 and
                                                                     label == "measured")
                else None)  # fmt: skip


def torso_series(measured_q: FloatArray, model_q: dict[str, FloatArray], title: str) -> bytes:
    """q1-q3 over normalised movement time [deg], measured and per model."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), sharex=True)
    u = np.linspace(0, 100, 101)
    series = {"measured": measured_q, **model_q}
    for j, ax in enumerate(axes):
        for model, q in series.items():
            ax.plot(
                u,
                np.rad2deg(normalise_time(q)[:, j]),
                color=MODEL_COLOURS[model],
                lw=2.2 if model == "measured" else 1.4,
                ls="-" if model in ("measured", "coordinated") else "--",
                label=model,
            )
        ax.set_title(f"{JOINT_IDS[j]} {JOINT_NAMES[j]}")
        ax.set_xlabel("movement [%]")
        ax.set_ylabel("angle [deg]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    # Room above the panel titles for the figure's own: without it the two overlapped.
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.16, top=0.8, wspace=0.25)
    fig.suptitle(title, y=0.97)
    return png(fig, laid_out=True)


def interaction_plots(subject: pd.Series, ylabel: str) -> bytes:
    """Mean error by eccentricity, per height and model, with s.e. over subjects as bars.

    ``subject``: :func:`mocapik.report.jobs.subject_cell_means` of the error drawn.
    """
    by_cell = subject.groupby(level=[0, 1, 2, 3, 4])
    mean = by_cell.mean()
    se = by_cell.std(ddof=1) / np.sqrt(by_cell.count())
    distances = sorted(subject.index.get_level_values("target_distance_cm").unique())
    markers = dict(zip(distances, ("o", "s", "^", "D", "v"), strict=False))
    fig, axes = plt.subplots(2, 7, figsize=(16, 5.5), sharex=True)
    for j, ax in enumerate(axes.reshape(-1)):
        joint = JOINT_IDS[j]
        for model in ("noncoordinated", "coordinated"):
            for height, ls in (("eye", "-"), ("low", ":")):
                for distance in distances:
                    try:
                        s = mean.loc[(joint, model, height, distance)]
                        bar = se.loc[(joint, model, height, distance)].reindex(s.index)
                    except KeyError:
                        continue
                    ax.errorbar(s.index, s.to_numpy(), yerr=bar.to_numpy(),
                                color=MODEL_COLOURS[model], ls=ls,
                                marker=markers.get(distance, "."), ms=3.5,
                                mfc="white" if distance != distances[0] else None, capsize=2,
                                elinewidth=0.8,
                                label=f"{model}, {height}, {distance:g} cm")  # fmt: skip
        ax.set_title(f"{joint} {JOINT_NAMES[j]}", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel(ylabel, fontsize=8)
    axes[1, 0].set_ylabel(ylabel, fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("azimuth [deg]", fontsize=8)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8)  # 8 lines at most
    # A fixed layout, not tight_layout: that measures every label by drawing (half this
    # figure's time). The titles and axis labels are fixed text and the tick labels short
    # numbers, which these margins leave room for.
    fig.subplots_adjust(left=0.04, right=0.99, bottom=0.17, top=0.95, wspace=0.3, hspace=0.25)
    return png(fig, laid_out=True)


def paired_differences(table: pd.DataFrame, ylabel: str) -> bytes:
    """Each subject's coordinated - non-coordinated difference per joint (dots), the mean."""
    joints = list(JOINT_IDS)
    fig, ax = plt.subplots(figsize=(12, 3.8))
    x = {j: k for k, j in enumerate(joints)}
    for k, (_, mine) in enumerate(table.groupby("subject_id", sort=True)):
        offset = (k - 0.5 * (table["subject_id"].nunique() - 1)) * 0.04
        ax.plot([x[j] + offset for j in mine["joint"]], mine["difference_deg"], ".", ms=5,
                color="0.45", label="one subject" if k == 0 else None)  # fmt: skip
    mean = table.groupby("joint")["difference_deg"].mean().reindex(joints)
    ax.plot(range(len(joints)), mean.to_numpy(), "_", ms=18, mew=2.5, color="black",
            label="mean over subjects")  # fmt: skip
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xticks(range(len(joints)), [f"{j}\n{n}" for j, n in zip(joints, JOINT_NAMES,
                                                                   strict=True)], fontsize=7)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3, axis="y")
    fig.subplots_adjust(left=0.07, right=0.99, bottom=0.22, top=0.95)
    return png(fig, laid_out=True)


def weight_regression(measured_speeds: FloatArray, table: pd.DataFrame, model: SpeedModel,
                      joints: tuple[int, ...] = VISUAL) -> bytes:  # fmt: skip
    """Peak speed vs azimuth per joint (the visual ones by default).

    Trials are dots, the fitted regression lines.
    """
    rows = -(-len(joints) // 4)
    fig, axes = plt.subplots(rows, 4, figsize=(14, 2.75 * rows), sharex=True, squeeze=False)
    for ax in axes.reshape(-1)[len(joints):]:
        ax.set_visible(False)
    az_line = np.linspace(0, 90, 31)
    for ax, j in zip(axes.reshape(-1), joints, strict=False):
        for height, colour in (("eye", "tab:purple"), ("low", "tab:orange")):
            for far, ls in ((0.0, "-"), (1.0, "--")):
                mine = (table["target_height"] == height).to_numpy() & (
                    (table["target_distance_cm"].to_numpy() > 77.5) == bool(far)
                )
                ax.plot(
                    table["target_azimuth_deg"].to_numpy()[mine],
                    np.rad2deg(measured_speeds[mine, j]),
                    ".",
                    color=colour,
                    alpha=0.25,
                    ms=3,
                )
                x = design(az_line, np.full_like(az_line, height == "low", dtype=float),
                           np.full_like(az_line, far))  # fmt: skip
                ax.plot(az_line, np.rad2deg(model.predicted_speed(x)[:, j]), ls, color=colour,
                        label=f"{height}, {'95' if far else '60'} cm")  # fmt: skip
        ax.set_title(f"{JOINT_IDS[j]} {JOINT_NAMES[j]} (R² {model.r2[j]:.2f})", fontsize=9)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    for ax in axes.reshape(-1)[len(joints) - 4:len(joints)]:
        ax.set_xlabel("azimuth [deg]")
        ax.xaxis.set_tick_params(labelbottom=True)
    for r in range(rows):
        axes[r, 0].set_ylabel("peak speed [deg/s]")
    axes[0, 0].legend(fontsize=7)
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.1, top=0.95, wspace=0.25, hspace=0.25)
    return png(fig, laid_out=True)  # a fixed layout, as interaction_plots


def residual_histogram(residual_rms_mm: FloatArray) -> bytes:
    """Distribution of the per-sample IK residual [mm]."""
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.hist(residual_rms_mm, bins=60, color="tab:gray")
    ax.set_xlabel("RMS landmark residual per sample [mm]")
    ax.set_ylabel("samples")
    ax.grid(alpha=0.3)
    return png(fig)


__all__ = ["interaction_plots", "peak_speeds", "residual_histogram", "stick_figures",
           "torso_series", "weight_regression"]  # fmt: skip
