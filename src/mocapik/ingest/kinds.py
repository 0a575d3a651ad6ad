"""The recording kinds mocapik reads: one entry each, the one list the rest takes them from.

A kind says what its dataset.toml table holds (if it has one of its own), and how a file
becomes records (:data:`mocapik.ingest.records.RECORD_COLUMNS`): a text kind reads a file's
text; a per-subject kind (optical markers, segment poses) reads a file into a trial and builds,
per subject, the reference through which that subject's files become records. The common
modules ask :func:`recording_kind`; none names a kind. Layers point one way: records and spec
<- the kinds' modules <- this registry <- reader, metadata and load.

Adding a kind: a module with its reader (and its table's parser or its reference, if it has
them), an entry in :data:`KINDS`, and its writer in :mod:`mocapik.synth.formats` (a test holds
synth's list, the contract's and this one together).

The kinds' modules are imported when a kind is first used, not with this registry: reading a
Flock-of-Birds dataset's dataset.toml imports neither ezc3d nor numba.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mocapik.ingest.spec import DatasetSpec

FloatArray = NDArray[np.float64]
# (the file's text, the dataset, a static trial?) -> (records, notes)
TextReader = Callable[[str, DatasetSpec, bool], tuple[FloatArray, list[str]]]


@dataclass(frozen=True)
class RecordingKind:
    """One kind of raw file ([tracker].kind).

    Attributes:
        name: its [tracker].kind.
        holds: what its files hold, in a line (docs, help texts).
        read_text: a text kind's reader (None for the per-subject kinds).
        table: the dataset.toml table of its own (``markers``, ``segments``, ``table``) or None.
        parse_table: that table's parser (dict -> its typed spec; raises a MocapikError).
        read_file: a per-subject kind's reader of one file into a trial.
        reference: a per-subject kind's reference of one subject, from a trial.
        gap_hint: what a gap of a bird means for this kind, ``{segment}`` its segment and
            ``{pelvis}`` the pelvis markers' part, if any (the message of a gap too long to
            fill), or "".
    """

    name: str
    holds: str
    read_text: TextReader | None = None
    table: str | None = None
    parse_table: Callable[[Any], Any] | None = None
    read_file: Callable[[Path, Any], Any] | None = None
    reference: Callable[..., Any] | None = None
    gap_hint: str = ""

    @property
    def per_subject(self) -> bool:
        """Its files become records through each subject's reference: no [birds] table."""
        return self.reference is not None


def _flock_of_birds(text: str, spec: DatasetSpec, still: bool) -> tuple[FloatArray, list[str]]:
    from mocapik.ingest.flock_of_birds import read_flock_of_birds

    return read_flock_of_birds(text, spec, still)


def _polhemus(text: str, spec: DatasetSpec, still: bool) -> tuple[FloatArray, list[str]]:
    from mocapik.ingest.trackers import read_polhemus

    return read_polhemus(text, spec, still)


def _long_log(text: str, spec: DatasetSpec, still: bool) -> tuple[FloatArray, list[str]]:
    from mocapik.ingest.trackers import read_long_log

    return read_long_log(text, spec, still)


def _tracker_table(text: str, spec: DatasetSpec, still: bool) -> tuple[FloatArray, list[str]]:
    from mocapik.ingest.tracker_table import read_table

    return read_table(text, spec, still)


def _table_spec(table: Any) -> Any:
    from mocapik.ingest.tracker_table import table_spec

    return table_spec(table)


def _marker_spec(table: Any) -> Any:
    from mocapik.ingest.markers import marker_spec

    return marker_spec(table)


def _segment_spec(table: Any) -> Any:
    from mocapik.ingest.segments import segment_spec

    return segment_spec(table)


def _marker_file(path: Path, table: Any) -> Any:
    from mocapik.ingest.markers import read_marker_file

    return read_marker_file(path, table.point_units)


def _segment_file(path: Path, table: Any) -> Any:
    from mocapik.ingest.segments import read_segment_file

    return read_segment_file(path, table.point_units)


def _marker_reference(*args: Any) -> Any:
    from mocapik.ingest.markers import reference_model

    return reference_model(*args)


def _segment_reference(*args: Any) -> Any:
    from mocapik.ingest.segments import segment_reference

    return segment_reference(*args)


KINDS: dict[str, RecordingKind] = {kind.name: kind for kind in (
    RecordingKind("flock-of-birds", "one row per bird sample: position and azimuth, elevation, "
                  "roll", _flock_of_birds),
    RecordingKind("polhemus-liberty", "Polhemus PDI / Liberty logs: one row per time, "
                  "quaternions and positions side by side", _polhemus),
    RecordingKind("trakstar", "trakSTAR / driveBAY logs: one row per sensor sample, ms and "
                  "ZYX angles", _long_log),
    RecordingKind("ndi", "NDI Aurora / Polaris logs: one row per tool sample, quaternions",
                  _long_log),
    RecordingKind("tracker-table", "any other tracker table, described by dataset.toml's "
                  "[table]", _tracker_table, "table", _table_spec),
    RecordingKind("c3d-markers", "optical markers in C3D or TRC: clusters as virtual birds "
                  "([markers])", None, "markers", _marker_spec, _marker_file, _marker_reference,
                  "the {segment} cluster: none of its markers seen, or fewer than 3 for over "
                  "0.5 s{pelvis}"),
    RecordingKind("c3d-segments", "segment poses in C3D's ROTATION group ([segments])", None,
                  "segments", _segment_spec, _segment_file, _segment_reference),
)}  # fmt: skip


def recording_kind(name: str) -> RecordingKind:
    """The kind of that [tracker].kind.

    Raises:
        KeyError: not a kind mocapik reads (dataset.toml's check names the valid ones first).
    """
    return KINDS[name]
