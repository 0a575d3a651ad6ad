"""OpenSim 4 inverse kinematics of mocapik's exported model and marker files.

Uses ``InverseKinematicsSolver`` (assemble, then track frame by frame: no files, no fixed
output names, opensim-core#2564), markers weighted 1, the model and every reference kept alive
for the solver's lifetime. Starts from the same seated posture mocapik's solver starts from.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mocapik.engine.scenarios import seated_start_posture
from mocapik.joints import JOINT_NAMES, LANDMARKS


def solve(osim_file: Path, trc_file: Path, accuracy: float = 1e-6,
          markers: tuple[str, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Joint angles (T, 14) [rad] and times (T,) [s] for every frame of ``trc_file``.

    ``markers``: the markers tracked, each weighted 1 (default: the landmarks but HPT); a
    marker missing in a frame (an empty field) is left out of that frame.
    """
    import opensim as osim

    model = osim.Model(str(osim_file))
    state = model.initSystem()
    table = osim.TimeSeriesTableVec3(str(trc_file))
    weights = osim.SetMarkerWeights()
    if markers is None:
        for name in LANDMARKS:
            weights.cloneAndAppend(osim.MarkerWeight(name, 0.0 if name == "HPT" else 1.0))
    else:
        for name in markers:
            weights.cloneAndAppend(osim.MarkerWeight(name, 1.0))
    markers = osim.MarkersReference(table, weights)
    coords = osim.SimTKArrayCoordinateReference()
    solver = osim.InverseKinematicsSolver(model, markers, coords, float("inf"))
    solver.setAccuracy(accuracy)
    coordinate_set = model.getCoordinateSet()
    handles = [coordinate_set.get(name) for name in JOINT_NAMES]
    for handle, value in zip(handles, seated_start_posture(), strict=True):
        handle.setValue(state, float(value), False)
    times = np.asarray(table.getIndependentColumn(), dtype=np.float64)
    out = np.empty((len(times), len(JOINT_NAMES)))
    state.setTime(float(times[0]))
    solver.assemble(state)
    for k, t in enumerate(times):
        state.setTime(float(t))
        solver.track(state)
        out[k] = [h.getValue(state) for h in handles]
    # Keep everything the solver points to alive until here (the binding segfaults otherwise).
    del solver, coords, markers, weights, table
    return out, times
