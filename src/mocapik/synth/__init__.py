"""Synthetic subjects with a known truth (``mocapik synth``)."""

from mocapik.synth.dataset import SynthError, SynthOptions, generate, write_dataset

__all__ = ["SynthError", "SynthOptions", "generate", "write_dataset"]
