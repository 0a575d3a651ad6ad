"""The reconstruct stage's parameters (importable without the compiled solver)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from mocapik.joints import LIMITS_RAD


@dataclass(frozen=True)
class ReconstructParams:
    """Parameters of the IK (the ``[reconstruct]`` table of the pipeline config).

    Attributes:
        orientation_weight: weight of each bird-axis point relative to a landmark, for birds
            that are 6-DOF sensors, a lab's segment poses or markers on the landmarks
            (Plug-in Gait's segments).
        orientation_weight_markers: the same for technical optical clusters (markers of
            their own that place no landmark, :attr:`DatasetSpec.birds_are_technical_clusters`):
            a plate's orientation averages its markers' sliding on the skin, while a landmark
            carries its own (docs/pipeline.md).
        axis_length_m: distance of the axis points from the bird's origin [m].
        first_iterations: iteration cap for a trial's first sample (a cold start).
        max_iterations: iteration cap for the other samples (warm-started).
        tolerance_rad: a sample has converged when no angle moves more than this [rad].
        calibration_stride: pass 1 solves every n-th sample.
        prior_weight: weight [m^2/rad^2] pulling every angle toward 0. It decides only what the
            markers cannot: neck_horizontal turns about T1's vertical axis, on which HNJ lies,
            so with the neck upright it and head_axial_rotation turn the head alike and only
            their sum is observable; the prior splits it evenly (minimum norm). Elsewhere its
            effect is below 1e-3 degree.
        prior_joint_weights: relative weight of each joint in the prior (default all 1, the
            even split). Giving the simulation's W here resolves the redundancy the way the
            weighted pseudo-inverse does (W-weighted minimum norm).
        limits: the name of the joint limits (:mod:`mocapik.limits`): a preset or a file.
        limits_deg: those limits, (14, 2) [lower, upper] in [deg]; the simulation uses them
            too (they go with each subject's linkage).
        max_residual_mm: a trial whose median landmark residual (RMS over the landmarks, per
            sample) exceeds this [mm] is set aside: the fit cannot be right.
    """

    orientation_weight: float = 0.5
    orientation_weight_markers: float = 1.0
    axis_length_m: float = 0.1
    first_iterations: int = 200
    max_iterations: int = 30
    tolerance_rad: float = 1e-5
    calibration_stride: int = 16
    prior_weight: float = 1e-6
    prior_joint_weights: tuple[float, ...] = (1.0,) * 14
    limits: str = "seated-reach"
    limits_deg: tuple[tuple[float, float], ...] = tuple(
        (float(lo), float(hi)) for lo, hi in np.rad2deg(LIMITS_RAD))
    max_residual_mm: float = 25.0

    def __post_init__(self) -> None:
        w = np.asarray(self.prior_joint_weights, dtype=np.float64)
        if w.shape != (14,) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError("reconstruct.prior_joint_weights must be 14 non-negative numbers")
        for name in ("orientation_weight", "orientation_weight_markers", "axis_length_m",
                     "tolerance_rad", "prior_weight"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"reconstruct.{name} must be finite and >= 0, got {value}")
        if self.axis_length_m <= 0 or self.calibration_stride < 1 or self.max_iterations < 1:
            raise ValueError("reconstruct.axis_length_m must be > 0, calibration_stride and "
                             "max_iterations >= 1")  # fmt: skip

    def for_recording(self, markers: bool) -> ReconstructParams:
        """These parameters with the orientation weight of the recording's birds.

        ``markers``: the birds are rigid fits of technical optical clusters; the weight used
        is then ``orientation_weight_markers``.
        """
        if not markers:
            return self
        return dataclasses.replace(self, orientation_weight=self.orientation_weight_markers)
