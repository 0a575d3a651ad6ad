"""Stage 1, ingest: dataset directory -> validated, cleaned trials with landmark paths in L."""

from mocapik.ingest.load import IngestedTrial, IngestResult, ingest
from mocapik.ingest.problems import IngestError, Problem, quarantine_frame
from mocapik.ingest.raw import CleaningParams, TrialError

__all__ = [
    "CleaningParams",
    "IngestError",
    "IngestResult",
    "IngestedTrial",
    "Problem",
    "TrialError",
    "ingest",
    "quarantine_frame",
]
