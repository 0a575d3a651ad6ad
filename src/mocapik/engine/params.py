"""Parameters, inputs and outputs of the differential-IK simulation.

Shapes (n = trials, T = samples, padded to the longest trial): joint angles (n, T, 14) [rad],
fingertip path (n, T, 3) [m] in ``L``, image path (n, T, 2) (units of the projection times k),
targets (n, 3) [m] in ``L``.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, Final, Literal

import numpy as np
from numpy.typing import NDArray

from mocapik.errors import MocapikError
from mocapik.joints import N_JOINTS
from mocapik.vision import PROJECTIONS, Projection

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Model = Literal["manual", "visual", "coordinated", "sequential"]
MODELS: Final = ("manual", "visual", "coordinated")  # the three models the pipeline compares
# "sequential" is the non-coordinated truth of `mocapik synth`: the manual law drives the
# torso and arm, and the visual law on the neck and head joints alone tracks the target given
# that torso motion (the two subsystems do not share the torso).
ENGINE_MODELS: Final = (*MODELS, "sequential")
MODEL_CODE: Final = {"manual": 0, "visual": 1, "coordinated": 2, "sequential": 3}


class EngineError(MocapikError):
    """Bad input to the engine (shapes, parameters)."""


class Flag(enum.IntFlag):
    """What happened to a simulated trial; stored as a bit mask per trial and model."""

    DAMPED = 1  # a task Jacobian came near a singularity and damping was applied
    SPEED_CLAMPED = 2  # the law asked for more than max_joint_speed_rad_s: scaled down
    ERROR_CLAMPED = 4  # the feedback error was clamped: the task ran ahead of the linkage
    TASK_ERROR = 8  # the fingertip or gaze missed its desired path by more than the tolerance
    NONFINITE = 16  # a non-finite value appeared: the trial stopped at its last finite posture
    AT_LIMIT = 32  # a joint reached a limit (informative; not a failure)

    @classmethod
    def failures(cls) -> Flag:
        """Flags that make a trial unusable for the model comparison."""
        return cls.TASK_ERROR | cls.NONFINITE


@dataclass(frozen=True)
class EngineParams:
    """Parameters of the integration; every gain and tolerance keyword-only, SI units.

    Attributes:
        alpha: gain of the secondary (visual) objective in Eq. 9; 0 gives the manual law.
        gain_manual_per_s: CLIK gain K_m [1/s] on the fingertip error.
        gain_visual_per_s: CLIK gain K_v [1/s] on the image error.
        substeps: explicit Euler steps per sample period (K h must stay below 2).
        projection, k: the visual task (see :mod:`mocapik.vision`).
        manip_threshold_manual, lambda_max_manual: damping of J_m (m^3 and m).
        manip_threshold_visual, lambda_max_visual: damping of J_v and J_v N (dimensionless).
        max_error_m, max_error_image: feedback errors are clamped to these norms.
        max_joint_speed_rad_s: joint speeds are scaled down to this bound.
        tolerance_m, tolerance_image: a larger error at any sample flags TASK_ERROR.
        limit_passes: how often a step is recomputed with joints at their limits locked.
    """

    alpha: float = 1.0
    gain_manual_per_s: float = 50.0
    gain_visual_per_s: float = 50.0
    substeps: int = 5
    projection: Projection = "angular"
    k: float = 1.0
    manip_threshold_manual: float = 1e-3
    lambda_max_manual: float = 0.05
    manip_threshold_visual: float = 0.05
    lambda_max_visual: float = 0.2
    max_error_m: float = 0.05
    max_error_image: float = 0.5
    max_joint_speed_rad_s: float = 10.0
    tolerance_m: float = 0.01
    tolerance_image: float = 0.05
    limit_passes: int = 3

    def __post_init__(self) -> None:
        if self.projection not in PROJECTIONS:
            raise EngineError(f"projection must be one of {PROJECTIONS}, got {self.projection!r}")
        if self.substeps < 1:
            raise EngineError(f"substeps must be >= 1, got {self.substeps}")
        for name in (
            "gain_manual_per_s", "gain_visual_per_s", "k", "max_error_m", "max_error_image",
            "max_joint_speed_rad_s", "tolerance_m", "tolerance_image",
            "manip_threshold_manual", "lambda_max_manual", "manip_threshold_visual",
            "lambda_max_visual",
        ):  # fmt: skip
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise EngineError(f"{name} must be finite and >= 0, got {value}")
        if not np.isfinite(self.alpha):
            raise EngineError(f"alpha must be finite, got {self.alpha}")

    @classmethod
    def from_config(cls, table: Mapping[str, Any]) -> EngineParams:
        """Parameters from the ``[simulate]`` table of a pipeline config; unknown keys fail."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(table) - known)
        if unknown:
            raise EngineError(
                f"unknown [simulate] key(s) {', '.join(unknown)}; expected any of "
                f"{', '.join(sorted(known))}"
            )
        return cls(**dict(table))


