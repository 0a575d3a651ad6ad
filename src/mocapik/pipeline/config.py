"""Pipeline parameters: ``pipeline/default.toml``, a ``--config FILE`` and ``--set key=value``.

Every stage reads its own table. Unknown tables or keys, and values of the wrong type, are
errors naming the key, so a typo never silently runs the defaults.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mocapik.errors import MocapikError
from mocapik.limits import limits_deg
from mocapik.resources import default_pipeline_config

if TYPE_CHECKING:  # the stages' modules are heavy; imported when parameters are built
    from mocapik.design_bins import DesignBins
    from mocapik.engine.params import EngineParams
    from mocapik.ingest.cleaning import CleaningParams
    from mocapik.reconstruct.params import ReconstructParams
    from mocapik.verdict_params import VerdictParams
    from mocapik.weights import WeightsParams

Config = dict[str, dict[str, Any]]


class ConfigError(MocapikError):
    """A parameter file or ``--set`` is malformed or names an unknown key."""


def parse_value(text: str) -> Any:
    """A ``--set`` value as TOML (number, bool, string, array); bare words are strings."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(config: Config, overrides: list[str]) -> Config:
    """``config`` with each ``stage.key=value`` applied (a new dict)."""
    out = copy.deepcopy(config)
    for item in overrides:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise ConfigError(f"--set {item!r}: expected stage.key=value, e.g. simulate.alpha=0.5")
        path, text = item.split("=", 1)
        stage, key = path.strip().split(".", 1)
        if stage not in out:
            raise ConfigError(f"--set {item!r}: unknown table [{stage}]; expected one of "
                              f"{', '.join(out)}")  # fmt: skip
        if key not in out[stage]:
            raise ConfigError(f"--set {item!r}: [{stage}] has no key {key!r}; expected one of "
                              f"{', '.join(out[stage])}")  # fmt: skip
        out[stage][key] = _typed(out[stage][key], parse_value(text.strip()),
                                 f"--set {item!r}: [{stage}].{key}", f"{stage}.{key}")  # fmt: skip
    return out


# The allowed range of every numeric parameter, [low, high] (None: unbounded); a number
# outside it, or not finite, is refused before any work. Lists: every element.
RANGES: dict[str, tuple[float | None, float | None]] = {
    "ingest.max_gap_s": (0.0, 10.0), "ingest.cutoff_hz": (0.0, None),
    "ingest.filter_order": (1, 10), "ingest.min_samples": (10, None),
    "ingest.onset_fraction": (0.001, 0.5), "ingest.max_target_miss_m": (0.001, 10.0),
    "reconstruct.orientation_weight": (0.0, None),
    "reconstruct.orientation_weight_markers": (0.0, None),
    "reconstruct.axis_length_m": (0.001, 1.0),
    "reconstruct.first_iterations": (1, None), "reconstruct.max_iterations": (1, None),
    "reconstruct.tolerance_rad": (1e-12, 0.1), "reconstruct.calibration_stride": (1, None),
    "reconstruct.prior_weight": (0.0, None), "reconstruct.prior_joint_weights": (0.0, None),
    "reconstruct.max_residual_mm": (0.1, None),
    "weights.exponent": (0.01, 10.0), "weights.fixed": (1e-6, None),
    "simulate.alpha": (0.0, 100.0), "simulate.gain_manual_per_s": (0.0, None),
    "simulate.gain_visual_per_s": (0.0, None), "simulate.substeps": (1, 1000),
    "simulate.k": (1e-6, None), "simulate.manip_threshold_manual": (0.0, None),
    "simulate.lambda_max_manual": (0.0, None), "simulate.manip_threshold_visual": (0.0, None),
    "simulate.lambda_max_visual": (0.0, None), "simulate.max_error_m": (1e-6, None),
    "simulate.max_error_image": (1e-6, None), "simulate.max_joint_speed_rad_s": (1e-3, None),
    "simulate.tolerance_m": (1e-9, None), "simulate.tolerance_image": (1e-9, None),
    "simulate.limit_passes": (0, 100),
    "statistics.eccentricity_bins_deg": (-180.0, 180.0), "statistics.distance_bins_cm": (0.0, None),
    "verdict.alpha": (1e-6, 0.5), "verdict.margin": (0.0, 0.9),
}  # fmt: skip


def _typed(current: Any, value: Any, where: str, key: str = "") -> Any:
    """``value`` if it has the type of the default ``current`` and lies in its range.

    An int is taken for a float; the range is the key's in :data:`RANGES`.
    """
    value = _of_type(current, value, where)
    low, high = RANGES.get(key, (None, None))
    for v in value if isinstance(value, list) else [value]:
        _in_range(v, low, high, where)
    return value


def _of_type(current: Any, value: Any, where: str) -> Any:
    if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(current, list) and isinstance(value, list):
        value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                 for v in value]  # fmt: skip
        wrong_length = bool(current) and len(value) != len(current)  # [] takes any length
        if any(type(v) is not float for v in value) or wrong_length:
            size = f"{len(current)} " if current else ""
            raise ConfigError(f"{where} must be a list of {size}numbers, got {value!r}")
        return value
    if type(value) is not type(current):
        raise ConfigError(f"{where} must be {type(current).__name__}, got {type(value).__name__}")
    return value


