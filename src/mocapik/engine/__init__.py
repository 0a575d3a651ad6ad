"""Differential inverse kinematics: weighted pseudo-inverse, null space, CLIK integration.

- :mod:`~mocapik.engine.pinv`: Eq. 5 and its damped variant, the null-space projector.
- :mod:`~mocapik.engine.laws`: the manual, visual and coordinated (Eq. 9) joint-velocity laws.
- :mod:`~mocapik.engine.params`: the engine's parameters and trial flags.
- :mod:`~mocapik.engine.reference`: the simulation in plain numpy (the test reference).
- :mod:`~mocapik.engine.kernel`: the same simulation compiled with numba (what runs).
- :mod:`~mocapik.engine.integrate`: ``simulate``, the kernel's driver.

The package imports nothing itself: the compiled parts load (numba) only where they are used.
"""
