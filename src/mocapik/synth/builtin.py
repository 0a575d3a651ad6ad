"""The built-in synthetic dataset: `mocapik synth`'s defaults, generated once into a cache.

The cache folder is ``$MOCAPIK_CACHE`` if set, else ``$XDG_CACHE_HOME/mocapik`` or
``~/.cache/mocapik``; the dataset's folder name carries the package version, a fingerprint
of the package's source (:func:`source_fingerprint`: a generator changed between releases must
not be served from a cache written by the old one) and the options, so new code regenerates it
and the folders older code wrote for the same options are removed. Generation writes under a
temporary name and renames, so two processes racing to create it both end with a complete
dataset.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING

from mocapik import __version__
from mocapik.synth.options import SynthError, SynthOptions

if TYPE_CHECKING:
    from mocapik.synth.dataset import SyntheticDataset

BUILTIN_OPTIONS = SynthOptions(geometry="departing", static=True)


def generate(options: SynthOptions) -> SyntheticDataset:
    """:func:`mocapik.synth.dataset.generate`, loaded only when the dataset is generated."""
    from mocapik.synth.dataset import generate as generate_dataset

    return generate_dataset(options)


def write_dataset(ds: SyntheticDataset, out: Path, *,
                  progress: Callable[[int, int], None] | None = None) -> Path:  # fmt: skip
    """:func:`mocapik.synth.dataset.write_dataset`, loaded only when the dataset is written."""
    from mocapik.synth.dataset import write_dataset as write

    return write(ds, out, progress=progress)


def cache_dir() -> Path:
    """Where mocapik keeps generated data."""
    if "MOCAPIK_CACHE" in os.environ:
        return Path(os.environ["MOCAPIK_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "mocapik"


@cache
def source_fingerprint() -> str:
    """12 hex digits of the package's code hash (its version and every source file)."""
    from mocapik.pipeline.cache import code_hash

    return code_hash()[:12]


def builtin_dataset(options: SynthOptions = BUILTIN_OPTIONS,
                    progress: Callable[[int, int], None] | None = None) -> Path:  # fmt: skip
    """Path of the built-in dataset, generating it on first use.

    ``progress(done, total)``: (0, 0) when generation starts, then the trials written.
    """
    what = (f"{options.truth}-seed{options.seed}-n{options.subjects}-{options.geometry}"
            f"{'-static' if options.static else ''}{'' if options.digitising else '-nodig'}")
    path = cache_dir() / f"builtin-{__version__}-{source_fingerprint()}-{what}"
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
    for stale in cache_dir().glob(f"builtin-*-{what}"):  # what older code wrote: unusable
        if stale != path and stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
    return path
