"""Synthetic subjects with a known truth (``mocapik synth``).

:class:`SynthOptions` imports nothing of the generator; ``generate`` and ``write_dataset`` load
it when first asked for (a cached run of the built-in dataset needs neither).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mocapik.synth.options import SynthError, SynthOptions

if TYPE_CHECKING:
    from mocapik.synth.dataset import generate, write_dataset

__all__ = ["SynthError", "SynthOptions", "generate", "write_dataset"]


def __getattr__(name: str) -> object:
    if name in ("generate", "write_dataset"):
        from mocapik.synth import dataset

        return getattr(dataset, name)
    raise AttributeError(f"module 'mocapik.synth' has no attribute {name!r}")
