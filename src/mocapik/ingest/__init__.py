"""Stage 1, ingest: dataset directory -> validated, cleaned trials with landmark paths in L.

- :mod:`~mocapik.ingest.metadata`: dataset.toml and the tables, validated.
- :mod:`~mocapik.ingest.reader`: one raw tracker file to numbers.
- :mod:`~mocapik.ingest.cleaning`: repair and resampling of one trial's records.
- :mod:`~mocapik.ingest.landmarks`: landmark paths, segment lengths, movement window.
- :mod:`~mocapik.ingest.load`: the stage's I/O shell, one task per subject.
"""

from mocapik.ingest.cleaning import CleaningParams, TrialError
from mocapik.ingest.load import (
    IngestedTrial,
    IngestManifest,
    IngestResult,
    ingest,
    ingest_to_folder,
)
from mocapik.ingest.problems import IngestError, Problem, quarantine_frame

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
