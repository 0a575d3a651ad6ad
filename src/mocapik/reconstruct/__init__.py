"""Stage 2, reconstruct: joint angles per sample by least-squares inverse kinematics.

- :mod:`~mocapik.reconstruct.params`: the stage's parameters.
- :mod:`~mocapik.reconstruct.solve`: ``reconstruct``, the two-pass fit of a subject's trials.
- :mod:`~mocapik.reconstruct.kernel`: the compiled least-squares kernel (numba).

The package imports nothing itself: the solver loads only where it is used.
"""
