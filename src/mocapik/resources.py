"""Files the installed package needs at run time: default parameters and the data schema.

In a wheel they live in ``mocapik/_resources/`` (copied there from the repository's
``pipeline/`` and ``data_schema/`` at build time); in a source checkout they are read from the
repository itself, so there is one copy of each.
"""

from __future__ import annotations

import json
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from mocapik.errors import MocapikError

_REPO_ROOT = Path(__file__).resolve().parents[2]


class ResourceError(MocapikError):
    """A packaged resource is missing: a broken installation."""


def resource_path(folder: str, name: str) -> Path:
    """Path of ``folder/name`` (``folder`` is ``pipeline`` or ``data_schema``)."""
    packaged = resources.files("mocapik").joinpath("_resources", folder, name)
    if packaged.is_file():
        return Path(str(packaged))
    in_checkout = _REPO_ROOT / folder / name
    if in_checkout.is_file():
        return in_checkout
    raise ResourceError(
        f"mocapik cannot find its resource {folder}/{name} (looked in {packaged} and "
        f"{in_checkout}); reinstall mocapik"
    )


def default_pipeline_config() -> dict[str, Any]:
    """The parsed ``pipeline/default.toml``."""
    with resource_path("pipeline", "default.toml").open("rb") as fh:
        return tomllib.load(fh)


def contract_schema() -> dict[str, Any]:
    """The parsed ``data_schema/contract.json`` (the data contract, machine-readable)."""
    return dict(json.loads(resource_path("data_schema", "contract.json").read_text("utf-8")))
