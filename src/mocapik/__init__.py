"""mocapik: head-hand coordination in seated reaches by differential inverse kinematics."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from mocapik.errors import MocapikError

__version__ = "0.1.0"
__all__ = ["MocapikError", "__version__", "run"]

if TYPE_CHECKING:
    from mocapik.pipeline.runner import RunResult


def run(*args: Any, **kwargs: Any) -> RunResult:
    """Run the whole pipeline; see :func:`mocapik.api.run` (imported on first use)."""
    from mocapik.api import run as _run

    return _run(*args, **kwargs)
