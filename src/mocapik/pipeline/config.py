"""Pipeline parameters: ``pipeline/default.toml``, a ``--config FILE`` and ``--set key=value``.

Every stage reads its own table. Unknown tables or keys, and values of the wrong type, are
errors naming the key, so a typo never silently runs the defaults.
"""

from __future__ import annotations

import copy
import dataclasses
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mocapik.errors import MocapikError
from mocapik.resources import default_pipeline_config

if TYPE_CHECKING:  # the stages' modules are heavy; imported when parameters are built
    from mocapik.engine.params import EngineParams
    from mocapik.ingest.cleaning import CleaningParams
    from mocapik.reconstruct.params import ReconstructParams
    from mocapik.weights import WeightsParams

Config = dict[str, dict[str, Any]]


class ConfigError(MocapikError):
    """A parameter file or ``--set`` is malformed or names an unknown key."""


def _parse_value(text: str) -> Any:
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
        out[stage][key] = _typed(out[stage][key], _parse_value(text.strip()),
                                 f"--set {item!r}: [{stage}].{key}")  # fmt: skip
    return out


def _typed(current: Any, value: Any, where: str) -> Any:
    """``value`` if it has the type of the default ``current`` (an int is taken for a float)."""
    if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if type(value) is not type(current):
        raise ConfigError(f"{where} must be {type(current).__name__}, got {type(value).__name__}")
    return value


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
        out[stage][key] = _typed(out[stage][key], value, f"{path}: [{stage}].{key}")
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
    if validate:
        stage_params(config)
    return config


@dataclasses.dataclass(frozen=True)
class StageParams:
    """Every stage's parameters, typed."""

    ingest: CleaningParams
    reconstruct: ReconstructParams
    weights: WeightsParams
    simulate: EngineParams


def stage_params(config: Config) -> StageParams:
    """Typed parameters from a config (raises ConfigError with the stage named)."""
    from mocapik.engine.params import EngineParams
    from mocapik.ingest.cleaning import CleaningParams
    from mocapik.reconstruct.params import ReconstructParams
    from mocapik.weights import WeightsParams

    try:
        weights = dict(config["weights"])
        weights["fixed"] = tuple(float(v) for v in weights["fixed"])
        recon = dict(config["reconstruct"])
        recon["prior_joint_weights"] = tuple(float(v) for v in recon["prior_joint_weights"])
        return StageParams(
            ingest=CleaningParams(**config["ingest"]),
            reconstruct=ReconstructParams(**recon),
            weights=WeightsParams(**weights),
            simulate=EngineParams.from_config(config["simulate"]),
        )
    except (TypeError, ValueError, MocapikError) as exc:
        raise ConfigError(f"invalid parameters: {exc}") from None
