"""What ``mocapik synth`` is asked to generate: its options, checked (light: no generator)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from mocapik.errors import MocapikError
from mocapik.ingest.kinds import KINDS
from mocapik.ingest.spec import METRES_PER_UNIT

Geometry = Literal["template", "departing"]  # mocapik.synth.population
DIGITISING_SD_M = 0.002  # the landmarks' digitising error per axis [m] (mocapik.synth.sensors)
LengthUnit = Literal["in", "cm", "mm", "m"]
MARKER_SETS = ("clusters", "plug-in-gait", "plug-in-gait-no-pelvis")

# coordinated: Eq. 9; noncoordinated: the sequential law; joint-space: neither model
# (mocapik.synth.motion).
TRUTHS = ("coordinated", "noncoordinated", "joint-space")


class SynthError(MocapikError):
    """The synthetic dataset cannot be written as asked."""


# What a synthetic static trial holds: the zero posture; seated as a wheelchair user or a
# lab's chair keeps a subject (torso leaning forward, upper arm forward, elbow at 75 degrees,
# head down); or the T-pose many labs calibrate in (the arm abducted 90 degrees, straight).
STATIC_POSTURES_DEG: dict[str, dict[str, float]] = {
    "zero": {},
    "seated": {"torso_extension": -12.0, "shoulder_flexion": 30.0, "shoulder_abduction": 8.0,
               "elbow_flexion": 75.0, "neck_vertical": -8.0, "head_extension": -15.0},
    "t-pose": {"shoulder_abduction": 90.0},
}


@dataclass(frozen=True)
class SynthOptions:
    """What to generate."""

    subjects: int = 10
    repetitions: int = 3
    seed: int = 0
    truth: Literal["coordinated", "noncoordinated", "joint-space"] = "coordinated"
    artifacts: Literal["none", "realistic"] = "none"
    length_unit: LengthUnit = "in"
    noise: bool = True
    digitising: bool = True  # with noise, the landmarks' digitising error (off: tracker noise)
    exact: bool = False  # every trial by the population-mean W, alpha 1; implies no noise
    format: str = "flock-of-birds"  # the raw files' recording kind (mocapik.synth.formats)
    # The CLI's and the built-in data's defaults are "departing" with a static trial.
    geometry: Geometry = "template"  # or "departing" (mocapik.synth.population)
    static: bool = False  # one static trial per subject, holding the zero posture
    # c3d-markers: each marker slides on its segment by this RMS [m] per radian the segment
    # turns from the zero posture relative to its parent (mocapik.synth.c3d_format.SkinMotion)
    skin_motion_m_per_rad: float = 0.0
    occlusion: float = 0.0  # c3d-markers: the share of marker samples missing at random
    occlusion_run_s: float = 0.0  # their mean run of misses [s] (0: independent samples)
    square_sensors: bool = False  # every bird's frame the transmitter's at the zero posture
    static_posture: Literal["zero", "seated", "t-pose"] = "zero"  # what the static trial holds
    # c3d-markers: "clusters" (4 markers per bird, one per landmark) or Plug-in Gait's labels and
    # places (mocapik.synth.plug_in_gait), with the pelvis's markers or without them
    marker_set: Literal["clusters", "plug-in-gait", "plug-in-gait-no-pelvis"] = "clusters"
    noise_scale: float = 1.0  # the tracker noise, as a multiple of mocapik.synth.sensors'
    variability_scale: float = 1.0  # the weights' and alpha's spread (mocapik.synth.population)

    @property
    def noise_level(self) -> float:
        """The tracker noise's scale: ``noise_scale`` with noise, 0 without."""
        return float(self.noise_scale) if self.noise else 0.0

    @property
    def digitising_sd_m(self) -> float:
        """The landmarks' digitising error [m] per axis: with noise, unless turned off."""
        return DIGITISING_SD_M if self.noise and self.digitising else 0.0

    def __post_init__(self) -> None:
        self._check_numbers()
        if self.subjects < 1 or self.repetitions < 1:
            raise SynthError("--subjects and --repetitions must be at least 1")
        if self.truth not in TRUTHS:
            raise SynthError(f"--truth must be one of {', '.join(TRUTHS)}, got {self.truth!r}")
        if self.geometry not in ("template", "departing"):
            raise SynthError(f"--geometry must be template or departing, got {self.geometry!r}")
        if self.artifacts not in ("none", "realistic"):
            raise SynthError(f"--artifacts must be none or realistic, got {self.artifacts!r}")
        if self.length_unit not in METRES_PER_UNIT:
            raise SynthError(f"--length-unit must be one of {', '.join(METRES_PER_UNIT)}, got "
                             f"{self.length_unit!r}")  # fmt: skip
        if self.format not in KINDS:  # a writer for each (mocapik.synth.formats, tested)
            raise SynthError(f"--format must be one of {', '.join(KINDS)}, got "
                             f"{self.format!r}")  # fmt: skip
        if self.skin_motion_m_per_rad > 0 and self.format != "c3d-markers":
            raise SynthError("--skin-motion moves markers on the skin: it needs --format "
                             f"c3d-markers, not {self.format}")  # fmt: skip
        if self.static_posture not in STATIC_POSTURES_DEG:
            raise SynthError(f"--static-posture must be one of {', '.join(STATIC_POSTURES_DEG)}, "
                             f"got {self.static_posture!r}")  # fmt: skip
        if self.occlusion > 0 and self.format != "c3d-markers":
            raise SynthError("--occlusion hides optical markers: it needs --format c3d-markers, "
                             f"not {self.format}")  # fmt: skip
        if self.marker_set not in MARKER_SETS:
            raise SynthError(f"--marker-set must be one of {', '.join(MARKER_SETS)}, got "
                             f"{self.marker_set!r}")  # fmt: skip
        if self.marker_set != "clusters" and self.format != "c3d-markers":
            raise SynthError(f"--marker-set {self.marker_set} names optical markers: it needs "
                             f"--format c3d-markers, not {self.format}")  # fmt: skip
        if self.format.startswith("c3d") and self.artifacts != "none":
            raise SynthError("--artifacts realistic writes a tracker's artifacts (hemisphere "
                             f"flips, wrapping, clock jitter); with --format {self.format} use "
                             "--artifacts none")  # fmt: skip

    def _check_numbers(self) -> None:
        """The real-valued options: finite and in range."""
        if not (np.isfinite(self.skin_motion_m_per_rad) and self.skin_motion_m_per_rad >= 0):
            raise SynthError("--skin-motion must be a finite number of mm per rad >= 0, got "
                             f"{self.skin_motion_m_per_rad * 1000.0}")  # fmt: skip
        if not (np.isfinite(self.noise_scale) and self.noise_scale >= 0.0):
            raise SynthError(f"the noise scale must be a finite number >= 0, got "
                             f"{self.noise_scale}")  # fmt: skip
        if not (np.isfinite(self.variability_scale) and self.variability_scale >= 0.0):
            raise SynthError(f"the variability scale must be a finite number >= 0, got "
                             f"{self.variability_scale}")  # fmt: skip
        if not (np.isfinite(self.occlusion) and 0.0 <= self.occlusion < 1.0):
            raise SynthError(f"--occlusion must be a share in [0, 1), got {self.occlusion}")
        if not (np.isfinite(self.occlusion_run_s) and 0.0 <= self.occlusion_run_s <= 10.0):
            raise SynthError("--occlusion-run must be a number of seconds in [0, 10], got "
                             f"{self.occlusion_run_s}")  # fmt: skip
        if self.occlusion_run_s > 0 and self.occlusion == 0:
            raise SynthError("--occlusion-run sets how long an occlusion lasts: give "
                             "--occlusion, the share of samples missing, too")  # fmt: skip
