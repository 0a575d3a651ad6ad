"""Differential inverse kinematics: weighted pseudo-inverse, null space, CLIK integration.

- :mod:`~mocapik.engine.pinv`: Eq. 5 and its damped variant, the null-space projector.
- :mod:`~mocapik.engine.laws`: the manual, visual and coordinated (Eq. 9) joint-velocity laws.
- :mod:`~mocapik.engine.params`: the engine's parameters and trial flags.
- :mod:`~mocapik.engine.reference`: the simulation in plain numpy (the test reference).
- :mod:`~mocapik.engine.kernel`: the same simulation compiled with numba (what runs).
- :mod:`~mocapik.engine.integrate`: :func:`simulate`, the kernel's driver (imported on first use).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from mocapik.engine.params import MODELS, EngineParams, Flag, SimulationBatch, SimulationResult

if TYPE_CHECKING:
    from mocapik.engine.integrate import simulate

__all__ = ["MODELS", "EngineParams", "Flag", "SimulationBatch", "SimulationResult", "simulate"]


def __getattr__(name: str) -> Any:
    # The compiled kernel (numba, 0.25 s to import) only when a simulation is asked for.
    if name == "simulate":
        from mocapik.engine.integrate import simulate

        return simulate
    raise AttributeError(f"module 'mocapik.engine' has no attribute {name!r}")
