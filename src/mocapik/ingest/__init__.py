"""Stage 1, ingest: dataset directory -> validated, cleaned trials with landmark paths in L.

Names are imported on first use, so reading dataset.toml (``mocapik.ingest.metadata``) does
not pay for scipy.signal.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from mocapik.ingest.load import (
        IngestedTrial,
        IngestManifest,
        IngestResult,
        ingest,
        ingest_to_folder,
    )
    from mocapik.ingest.problems import IngestError, Problem, quarantine_frame
    from mocapik.ingest.raw import CleaningParams, TrialError

_WHERE = {
    "IngestedTrial": "load", "IngestResult": "load", "ingest": "load",
    "IngestManifest": "load", "ingest_to_folder": "load",
    "IngestError": "problems", "Problem": "problems", "quarantine_frame": "problems",
    "CleaningParams": "raw", "TrialError": "raw",
}  # fmt: skip

__all__ = [
    "CleaningParams",
    "IngestError",
    "IngestManifest",
    "IngestResult",
    "IngestedTrial",
    "Problem",
    "TrialError",
    "ingest",
    "ingest_to_folder",
    "quarantine_frame",
]


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f"mocapik.ingest.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'mocapik.ingest' has no attribute {name!r}")
