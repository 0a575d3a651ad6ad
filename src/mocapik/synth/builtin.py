"""The built-in synthetic dataset: `mocapik synth`'s defaults, generated once into a cache.

The cache folder is ``$MOCAPIK_CACHE`` if set, else ``$XDG_CACHE_HOME/mocapik`` or
``~/.cache/mocapik``; the dataset's folder name carries the package version and the seed, so
a new version regenerates it. Generation writes under a temporary name and renames, so two
processes racing to create it both end with a complete dataset.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from mocapik import __version__
from mocapik.synth.dataset import SynthError, SynthOptions, generate, write_dataset

BUILTIN_OPTIONS = SynthOptions(geometry="departing", static=True)


def cache_dir() -> Path:
    """Where mocapik keeps generated data."""
    if "MOCAPIK_CACHE" in os.environ:
        return Path(os.environ["MOCAPIK_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mocapik"


def builtin_dataset(options: SynthOptions = BUILTIN_OPTIONS,
                    progress: Callable[[int, int], None] | None = None) -> Path:  # fmt: skip
    """Path of the built-in dataset, generating it on first use.

    ``progress(done, total)``: (0, 0) when generation starts, then the trials written.
    """
    name = (f"builtin-{__version__}-{options.truth}-seed{options.seed}-n{options.subjects}"
            f"-{options.geometry}{'-static' if options.static else ''}")
    path = cache_dir() / name
    if (path / "dataset.toml").is_file():
        return path
    if progress is not None:
        progress(0, 0)
    try:
        write_dataset(generate(options), path, progress=progress)
    except (SynthError, OSError):
        # Losing a race to another process is fine once its complete dataset is in place.
        if not (path / "dataset.toml").is_file():
            raise
    return path
