"""What a dataset's dataset.toml says, in SI units: the record every recording kind reads by.

The bottom of the ingest package: the readers, the cleaning and the kinds import it; it imports
none of them. :mod:`mocapik.ingest.metadata` parses dataset.toml into it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # the kinds' own tables (their modules import this one)
    from mocapik.ingest.markers import MarkerSpec
    from mocapik.ingest.segments import SegmentSpec
    from mocapik.ingest.tracker_table import TableSpec

FloatArray = NDArray[np.float64]

# The length and angle units raw files and tables may be in (dataset.toml [units]), and C3D's
# POINT:UNITS, to metres and radians: the one table of them.
METRES_PER_UNIT = {"in": 0.0254, "cm": 0.01, "mm": 0.001, "m": 1.0}
RADIANS_PER_UNIT = {"deg": float(np.pi / 180.0), "rad": 1.0}


@dataclass(frozen=True, eq=False)
class DatasetSpec:
    """What dataset.toml says, in SI units.

    Attributes:
        root: the dataset directory.
        name: the dataset's name.
        metres_per_unit: factor from the raw length unit to [m].
        radians_per_unit: factor from the raw angle unit to [rad].
        length_unit, angle_unit: the units' names as written.
        sampling_hz: nominal tracker rate [Hz].
        rot_tx_to_L: transmitter rotation, (3, 3); ``p_L = R p_tx + t``.
        pos_tx_in_L_m: transmitter origin ``t`` in ``L`` [m], (3,).
        birds: bird number -> segment name (a tracker's sensor number, for other kinds).
        hip_point_m: HPT in ``L`` [m], (3,).
        kind: the raw files' kind ([tracker].kind, :data:`TRACKER_KINDS`).
        max_quality: samples whose quality / error column exceeds this are dropped (None:
            keep every sample); for the kinds that log one.
        markers: the [markers] table, for the marker kinds (:mod:`mocapik.ingest.markers`).
        table: the [table], for kind ``tracker-table`` (:mod:`mocapik.ingest.tracker_table`).
        tracks: [landmark_tracks]: sensor number -> the landmark whose path a position-only
            sensor records (in the lab frame, no orientation).
    """

    root: Path
    name: str
    metres_per_unit: float
    radians_per_unit: float
    length_unit: str
    angle_unit: str
    sampling_hz: float
    rot_tx_to_L: FloatArray
    pos_tx_in_L_m: FloatArray
    birds: dict[int, str]
    hip_point_m: FloatArray
    kind: str = "flock-of-birds"
    max_quality: float | None = None
    markers: MarkerSpec | SegmentSpec | None = None
    table: TableSpec | None = None
    tracks: dict[int, str] = field(default_factory=dict)

    @property
    def sensors(self) -> tuple[int, ...]:
        """Every sensor a raw file logs: the birds, then the landmark tracks, each in order."""
        return tuple(sorted(self.birds)) + tuple(sorted(self.tracks))

    def sensor_name(self, sensor: int) -> str:
        """What a sensor is on: its bird's segment, or the landmark it tracks."""
        return self.birds.get(sensor) or f"{self.tracks[sensor]} track"

    @property
    def birds_are_technical_clusters(self) -> bool:
        """Every bird is a rigid fit of optical markers of its own that place no landmark.

        Kind ``c3d-markers`` whose [markers] table says so
        (:attr:`MarkerSpec.clusters_place_no_landmark`).
        """
        return self.kind == "c3d-markers" and bool(
            getattr(self.markers, "clusters_place_no_landmark", False))

    @property
    def head_observed(self) -> bool:
        """A bird on the head, or EYE, TRL and TRR tracked: the head's posture is measured."""
        return "head" in self.birds.values() or {"EYE", "TRL", "TRR"} <= set(self.tracks.values())
