"""mocapik: head-hand coordination in seated reaches by differential inverse kinematics."""

from mocapik.errors import MocapikError

__version__ = "0.1.0"
__all__ = ["MocapikError", "__version__"]
