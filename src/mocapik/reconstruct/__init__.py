"""Stage 2, reconstruct: joint angles per sample by least-squares inverse kinematics.

The solver (numba) is imported on first use of :func:`reconstruct` and its kin, so that the
parameters can be read without it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from mocapik.reconstruct.params import ReconstructParams

if TYPE_CHECKING:
    from mocapik.reconstruct.solve import Reconstruction, joint_angle_frame, reconstruct

__all__ = ["ReconstructParams", "Reconstruction", "joint_angle_frame", "reconstruct"]
_LAZY = ("Reconstruction", "joint_angle_frame", "reconstruct")


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        from mocapik.reconstruct import solve

        return getattr(solve, name)
    raise AttributeError(f"module 'mocapik.reconstruct' has no attribute {name!r}")
