"""A marker subject's reference posture, and the landmarks a pointer placed on it.

Read from the subject's first static trial (or its first reach's first frame that sees every
marker) before its trials are cleaned: :func:`subject_marker_model`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pandas as pd

from mocapik.ingest.kinds import recording_kind
from mocapik.ingest.reader import TrialError
from mocapik.ingest.spec import DatasetSpec
from mocapik.ingest.window import held_samples


def subject_marker_model(spec: DatasetSpec, static_rows: pd.DataFrame, rows: pd.DataFrame,
                         pointer_rows: pd.DataFrame | None = None) -> Any:  # fmt: skip
    """A marker subject's reference (:func:`mocapik.ingest.markers.reference_model`).

    From its first static trial, else from the first reach trial's first frame that sees
    every marker; the landmarks [markers.landmarks] marks ``{pointer = true}`` from the
    subject's pointer trials (:func:`_probed`).

    Raises:
        TrialError: the reference or a pointer trial cannot be read or lacks markers, or a
            probed landmark has no pointer trial.
    """
    from mocapik.ingest.markers import MarkerError

    kind = recording_kind(spec.kind)
    assert kind.read_file is not None and kind.reference is not None
    static = len(static_rows) > 0
    first = (static_rows if static else rows).iloc[0]
    file = str(first["file"])
    hip_lab = spec.rot_tx_to_L.T @ (spec.hip_point_m - spec.pos_tx_in_L_m)
    try:
        trial = kind.read_file(spec.root / file, spec.markers)
        if static:
            trial = trial.select(held_samples(trial.time_s, float(first["onset_s"]),
                                       float(first["offset_s"])))  # fmt: skip
        model = kind.reference(trial, spec.markers, spec.birds, hip_lab, spec.hip_point_m,
                               static, spec.rot_tx_to_L)  # fmt: skip
    except MarkerError as exc:
        raise TrialError(f"the reference posture from {file}: {exc}") from None
    if not getattr(spec.markers, "probed", ()):  # segment poses probe nothing
        return model
    return _probed(spec, model, pointer_rows if pointer_rows is not None else pd.DataFrame())


def _probed(spec: DatasetSpec, model: Any, pointer_rows: pd.DataFrame) -> Any:
    """``model`` with each probed landmark placed where its pointer trial's tip touched.

    Raises:
        TrialError: a probed landmark without a usable pointer trial, or the tip not seen.
    """
    from mocapik.ingest.markers import LANDMARK_SEGMENT, MarkerError, MarkerSpec, read_marker_file
    from mocapik.ingest.pointer import MAX_PROBE_SPREAD_M, probed_offset
    from mocapik.joints import LANDMARKS

    markers, pointer = spec.markers, getattr(spec.markers, "pointer", None)
    assert isinstance(markers, MarkerSpec) and pointer is not None  # as marker_spec checked
    index, offset = (a.copy() for a in model.landmark_table)
    for name in markers.probed:
        rows = pointer_rows[pointer_rows["landmark"] == name] if len(pointer_rows) else (
            pointer_rows)  # fmt: skip
        if not len(rows):
            raise TrialError(f"{name} is probed with a pointer ([markers.landmarks]), but the "
                             f"subject has no pointer trial for it (trials.csv: kind = pointer, "
                             f"landmark = {name})")  # fmt: skip
        row = rows.iloc[0]
        file = str(row["file"])
        seg = LANDMARK_SEGMENT[name]
        bird = next(b for b, s in model.birds.items() if s == seg)
        try:
            trial = read_marker_file(spec.root / file, markers.point_units)
            trial = trial.select(held_samples(trial.time_s, float(row["onset_s"]),
                                       float(row["offset_s"])))  # fmt: skip
            wand = trial.get(pointer.markers, "the pointer")
            cluster = trial.get(markers.clusters[seg], f"the {seg} cluster")
        except MarkerError as exc:
            raise TrialError(f"pointer trial {file} ({name}): {exc}") from None
        local, spread, frames = probed_offset(wand, cluster, model.shapes[bird], pointer)
        if not np.all(np.isfinite(local)):
            raise TrialError(f"pointer trial {file} ({name}): the pointer and the {seg} "
                             f"cluster are seen together in {frames} frame(s); a probe needs "
                             "5 or more")  # fmt: skip
        if spread > MAX_PROBE_SPREAD_M:
            raise TrialError(f"pointer trial {file} ({name}): the tip wandered "
                             f"{spread * 1000:.1f} mm (median) about where it touched; more than "
                             f"{MAX_PROBE_SPREAD_M * 1000:.0f} mm is no steady touch")  # fmt: skip
        offset[LANDMARKS.index(name)] = local
    return replace(model, landmark_table=(index, offset))