@dataclass(frozen=True, eq=False)
class SimulationBatch:
    """Trials to simulate, padded to a common number of samples T.

    Attributes:
        q0_rad: posture at movement onset, (n, 14).
        ft_des_m: desired fingertip path in ``L``, (n, T, 3); samples past ``n_samples`` ignored.
        image_des: desired image coordinates of the target, (n, T, 2).
        target_m: the target in ``L``, (n, 3).
        dt_s: sample period of each trial, (n,).
        n_samples: samples in each trial, (n,), each >= 2.
        weights: diagonal of W for each trial, (n, 14), positive.
        joint_offset_m, landmark_offset_m: each trial's subject geometry, (n, 14, 3), (n, 11, 3).
        limits_rad: joint limits, (n, 14, 2).
        joint_axis: each trial's subject's joint axes (unit, parents' frames), (n, 14, 3).
    """

    q0_rad: FloatArray
    ft_des_m: FloatArray
    image_des: FloatArray
    target_m: FloatArray
    dt_s: FloatArray
    n_samples: IntArray
    weights: FloatArray
    joint_offset_m: FloatArray
    landmark_offset_m: FloatArray
    limits_rad: FloatArray
    joint_axis: FloatArray

    def __post_init__(self) -> None:
        n = np.shape(self.q0_rad)[0] if np.ndim(self.q0_rad) == 2 else -1
        t = np.shape(self.ft_des_m)[1] if np.ndim(self.ft_des_m) == 3 else -1
        expected = {
            "q0_rad": (n, N_JOINTS),
            "ft_des_m": (n, t, 3),
            "image_des": (n, t, 2),
            "target_m": (n, 3),
            "dt_s": (n,),
            "n_samples": (n,),
            "weights": (n, N_JOINTS),
            "joint_offset_m": (n, N_JOINTS, 3),
            "landmark_offset_m": (n, 11, 3),
            "limits_rad": (n, N_JOINTS, 2),
            "joint_axis": (n, N_JOINTS, 3),
        }
        for name, shape in expected.items():
            dtype = np.int64 if name == "n_samples" else np.float64
            value = np.ascontiguousarray(getattr(self, name), dtype=dtype)
            if value.shape != shape or n < 0:
                raise EngineError(
                    f"{name} must have shape {shape} (n trials, T samples), got {value.shape}"
                )
            object.__setattr__(self, name, value)
        if np.any(self.n_samples < 2) or np.any(self.n_samples > t):
            raise EngineError(f"n_samples must be within [2, {t}], got {self.n_samples.tolist()}")
        if np.any(~(self.weights > 0.0)) or not np.all(np.isfinite(self.weights)):
            raise EngineError("weights must be finite and positive")
        if np.any(~(self.dt_s > 0.0)):
            raise EngineError("dt_s must be positive")

    @property
    def n_trials(self) -> int:
        """Number of trials n."""
        return int(self.q0_rad.shape[0])

    def select(self, trials: slice | NDArray[np.int64]) -> SimulationBatch:
        """The batch of some trials (a slice or indices; every field's first axis is the trial)."""
        return SimulationBatch(**{f.name: getattr(self, f.name)[trials] for f in fields(self)})


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Simulated joint angles and what happened on the way.

    Attributes:
        q_rad: (n, T, 14); past a trial's ``n_samples`` its last posture is repeated.
        flags: :class:`Flag` bit mask per trial, (n,).
        max_error_m: largest fingertip error [m] at any sample, (n,).
        max_error_image: largest image error at any sample, (n,).
    """

    q_rad: FloatArray
    flags: IntArray
    max_error_m: FloatArray
    max_error_image: FloatArray
