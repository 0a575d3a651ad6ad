"""``OUT/report.html``: one self-contained file (figures embedded as data URIs, no links out)."""

from __future__ import annotations

import base64
import html
import json
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from mocapik.measured_store import Measured
from mocapik.report import jobs
from mocapik.report.jobs import FigureJob, draw
from mocapik.report.verdict_section import verdict_section
from mocapik.sim_store import Simulation
from mocapik.stats.tables import ALPHA
from mocapik.truth import DataSource
from mocapik.weights import SpeedModel

CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:2em auto;max-width:1200px;
color:#222;line-height:1.4;padding:0 1em}
h1{font-size:1.6em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;font-size:.85em;margin:.5em 0}
td,th{border:1px solid #ddd;padding:.25em .5em;text-align:right}
th{background:#f4f4f4}td:first-child,td:nth-child(2){text-align:left}
.banner{background:#eef4fb;border-left:4px solid #3b73b9;padding:.6em .9em}
tr.sig{background:#fff3cd;font-weight:600}tr.worse{background:#f8d7da}
.note{color:#555;font-size:.9em}img{max-width:100%;border:1px solid #eee;margin:.5em 0}
code{background:#f4f4f4;padding:0 .2em}
.scroll{overflow-x:auto;max-width:100%}table.paper th{white-space:normal;max-width:9em}
.explorer{display:grid;grid-template-columns:1fr 1fr;gap:.5em}
.explorer label,.explorer select{grid-column:1/-1}.explorer select{max-width:32em}
.explorer .wide{grid-column:1/-1}.warn{color:#8a4b00;font-weight:600}
@media (max-width:1000px){.explorer{grid-template-columns:1fr}}
"""
DrawAll = Callable[[Sequence[FigureJob]], list[bytes]]
# A part of the page: its text, or pieces of text written back to back (the explorer's many
# trials: one string of them would be another copy of most of a large page).
Part = str | list[str]


@dataclass(frozen=True, eq=False)
class ReportInputs:
    """Everything the report shows."""

    dataset_name: str
    n_subjects: int
    n_trials_listed: int
    measured: Measured
    quarantine: pd.DataFrame
    errors: pd.DataFrame
    table2: pd.DataFrame
    table3: pd.DataFrame
    anova: pd.DataFrame
    sensitivity: pd.DataFrame
    simulated: Simulation
    flags: dict[str, dict[str, int]]
    speed_model: SpeedModel
    provenance: dict[str, Any]
    source: DataSource | None = None
    repairs: pd.DataFrame | None = None
    differences: pd.DataFrame | None = None
    calibration: pd.DataFrame | None = None
    design_note: str = ""  # factor levels not every subject has (they dropped subjects)
    verdict: pd.DataFrame | None = None  # tables/verdict.csv


def _calibration_section(cal: pd.DataFrame | None) -> str:
    """Each subject's geometry: static or template, its largest departure, the warnings."""
    head = "<h3>Calibration (calibration.csv)</h3>"
    if cal is None or not len(cal):
        return head + "<p>No calibration table (no subject was used).</p>"
    worst = cal.loc[cal.groupby("subject_id", sort=True)["departure_mm"].idxmax()]
    summary = pd.DataFrame({
        "subject": worst["subject_id"].to_numpy(), "geometry from": worst["source"].to_numpy(),
        "largest departure from the template (mm)": worst["departure_mm"].to_numpy(),
        "at landmark": worst["landmark"].to_numpy(),
        "static trial: median spread (mm)": cal.groupby("subject_id", sort=True)[
            "static_residual_mm"].median().to_numpy(),
    })  # fmt: skip
    n_static = int((summary["geometry from"] == "static").sum())
    text = (f"<p>{n_static} of {len(summary)} subjects calibrated from a static trial (each "
            "segment's vectors, directions and lengths, from the zero posture the subject held); "
            "the others take segment lengths from their reaches and directions from the stature "
            "template, which the reaches cannot correct: a landmark that sits elsewhere then "
            "shows as a constant offset in the joint angles. Departure: how far each landmark "
            "is from where the template puts it relative to the joint centre it hangs from."
            "</p>")  # fmt: skip
    warned = [str(w) for w in cal["warning"] if isinstance(w, str) and w]
    notes = ""
    if warned:
        items = "".join(f"<li>{html.escape(f'{r.subject_id}: {r.warning}')}</li>"
                        for r in cal.itertuples() if isinstance(r.warning, str) and r.warning)
        notes = _folded(f"<ul>{items}</ul>", len(warned), "calibration warning(s)")
        notes = f'<p class="warn">{len(warned)} warning(s):</p>{notes}'
    table = str(summary.to_html(index=False, border=0, float_format="%.1f"))
    return head + text + table + notes


class _Figures:
    """Figures to draw: placeholders while the page is built, then drawn and put in place."""

    def __init__(self) -> None:
        self.jobs: list[FigureJob] = []

    def add(self, jobs: list[FigureJob]) -> str:
        """Placeholders for ``jobs``' figures, in order."""
        self.jobs.extend(jobs)
        return "\n".join(f"\x00figure{job.key}\x00" for job in jobs)

    def fill(self, parts: list[Part], draw_all: DrawAll) -> list[Part]:
        """``parts`` with each placeholder replaced by its figure.

        Part by part, and only those with a placeholder: the explorer's is most of a large page.
        """
        images = draw_all(self.jobs)
        drawn = {f"figure{job.key}": _img(data, job.alt)
                 for job, data in zip(self.jobs, images, strict=True)}  # fmt: skip
        return [re.sub("\x00(figure[^\x00]*)\x00", lambda m: drawn.get(m.group(1), m.group(0)),
                       p) if isinstance(p, str) and "\x00" in p else p
                for p in parts]  # fmt: skip


def draw_here(jobs: Sequence[FigureJob]) -> list[bytes]:
    """Every figure drawn in this process, in order."""
    return [draw(job) for job in jobs]


def _img(data: bytes, alt: str) -> str:
    encoded = base64.b64encode(data).decode()
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{encoded}">'


def _paper_table(table: pd.DataFrame) -> str:
    head = ("<tr><th>joint</th><th>name</th><th>non-coordinated [deg]</th>"
            "<th>coordinated [deg]</th><th>difference [deg] (95 % CI)</th>"
            "<th>p coordination</th><th>p coordination (Holm)</th><th>p coord x height</th>"
            "<th>p coord x eccentricity</th><th>partial &eta;&sup2;</th>"
            "<th>generalized &eta;&sup2;</th><th>n</th></tr>")  # fmt: skip
    rows = []
    for r in table.itertuples(index=False):
        mark = MARKS.get(str(r.significance), ("", ""))
        rows.append(
            f'<tr class="{mark[0]}"><td>{r.joint}</td><td>{r.name}</td>'
            f"<td>{_num(r.noncoordinated_mean_deg)} ± {_num(r.noncoordinated_se_deg)}</td>"
            f"<td>{_num(r.coordinated_mean_deg)} ± {_num(r.coordinated_se_deg)}</td>"
            f"<td>{_num(r.difference_mean_deg, '+.2f')} ({_num(r.difference_ci_low_deg, '+.2f')}, "
            f"{_num(r.difference_ci_high_deg, '+.2f')})</td>"
            f"<td>{_p(r.p_coordination)}</td><td>{_p(r.p_coordination_holm)}{mark[1]}</td>"
            f"<td>{_p(r.p_coordination_x_height)}</td><td>{_p(r.p_coordination_x_eccentricity)}</td>"
            f"<td>{_num(r.partial_eta_sq_coordination)}</td>"
            f"<td>{_num(r.generalized_eta_sq_coordination)}</td><td>{r.n_subjects}</td></tr>"
        )
    # A narrow window scrolls the table in its own box rather than the page.
    return f'<div class="scroll"><table class="paper">{head}{"".join(rows)}</table></div>'


MARKS = {"improvement": ("sig", " *"), "worsening": ("worse", " †")}
RULE = ('<p class="note">Shaded, with *: the coordinated model is better (a smaller error) and '
        f"the Holm-corrected p of the coordination effect is below {ALPHA} over the 14 joints "
        "(the paper's rule). Red, with †: the coordinated model is significantly worse by the "
        "same test. Difference: coordinated &minus; non-coordinated, the mean over subjects of "
        "each subject's mean, with its 95 % t confidence interval. n/a: no test (the note in "
        "tables/anova.csv says why).</p>")  # fmt: skip


TRUTHS = {
    "coordinated": "the coordinated model (Eq. 9) itself, so the coordinated model is "
                   "expected to predict them best: a win for it here shows that the pipeline "
                   "recovers its own generator, not how people move",
    "noncoordinated": "the non-coordinated models (the manual and the visual model apart), so "
                      "they are expected to predict them best: the comparison checks that the "
                      "pipeline does not manufacture a win for coordination",
    "joint-space": "neither candidate model: each joint moves along its own minimum-jerk path, "
                   "with its own timing, to an end posture chosen by a rule of its own (equal "
                   "joint weights), so neither model is favoured by construction: whichever "
                   "predicts better here does so because its law resembles that movement, not "
                   "because it generated it",
}


# Joints whose split the data leave to the reconstruction's prior (reconstruct.prior_weight),
# and the two the split leaks into when the head is pitched or tilted.
PRIOR_SET = ("neck_horizontal", "head_axial_rotation")
LEAKAGE = ("head_extension", "head_tilt")


def _banner(source: DataSource | None) -> str:
    """Where the data come from, and what that means for the conclusions."""
    if source is None or not source.synthetic:
        return ('<p class="banner"><b>Recorded data.</b> The tables compare how well each '
                "model predicts these subjects' measured movements; they say nothing of "
                "other tasks or populations.</p>")  # fmt: skip
    g = source.generator
    truth = str(g.get("truth", "?"))
    made_by = TRUTHS.get(truth, f"the truth model {html.escape(truth)!r}")
    noise = ("with tracker noise ({:g} mm, {:g} degrees RMS) and {:g} mm landmark digitising "
             "error").format(1000 * float(g.get("sensors.position_noise_rms_m", 0.0)),
                             float(g.get("sensors.orientation_noise_rms_deg", 0.0)),
                             1000 * float(g.get("sensors.digitising_sd_m", 0.0)))
    if not g.get("noise", True):
        noise = "without noise"
    text = (f"<b>Synthetic data</b> (mocapik synth {html.escape(str(g.get('mocapik_version', '')))}"
            f", seed {html.escape(str(g.get('seed', '?')))}, {noise}, artifacts "
            f"{html.escape(str(g.get('artifacts', '?')))}). The movements were generated by "
            f"{made_by}.")  # fmt: skip
    if len(source.accuracy):
        acc = source.accuracy
        determined = acc[~acc["name"].isin(PRIOR_SET + LEAKAGE)]
        worst = determined.sort_values("rms_deg").iloc[-1]
        rms = dict(zip(acc["name"], acc["rms_deg"], strict=True))
        text += (" Reconstructed against the true angles: RMS error "
                 f"{determined['rms_deg'].median():.2f} degrees (median over the quantities the "
                 f"data determine: 10 joints and the head's orientation relative to the torso), "
                 f"largest {worst['rms_deg']:.2f} ({html.escape(str(worst['name']))}). "
                 f"neck_horizontal and head_axial_rotation ({rms['neck_horizontal']:.2f} and "
                 f"{rms['head_axial_rotation']:.2f} degrees) are not observed separately (both "
                 "turn the head about the vertical through the neck): the solver's prior "
                 "(reconstruct.prior_joint_weights) splits that turn between them, so their "
                 "errors measure the prior, not the data, and so do head_extension and head_tilt "
                 f"({rms['head_extension']:.2f} and {rms['head_tilt']:.2f}), into which the "
                 "split leaks when the head is pitched. Every joint in the table below."
                 )  # fmt: skip
    out = f'<p class="banner">{text}</p>'
    if len(source.accuracy):
        out += ("<details><summary>Reconstruction against the truth, per joint</summary>"
                + source.accuracy.to_html(index=False, border=0, float_format="%.2f")
                + "</details>")  # fmt: skip
    return out


def _num(x: float, form: str = ".2f") -> str:
    return format(x, form) if np.isfinite(x) else "n/a"


def _p(p: float) -> str:
    if not np.isfinite(p):
        return "n/a"
    return "< 0.001" if p < 0.001 else f"{p:.3f}"


def render(inp: ReportInputs, draw_all: DrawAll = draw_here) -> bytes:
    """The report's HTML, UTF-8.

    ``draw_all``: draws a list of figures, in order (in worker processes, or here); the images
    are the same bytes wherever they are drawn.
    """
    figs = _Figures()
    parts: list[Part] = [f"<h1>mocapik report: {html.escape(inp.dataset_name)}</h1>",
                         _banner(inp.source), verdict_section(inp.verdict)]
    if "coordinated" in inp.simulated.models:
        parts += _comparison(inp, figs)
    else:
        parts += _manual_only(inp, figs)
    parts += _data_sections(inp, figs)
    parts.append("<h2>Provenance</h2><details><summary>Versions, parameters, input hashes "
                 "and counts (provenance.json)</summary>")
    shown = {k: v for k, v in inp.provenance.items() if v not in ({}, [], "", None)}
    parts.append(f"<pre>{html.escape(json.dumps(shown, indent=2, sort_keys=True))}</pre>"
                 "</details>")  # fmt: skip
    head = (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>mocapik: '
            f"{html.escape(inp.dataset_name)}</title><style>{CSS}</style></head><body>")
    page = [head, *figs.fill(parts, draw_all), "</body></html>\n"]
    del parts  # the page holds the parts now: each is let go as it is encoded
    return _utf8(page)


def _utf8(page: list[Part]) -> bytes:
    """The page's parts joined by newlines (a part's pieces back to back), UTF-8.

    Each part is encoded and let go in turn, so that the page is held twice at most (as text
    and as bytes, then the bytes and their join), not three times.
    """
    out: list[bytes] = []
    for k in range(len(page)):
        part, page[k] = page[k], ""
        if k:
            out.append(b"\n")
        out.extend(p.encode() for p in ([part] if isinstance(part, str) else part))
        del part
    return b"".join(out)


def _data_sections(inp: ReportInputs, figs: _Figures) -> list[str]:
    """The data behind the results: what was set aside, repaired, calibrated and flagged."""
    m = inp.measured
    parts: list[str] = []
    resid = m.residual_rms_mm
    q = inp.quarantine
    parts.append("<h2>Data</h2>")
    parts.append(
        f"<p>{inp.n_subjects} subjects; {inp.n_trials_listed} trials listed; {len(m.table)} "
        f"reconstructed; {q['trial_id'].ne('').sum()} trial entries set aside (table below). "
        f"Reconstruction residual per sample (RMS over landmarks): median {np.median(resid):.2f} "
        f"mm, 95th percentile {np.percentile(resid, 95):.2f} mm, max {resid.max():.2f} mm.</p>"
    )
    parts.append(figs.add(jobs.residual_jobs(m)))
    parts.append("<h3>Set aside (quarantine.csv)</h3>")
    if len(q):
        parts.append(_folded(q.to_html(index=False, escape=True, border=0), len(q),
                             "trial or file entries set aside"))
    else:
        parts.append("<p>Nothing was set aside.</p>")
    parts.append("<h3>Repairs (repairs.csv)</h3>")
    if inp.repairs is not None and len(inp.repairs):
        summary = (inp.repairs.assign(trial=inp.repairs["subject_id"] + "/"
                                      + inp.repairs["trial_id"])
                   .groupby("kind").agg(trials=("trial", "nunique"), count=("count", "sum"),
                                        seconds=("seconds", "sum")).reset_index())  # fmt: skip
        parts.append(summary.to_html(index=False, border=0, float_format="%.3f"))
        parts.append('<p class="note">Every repair made to a usable trial\'s records, summed '
                     "over the trials (count: rows or events; seconds: gaps filled); each one "
                     "per trial and sensor in tables/repairs.csv.</p>")  # fmt: skip
    else:
        parts.append("<p>No record needed a repair.</p>")
    parts.append(_calibration_section(inp.calibration))
    parts.append("<h3>Simulation flags (trials per model)</h3>")
    flags = pd.DataFrame(inp.flags).T
    parts.append(flags.to_html(escape=True, border=0))
    parts.append('<p class="note">DAMPED: near a singularity, damping applied; SPEED_CLAMPED: '
                 "joint speed limited; ERROR_CLAMPED: feedback error clamped; TASK_ERROR: the task "
                 "missed its path by more than the tolerance; NONFINITE: the integration broke "
                 "down; AT_LIMIT: a joint reached a limit (informative). Trials with TASK_ERROR "
                 "or NONFINITE in any model are left out of the statistics and listed above."
                 "</p>")  # fmt: skip
    return parts


def _folded(table: str, n_rows: int, what: str) -> str:
    """``table`` as it is when short, in a closed <details> when longer than a screen."""
    if n_rows <= FOLD_ROWS:
        return table
    return f"<details><summary>{n_rows} {html.escape(what)}</summary>{table}</details>"


FOLD_ROWS = 12


def _manual_only(inp: ReportInputs, figs: _Figures) -> list[Part]:
    """A run without a head sensor: the manual model's errors, described, nothing tested."""
    rows = []
    for r2, r3 in zip(inp.table2.itertuples(), inp.table3.itertuples(), strict=True):
        if r2.n_subjects:
            rows.append(f"<tr><td>{r2.joint}</td><td>{html.escape(str(r2.name))}</td>"
                        f"<td>{_num(r2.noncoordinated_mean_deg)} ± "
                        f"{_num(r2.noncoordinated_se_deg)}</td><td>"
                        f"{_num(r3.noncoordinated_mean_deg, '+.2f')} ± "
                        f"{_num(r3.noncoordinated_se_deg)}</td><td>{r2.n_subjects}</td></tr>")
    head = ("<tr><th>joint</th><th>name</th><th>RMS error (deg)</th><th>end-posture error "
            "(deg)</th><th>subjects</th></tr>")  # fmt: skip
    return [
        "<h2>The manual model alone (no head sensor)</h2>"
        '<p class="banner"><b>No sensor tracked the head</b>, so the head\'s joint angles '
        "are not measured and the visual and the coordinated models, which steer the head, "
        "were not run: nothing here compares coordination with its absence. Below, how well "
        "the manual model (the fingertip path by the weighted pseudo-inverse of the torso and "
        "arm) predicts the torso and arm joints: mean ± standard error over subjects of each "
        "subject's mean over its trials. Tables 2 and 3 (tables/) hold the same numbers in "
        "their non-coordinated columns, the rest empty with the reason in their note.</p>",
        f"<table>{head}{''.join(rows)}</table>",
        "<h2>Postures: measured and simulated</h2>",
        figs.add(jobs.posture_jobs(inp.measured, inp.simulated)),
        _explorer(inp),
    ]


def _explorer(inp: ReportInputs) -> list[str]:
    """Figures 3 and 4 of any trial, picked in the page (plotly, inlined): its pieces."""
    from mocapik.report.explorer import explorer_data, explorer_html, first_trial

    data = explorer_data(inp.measured, inp.simulated)
    return ["<h2>Any trial: Figures 3 and 4</h2>"
            '<p class="note">Pick a trial: its measured and simulated postures at the start '
            "(dotted) and the end (solid) of the movement, with each one's line of sight from "
            "the eye, from the side and from above, and its torso angles over the movement. "
            "Drag to zoom, double-click to reset, click a legend entry to hide it.</p>",
            *explorer_html(data, first_trial(inp.measured.table))]  # fmt: skip


def _comparison(inp: ReportInputs, figs: _Figures) -> list[Part]:
    """Coordinated against non-coordinated: Tables 2 and 3, their tests and figures."""
    m = inp.measured
    parts: list[Part] = []
    eccentricities = ", ".join(f"{a:g}" for a in sorted(inp.errors["target_azimuth_deg"].unique()))
    parts.append(
        "<h2>Coordinated against non-coordinated</h2>"
        "<p><b>Non-coordinated</b> is the manual model alone for q1-q3 and qm4-qm9 and the "
        "visual model alone for qv4-qv8; <b>coordinated</b> is the coordinated model (Eq. 9) for "
        "all 14 joints. Each joint's errors are tested by a repeated-measures ANOVA on the "
        "subjects' cell means, within factors coordination (2) &times; target height (eye, low) "
        f"&times; eccentricity ({eccentricities} degrees azimuth) &times; distance; p of "
        "effects with more than one degree of freedom are Greenhouse-Geisser corrected where "
        "the correction exists. Every effect with F, df, &epsilon; (GG, HF), Mauchly's test "
        "and both effect sizes is in tables/anova.csv.</p>"
    )
    if inp.n_subjects < 2:
        parts.append('<p class="note"><b>One subject: no between-subject inference.</b> The '
                     "tables describe that subject's errors (means over its trials); no effect "
                     "is tested, since the repeated-measures ANOVA needs at least two "
                     "subjects. The per-trial errors are in tables/trial_errors.csv.</p>")
    parts.append("<h2>Table 2: RMS error of the joint trajectories (mean ± s.e. over subjects)"
                 "</h2>")  # fmt: skip
    parts.append(_paper_table(inp.table2))
    parts.append(RULE)
    parts.append("<h2>Table 3: signed end-posture error (prediction &minus; measurement)</h2>")
    parts.append(_paper_table(inp.table3))
    parts.append(RULE.replace("(a smaller error)", "(a smaller absolute mean end error)"))
    dropped = inp.anova[inp.anova["subjects_dropped"].fillna("").ne("")]
    if len(dropped):
        parts.append("<h3>Missing cells</h3><p>Subjects dropped from a joint's ANOVA because "
                     "every repetition of a target was set aside, or a factor level is not "
                     "theirs:</p>")  # fmt: skip
        if inp.design_note:
            parts.append(f'<p class="warn"><b>The design:</b> {html.escape(inp.design_note)}'
                         "</p>")
        parts.append(dropped[["measure", "joint", "n_subjects", "subjects_dropped"]]
                     .drop_duplicates().to_html(index=False, border=0))  # fmt: skip
        parts.append("<p><b>Sensitivity analysis, not the primary result</b> (linear mixed "
                     "model with a random intercept per subject on all subjects' cell means; "
                     "such a model is anti-conservative for this design):</p>")  # fmt: skip
        parts.append(inp.sensitivity.to_html(index=False, border=0))
    parts.append("<h2>Postures: measured and simulated (cf. the paper's Figure 3)</h2>")
    parts.append(figs.add(jobs.posture_jobs(m, inp.simulated)))
    parts.append(_explorer(inp))
    if inp.differences is not None and len(inp.differences):
        parts.append("<h2>Per subject: coordinated &minus; non-coordinated</h2>")
        parts.append(figs.add(jobs.difference_jobs(inp.differences)))
        parts.append('<p class="note">Each dot is one subject\'s mean error of the coordinated '
                     "model minus that of the non-coordinated one, over its trials (below zero: "
                     "coordination predicted that subject better); the bar is the mean over "
                     "subjects that Tables 2 and 3 test. tables/paired_differences.csv has "
                     "every value.</p>")  # fmt: skip
    parts.append("<h2>Errors by height and eccentricity</h2>")
    parts.append(figs.add(jobs.interaction_jobs(inp.errors)))
    parts.append('<p class="note">Mean over subjects of each subject\'s mean error, by target '
                 "azimuth (eccentricity), for eye-level (solid) and low (dotted) targets, near "
                 "(filled markers) and far (open markers); bars: standard error over subjects. "
                 "First figure: RMS error of the trajectories; second: signed end-posture "
                 "error.</p>")  # fmt: skip
    parts.append("<h2>Weights: peak joint speed regressed on target location</h2>")
    visual, manual = jobs.weight_jobs(m, inp.speed_model)
    parts.append("<h3>Visual joints</h3>" + figs.add([visual]))
    parts.append("<h3>Manual joints</h3>" + figs.add([manual]))
    parts.append('<p class="note">log(peak speed) ~ azimuth + azimuth² + low + far; W_ii = '
                 "v^-exponent of the predicted speed v; each subject's W comes from the fit "
                 "without that subject (tables/visual_weights.csv, tables/manual_weights.csv; "
                 "with weights.manual = fit the manual W is fitted to the paths instead, "
                 "tables/manual_weight_fit.csv).</p>")  # fmt: skip
    return parts
