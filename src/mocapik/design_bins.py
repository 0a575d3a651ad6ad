"""The ``[statistics]`` table's parameters, importable without the statistics (scipy.stats).

Reading a run's parameters (``mocapik check``, a run's start) needs them; the ANOVA does not
load until the statistics stage runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DesignBins:
    """The ``[statistics]`` table: bin edges of the design's numeric factors (empty: none).

    Attributes:
        eccentricity_bins_deg: edges [deg] of target_azimuth_deg's levels, increasing.
        distance_bins_cm: edges [cm] of target_distance_cm's levels, increasing.
    """

    eccentricity_bins_deg: tuple[float, ...] = ()
    distance_bins_cm: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name in ("eccentricity_bins_deg", "distance_bins_cm"):
            edges = np.asarray(getattr(self, name), dtype=np.float64)
            if len(edges) == 1 or (len(edges) and np.any(np.diff(edges) <= 0)):
                raise ValueError(f"statistics.{name} must be two or more increasing edges (or "
                                 f"empty), got {list(edges)}")  # fmt: skip
