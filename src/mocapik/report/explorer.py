"""The report's trial explorer: Figures 3 and 4 for any trial, picked in the page, zoomable.

Plotly draws them (its script, shipped inside the plotly package, is inlined: the page stays
one file that opens offline; plotly gives zoom, pan and hover without code of ours, at the cost
of 4.8 MB per report). Every trial's data are embedded as JSON, small on purpose: each
series' postures at the start and the end of the movement (landmarks in mm) and the torso
angles at 26 instants of the movement (0.1 degree), so 840 trials take about 2 MB.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.joints import LANDMARKS
from mocapik.linkage import Geometry, forward_kinematics, stack_geometry
from mocapik.measured_store import Measured
from mocapik.sim_store import Simulation, parts
from mocapik.simulation import SimulatedTrials

FloatArray = NDArray[np.float64]

SERIES_COLOURS = {"measured": "#000000", "manual": "#0072B2", "visual": "#009E73",
                  "coordinated": "#D55E00"}  # fmt: skip
CHAIN = [LANDMARKS.index(n) for n in ("HPT", "T1", "SC", "GH", "EJC", "WJC", "FT")]
HEAD = [LANDMARKS.index(n) for n in ("T1", "HNJ", "EYE")]
EYE = LANDMARKS.index("EYE")
TORSO_POINTS = 26  # instants of the movement for Figure 4
TORSO = ("torso_extension", "torso_lateral_bend", "torso_axial_rotation")


def trial_labels(table: pd.DataFrame) -> list[str]:
    """``S01 T001: 45 deg, low, 60 cm`` for the picker, per row of ``table``."""
    return [f"{sid} {tid}: {float(azimuth):g} deg, {height}, {float(distance):g} cm"
            for sid, tid, azimuth, height, distance in zip(
                table["subject_id"], table["trial_id"], table["target_azimuth_deg"],
                table["target_height"], table["target_distance_cm"], strict=True)]  # fmt: skip


def explorer_data(measured: Measured,
                  simulated: Simulation) -> Iterator[dict[str, object]]:  # fmt: skip
    """Per trial (table order), one at a time: its label, target [mm] and each series' data.

    Each series (``measured`` and each model): ``start`` and ``end`` postures (the stick's
    points x, y, z [mm]: the arm chain, then T1-HNJ-EYE), ``gaze`` (the line of sight from the
    eye to the target's distance, [mm]) and ``torso`` (3 x 26 angles [0.1 deg]). One forward
    kinematics call per run of stored trials; each trial's lists are made as it is asked for
    (at 100 subjects, all of them at once held some 200 MB of Python objects).
    """
    for a, b, part in parts(simulated):  # a run of trials at a time: the angles stay on disk
        yield from _run_data(measured, a, b, part)


def _run_data(measured: Measured, a: int, b: int,
              part: SimulatedTrials) -> Iterator[dict[str, object]]:  # fmt: skip
    """:func:`explorer_data` for trials ``[a, b)``, ``part`` their simulation."""
    table = measured.table
    here = measured.part(a, b)
    names = ["measured", *part.models]
    ends = np.empty((b - a, len(names), 2, 14))
    torso = np.empty((b - a, len(names), TORSO_POINTS, 3))
    for i in range(a, b):
        k = int(part.n_samples[i - a])
        at = np.linspace(0, k - 1, TORSO_POINTS).round().astype(int)
        for s, q in enumerate([here.q_rad[here.movement(i - a)],
                               *(qs[i - a, :k] for qs in part.q_rad)]):  # fmt: skip
            ends[i - a, s] = q[[0, -1]]
            torso[i - a, s] = q[at][:, :3]
    geometry = stack_geometry([measured.linkages[str(sid)]
                               for sid in table["subject_id"].iloc[a:b]])  # fmt: skip
    batched = Geometry(*(g[:, None, None] for g in geometry))
    pos, rot = forward_kinematics(batched, ends)  # (n, S, 2, 11, 3), (n, S, 2, 11, 3, 3)
    target = table[["target_x_m", "target_y_m", "target_z_m"]].to_numpy(np.float64)[a:b]
    eye = pos[:, :, 1, EYE]  # (n, S, 3)
    reach = np.linalg.norm(target[:, None] - eye, axis=-1, keepdims=True)
    sight = np.stack([eye, eye + reach * rot[:, :, 1, EYE, :, 2]], axis=2)  # (n, S, 2, 3)
    sticks = np.round(pos[:, :, :, CHAIN + HEAD] * 1000).astype(int)  # (n, S, 2, 10, 3)
    sight_mm = np.round(sight * 1000).astype(int)
    torso_tenths = np.round(np.rad2deg(torso) * 10).astype(int)
    target_mm = np.round(target * 1000).astype(int)
    labels = trial_labels(table.iloc[a:b])
    for i in range(b - a):
        drawn = {name: {"start": _stick(sticks[i, s, 0]), "end": _stick(sticks[i, s, 1]),
                        "gaze": sight_mm[i, s].T.tolist(),
                        "torso": torso_tenths[i, s].T.tolist()}
                 for s, name in enumerate(names)}  # fmt: skip
        yield {"label": labels[i], "target": target_mm[i].tolist(),
               "series": drawn}  # fmt: skip


def _stick(points_mm: NDArray[np.int64]) -> list[list[int | None]]:
    """x, y, z [mm] of the arm chain and the head line, a gap (None) between them.

    ``points_mm``: (10, 3), in the order of CHAIN + HEAD.
    """
    arm, head = points_mm[: len(CHAIN)].T.tolist(), points_mm[len(CHAIN):].T.tolist()
    return [[*a, None, *h] for a, h in zip(arm, head, strict=True)]


def first_trial(table: pd.DataFrame) -> int:
    """The paper's example trial (mid-sagittal, eye level, the nearest) if there is one."""
    near = table["target_distance_cm"].astype(float)
    hit = np.flatnonzero((table["target_azimuth_deg"].astype(float) == 0.0)
                         & (table["target_height"] == "eye")
                         & (near == near.min()))  # fmt: skip
    return int(hit[0]) if hit.size else 0


def explorer_html(data: Iterable[dict[str, object]], first: int) -> list[str]:
    """The section's HTML in pieces: a picker, three plots, plotly, the data and the drawing.

    The pieces are written back to back. ``data``: the trials, each written to JSON as it
    comes (the same text as the list's), each a piece of its own, so that the data are not
    copied again into one string.
    """
    from plotly.offline import get_plotlyjs

    labels: list[str] = []
    texts: list[str] = []
    for d in data:
        labels.append(str(d["label"]))
        texts.append(("," if texts else "") + json.dumps(d, separators=(",", ":")))
    options = "".join(f'<option value="{k}"{" selected" if k == first else ""}>'
                      f"{_escape(label)}</option>"
                      for k, label in enumerate(labels))  # fmt: skip
    return [
        '<div class="explorer"><label for="trial-picker">Trial: </label>'
        f'<select id="trial-picker">{options}</select>'
        '<div id="fig3-side" class="plot"></div><div id="fig3-top" class="plot"></div>'
        '<div id="fig4" class="plot wide"></div></div>'
        f"<script>{get_plotlyjs()}</script>"
        "<script>const MOCAPIK_TRIALS = [", *texts,
        f"];const MOCAPIK_COLOURS = {json.dumps(SERIES_COLOURS)};"
        f"const MOCAPIK_TORSO = {json.dumps(list(TORSO))};\n{DRAW_JS}</script>",
    ]


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


DRAW_JS = """
function mocapikPlane(trial, a, b, title) {
  const traces = [];
  for (const [name, s] of Object.entries(trial.series)) {
    const colour = MOCAPIK_COLOURS[name] || '#777777';
    traces.push({x: s.start[a], y: s.start[b], mode: 'lines+markers', name: name + ' start',
                 line: {color: colour, width: 1.5, dash: 'dot'}, marker: {size: 4},
                 opacity: 0.45, legendgroup: name, showlegend: false});
    traces.push({x: s.end[a], y: s.end[b], mode: 'lines+markers', name: name,
                 line: {color: colour, width: 2.5}, marker: {size: 5}, legendgroup: name});
    traces.push({x: s.gaze[a], y: s.gaze[b], mode: 'lines', name: name + ' line of sight',
                 line: {color: colour, width: 1, dash: 'dash'}, legendgroup: name,
                 showlegend: false});
  }
  traces.push({x: [trial.target[a]], y: [trial.target[b]], mode: 'markers', name: 'target',
               marker: {symbol: 'star', size: 14, color: '#E69F00'}});
  const axis = ['x [mm]', 'y [mm]', 'z [mm]'];
  return [traces, {title: {text: title, font: {size: 13}}, margin: {l: 55, r: 10, t: 40, b: 45},
                   xaxis: {title: {text: axis[a]}}, yaxis: {title: {text: axis[b]},
                   scaleanchor: 'x'}, legend: {font: {size: 10}}, height: 420}];
}
function mocapikTorso(trial) {
  const traces = [];
  const dash = ['solid', 'dash', 'dot'];
  for (const [name, s] of Object.entries(trial.series)) {
    s.torso.forEach((values, j) => {
      const x = values.map((_, k) => 100 * k / (values.length - 1));
      traces.push({x: x, y: values.map(v => v / 10), mode: 'lines',
                   name: name + ': ' + MOCAPIK_TORSO[j], legendgroup: name,
                   line: {color: MOCAPIK_COLOURS[name] || '#777777', dash: dash[j]}});
    });
  }
  return [traces, {title: {text: 'Figure 4: torso angles over the movement', font: {size: 13}},
                   margin: {l: 55, r: 10, t: 40, b: 45}, height: 380,
                   xaxis: {title: {text: 'movement [%]'}},
                   yaxis: {title: {text: 'angle [deg]'}}, legend: {font: {size: 10}}}];
}
function mocapikDraw(k) {
  const trial = MOCAPIK_TRIALS[k];
  const side = mocapikPlane(trial, 0, 2, 'Figure 3, side view: ' + trial.label);
  const top = mocapikPlane(trial, 0, 1, 'from above');
  const torso = mocapikTorso(trial);
  Plotly.react('fig3-side', side[0], side[1], {responsive: true});
  Plotly.react('fig3-top', top[0], top[1], {responsive: true});
  Plotly.react('fig4', torso[0], torso[1], {responsive: true});
  document.getElementById('trial-picker').setAttribute('data-drawn', String(k));
}
document.getElementById('trial-picker')
  .addEventListener('change', e => mocapikDraw(+e.target.value));
mocapikDraw(+document.getElementById('trial-picker').value);
"""