def _in_range(v: Any, low: float | None, high: float | None, where: str) -> None:
    if isinstance(v, float) and not math.isfinite(v):
        raise ConfigError(f"{where} must be a finite number, got {v}")
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return
    if (low is not None and v < low) or (high is not None and v > high):
        span = f"{low if low is not None else '-inf'}..{high if high is not None else 'inf'}"
        raise ConfigError(f"{where} must be within {span}, got {v}")


def merge_file(config: Config, path: Path) -> Config:
    """``config`` updated by the tables of a TOML file (same checks as ``--set``)."""
    try:
        doc = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the parameter file: {exc}") from None
    items = []
    for stage, table in doc.items():
        if not isinstance(table, dict):
            raise ConfigError(f"{path}: top-level key {stage!r} must be a table like [simulate]")
        for key, value in table.items():
            items.append((stage, key, value))
    out = copy.deepcopy(config)
    for stage, key, value in items:
        if stage not in out or key not in out[stage]:
            raise ConfigError(f"{path}: unknown parameter [{stage}].{key}")
        if (stage, key) == ("reconstruct", "limits") and str(value).endswith(".toml"):
            value = str(Path(path).parent / value)  # a file beside the parameter file
        out[stage][key] = _typed(out[stage][key], value, f"{path}: [{stage}].{key}",
                                 f"{stage}.{key}")  # fmt: skip
    return out


def load_config(
    config_file: Path | None = None, overrides: list[str] | None = None, *, validate: bool = True
) -> Config:
    """Defaults, then the file, then the overrides; checked by building every stage's params.

    Names and types are always checked; ``validate=False`` leaves the value checks (which
    import every stage) to the first stage that runs.
    """
    config: Config = default_pipeline_config()
    if config_file is not None:
        config = merge_file(config, config_file)
    config = apply_overrides(config, overrides or [])
    # The limits a name or file stands for, in the config itself: a cache key over the config
    # changes when the file does, and provenance.json records the values used.
    config["reconstruct"]["limits_deg"] = limits_deg(str(config["reconstruct"]["limits"])).tolist()
    if validate:
        stage_params(config)
    return config


def check_for_dataset(config: Config, sampling_hz: float,
                      time_step: Callable[[], tuple[str, float] | None] | None = None,
                      ) -> None:  # fmt: skip
    """The checks that need the dataset: the low-pass cut-off below its Nyquist frequency.

    ``time_step``: (a raw file, its time step [s]), looked at before the cut-off is blamed: a
    rate declared far off the file's stamps is named first, as the cause.

    Raises:
        ConfigError: naming the key, the dataset's rate and what to choose instead.
    """
    cutoff = float(config["ingest"]["cutoff_hz"])
    nyquist = 0.5 * sampling_hz
    seen = time_step() if cutoff >= nyquist and time_step is not None else None
    if seen is not None and not (1.0 / 3.0 <= seen[1] * sampling_hz <= 3.0):
        raise ConfigError(f"dataset.toml [tracker].sampling_hz = {sampling_hz:g} means samples "
                          f"{1.0 / sampling_hz:g} s apart, but the time stamps of {seen[0]} are "
                          f"{seen[1]:.6g} s apart ({1.0 / seen[1]:.4g} Hz): check "
                          "[tracker].sampling_hz")
    if cutoff >= nyquist:
        raise ConfigError(f"ingest.cutoff_hz = {cutoff:g} Hz is not below this dataset's "
                          f"Nyquist frequency {nyquist:g} Hz ([tracker].sampling_hz = "
                          f"{sampling_hz:g}): choose a lower cut-off, or 0 for no filter")


@dataclasses.dataclass(frozen=True)
class StageParams:
    """Every stage's parameters, typed."""

    ingest: CleaningParams
    reconstruct: ReconstructParams
    weights: WeightsParams
    simulate: EngineParams
    statistics: DesignBins
    verdict: VerdictParams


def stage_params(config: Config) -> StageParams:
    """Typed parameters from a config (raises ConfigError with the stage named)."""
    from mocapik.design_bins import DesignBins
    from mocapik.engine.params import EngineParams
    from mocapik.ingest.cleaning import CleaningParams
    from mocapik.reconstruct.params import ReconstructParams
    from mocapik.verdict_params import VerdictParams
    from mocapik.weights import WeightsParams

    try:
        weights = dict(config["weights"])
        weights["fixed"] = tuple(float(v) for v in weights["fixed"])
        recon = dict(config["reconstruct"])
        recon["prior_joint_weights"] = tuple(float(v) for v in recon["prior_joint_weights"])
        table = recon.get("limits_deg") or limits_deg(str(recon["limits"])).tolist()
        recon["limits_deg"] = tuple((float(lo), float(hi)) for lo, hi in table)
        return StageParams(
            ingest=CleaningParams(**config["ingest"]),
            reconstruct=ReconstructParams(**recon),
            weights=WeightsParams(**weights),
            simulate=EngineParams.from_config(config["simulate"]),
            statistics=DesignBins(**{k: tuple(float(v) for v in vs)
                                     for k, vs in config["statistics"].items()}),
            verdict=VerdictParams(**config["verdict"]),
        )
    except (TypeError, ValueError, MocapikError) as exc:
        raise ConfigError(f"invalid parameters: {exc}") from None
