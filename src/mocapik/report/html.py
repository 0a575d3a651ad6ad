"""``OUT/report.html``: one self-contained file (figures embedded as data URIs, no links out)."""

from __future__ import annotations

import base64
import html
import json
import multiprocessing
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
import pandas as pd

from mocapik.measured import MeasuredTrials
from mocapik.report import figures
from mocapik.statistics import ALPHA
from mocapik.weights import SpeedModel

CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:2em auto;max-width:1200px;
color:#222;line-height:1.4;padding:0 1em}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;font-size:.85em;margin:.5em 0}
td,th{border:1px solid #ddd;padding:.25em .5em;text-align:right}
th{background:#f4f4f4}td:first-child,td:nth-child(2){text-align:left}
tr.sig{background:#fff3cd;font-weight:600}
.note{color:#555;font-size:.9em}img{max-width:100%;border:1px solid #eee;margin:.5em 0}
code{background:#f4f4f4;padding:0 .2em}
"""


@dataclass(frozen=True, eq=False)
class ReportInputs:
    """Everything the report shows."""

    dataset_name: str
    n_subjects: int
    n_trials_listed: int
    measured: MeasuredTrials
    quarantine: pd.DataFrame
    errors: pd.DataFrame
    table2: pd.DataFrame
    table3: pd.DataFrame
    anova: pd.DataFrame
    sensitivity: pd.DataFrame
    simulated_q: dict[str, np.ndarray]  # model -> (n, T, 14)
    n_samples: np.ndarray
    flags: dict[str, dict[str, int]]
    speed_model: SpeedModel
    provenance: dict[str, Any]


_JOBS: list[Callable[[], bytes]] = []


def _draw(i: int) -> bytes:
    return _JOBS[i]()


class _Figures:
    """Figures to draw: placeholders while the page is built, then drawn (in forked workers)."""

    def __init__(self) -> None:
        self.jobs: list[tuple[Callable[[], bytes], str]] = []
        self.cost: list[float] = []

    def add(self, job: Callable[[], bytes], alt: str, cost: float = 1.0) -> str:
        """A placeholder for a figure; ``cost``: its relative drawing time (largest go first)."""
        self.jobs.append((job, alt))
        self.cost.append(cost)
        return f"\x00figure{len(self.jobs) - 1}\x00"

    def fill(self, text: str, workers: int) -> str:
        global _JOBS
        _JOBS = [job for job, _ in self.jobs]
        try:
            if workers > 1 and "fork" in multiprocessing.get_all_start_methods():
                # Forked children inherit the jobs (no pickling of the data). Longest first,
                # one at a time, so the workers finish together; results go back in order.
                order = sorted(range(len(_JOBS)), key=lambda k: -self.cost[k])
                with multiprocessing.get_context("fork").Pool(workers) as pool:
                    drawn = pool.map(_draw, order, chunksize=1)
                images = [b""] * len(_JOBS)
                for k, data in zip(order, drawn, strict=True):
                    images[k] = data
            else:
                images = [job() for job in _JOBS]
        finally:
            _JOBS = []
        for k, (data, (_, alt)) in enumerate(zip(images, self.jobs, strict=True)):
            text = text.replace(f"\x00figure{k}\x00", _img(data, alt))
        return text


def _img(data: bytes, alt: str) -> str:
    encoded = base64.b64encode(data).decode()
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{encoded}">'


def _paper_table(table: pd.DataFrame) -> str:
    head = ("<tr><th>joint</th><th>name</th><th>non-coordinated [deg]</th>"
            "<th>coordinated [deg]</th><th>p coordination</th><th>p coord x height</th>"
            "<th>p coord x eccentricity</th><th>p coordination (Holm)</th><th>n</th>"
            "</tr>")  # fmt: skip
    rows = []
    for r in table.itertuples(index=False):
        sig = np.isfinite(r.p_coordination) and r.p_coordination < ALPHA
        rows.append(
            f'<tr class="{"sig" if sig else ""}"><td>{r.joint}</td><td>{r.name}</td>'
            f"<td>{r.noncoordinated_mean_deg:.2f} ± {r.noncoordinated_se_deg:.2f}</td>"
            f"<td>{r.coordinated_mean_deg:.2f} ± {r.coordinated_se_deg:.2f}</td>"
            f"<td>{_p(r.p_coordination)}{' *' if sig else ''}</td>"
            f"<td>{_p(r.p_coordination_x_height)}</td><td>{_p(r.p_coordination_x_eccentricity)}</td>"
            f"<td>{_p(r.p_coordination_holm)}</td><td>{r.n_subjects}</td></tr>"
        )
    return f"<table>{head}{''.join(rows)}</table>"


def _p(p: float) -> str:
    if not np.isfinite(p):
        return "n/a"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def _choose_trials(table: pd.DataFrame) -> list[int]:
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


def render(inp: ReportInputs, workers: int = 1) -> str:
    """The report as one HTML string (figures drawn in ``workers`` processes)."""
    figs = _Figures()
    m = inp.measured
    parts = [f"<h1>mocapik report: {html.escape(inp.dataset_name)}</h1>"]
    resid = m.residual_rms_mm
    q = inp.quarantine
    parts.append("<h2>Data</h2>")
    parts.append(
        f"<p>{inp.n_subjects} subjects; {inp.n_trials_listed} trials listed; {len(m.table)} "
        f"reconstructed; {q['trial_id'].ne('').sum()} trial entries set aside (table below). "
        f"Reconstruction residual per sample (RMS over landmarks): median {np.median(resid):.2f} "
        f"mm, 95th percentile {np.percentile(resid, 95):.2f} mm, max {resid.max():.2f} mm.</p>"
    )
    parts.append(figs.add(partial(figures.residual_histogram, resid), "reconstruction residuals"))
    parts.append("<h3>Set aside (quarantine.csv)</h3>")
    if len(q):
        parts.append(q.to_html(index=False, escape=True, border=0))
    else:
        parts.append("<p>Nothing was set aside.</p>")
    parts.append("<h3>Simulation flags (trials per model)</h3>")
    flags = pd.DataFrame(inp.flags).T
    parts.append(flags.to_html(escape=True, border=0))
    parts.append('<p class="note">DAMPED: near a singularity, damping applied; SPEED_CLAMPED: '
                 "joint speed limited; ERROR_CLAMPED: feedback error clamped; TASK_ERROR: the task "
                 "missed its path by more than the tolerance; NONFINITE: the integration broke "
                 "down; AT_LIMIT: a joint reached a limit (informative). Trials with TASK_ERROR "
                 "or NONFINITE in any model are left out of the statistics and listed above."
                 "</p>")  # fmt: skip
    parts.append("<h2>Table 2: RMS error of the joint trajectories (mean ± s.e. over subjects)"
                 "</h2>")  # fmt: skip
    parts.append(_paper_table(inp.table2))
    parts.append("<h2>Table 3: signed end-posture error (prediction &minus; measurement)</h2>")
    parts.append(_paper_table(inp.table3))
    parts.append(
        '<p class="note">Repeated-measures ANOVA on subject cell means, within factors '
        "coordination (2) &times; height (2) &times; eccentricity &times; distance (2); "
        "p of effects with more than one degree of freedom are Greenhouse-Geisser corrected "
        "where the correction exists; "
        f"* marks p &lt; {ALPHA}. Non-coordinated: the manual model for q1-q3 and qm4-qm9, the "
        "visual model for qv4-qv8. Every effect with F, df, ε (GG, HF), Mauchly's test and "
        "partial η² is in tables/anova.csv.</p>"
    )
    dropped = inp.anova[inp.anova["subjects_dropped"].fillna("").ne("")]
    if len(dropped):
        parts.append("<h3>Missing cells</h3><p>Subjects dropped from a joint's ANOVA because "
                     "every repetition of a target was set aside:</p>")  # fmt: skip
        parts.append(dropped[["measure", "joint", "n_subjects", "subjects_dropped"]]
                     .drop_duplicates().to_html(index=False, border=0))  # fmt: skip
        parts.append("<p><b>Sensitivity analysis, not the primary result</b> (linear mixed "
                     "model with a random intercept per subject on all subjects' cell means; "
                     "such a model is anti-conservative for this design):</p>")  # fmt: skip
        parts.append(inp.sensitivity.to_html(index=False, border=0))
    parts.append("<h2>Postures: measured and simulated (cf. the paper's Figure 3)</h2>")
    for i in _choose_trials(m.table):
        row = m.table.iloc[i]
        k = int(inp.n_samples[i])
        inst = np.linspace(0, k - 1, 4).round().astype(int)
        meas = m.q_rad[m.movement(i)]
        postures = {"measured": meas[inst]}
        for model, qs in inp.simulated_q.items():
            postures[model] = qs[i, inst]
        title = (f"{row['subject_id']} {row['trial_id']}: {row['target_azimuth_deg']:.0f} deg, "
                 f"{row['target_height']}, {row['target_distance_cm']:.0f} cm")  # fmt: skip
        target = row[["target_x_m", "target_y_m", "target_z_m"]].to_numpy(np.float64)
        parts.append(figs.add(partial(figures.stick_figures, m.linkages[row["subject_id"]],
                                      postures, target,
                                      title + " (0, 33, 67, 100 % of the movement)"),
                              "stick figures " + title))  # fmt: skip
        series = {mod: qs[i, :k] for mod, qs in inp.simulated_q.items()}
        parts.append(figs.add(partial(figures.torso_series, meas, series, title),
                              "torso angles " + title))  # fmt: skip
    parts.append("<h2>Errors by height and eccentricity</h2>")
    parts.append(figs.add(partial(figures.interaction_plots, inp.errors, "rms_deg",
                                  "RMS error [deg]"), "RMS error interaction plots",
                          cost=4.0))  # fmt: skip
    parts.append(figs.add(partial(figures.interaction_plots, inp.errors, "end_error_deg",
                                  "end error [deg]"), "end error interaction plots",
                          cost=4.0))  # fmt: skip
    parts.append("<h2>Visual weights: peak joint speed regressed on target location</h2>")
    parts.append(figs.add(partial(figures.weight_regression, figures.peak_speeds(m), m.table,
                                  inp.speed_model), "visual weight regression",
                          cost=2.0))  # fmt: skip
    parts.append('<p class="note">log(peak speed) ~ azimuth + azimuth² + low + far; W_ii = '
                 "v^-exponent of the predicted speed v; each subject's W comes from the fit "
                 "without that subject (tables/visual_weights.csv).</p>")  # fmt: skip
    parts.append("<h2>Provenance</h2>")
    parts.append(f"<pre>{html.escape(json.dumps(inp.provenance, indent=2, sort_keys=True))}</pre>")
    body = figs.fill("\n".join(parts), workers)
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>mocapik: '
            f"{html.escape(inp.dataset_name)}</title><style>{CSS}</style></head><body>\n{body}\n"
            "</body></html>\n")  # fmt: skip
