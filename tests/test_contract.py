"""The package agrees with data_schema/ and pipeline/default.toml, and finds them installed."""

import dataclasses

from mocapik.engine.params import EngineParams
from mocapik.joints import JOINT_IDS, JOINT_NAMES, LANDMARKS
from mocapik.resources import contract_schema, default_pipeline_config


def test_joint_table_matches_schema() -> None:
    schema = contract_schema()
    assert [j["id"] for j in schema["joints"]] == list(JOINT_IDS)
    assert [j["name"] for j in schema["joints"]] == list(JOINT_NAMES)
    assert schema["landmarks"] == list(LANDMARKS)
    assert schema["outputs"]["columns"]["data/simulated.parquet"][4:] == list(JOINT_NAMES)


def test_engine_defaults_are_the_pipeline_defaults() -> None:
    table = default_pipeline_config()["simulate"]
    assert EngineParams.from_config(table) == EngineParams()
    assert set(table) == {f.name for f in dataclasses.fields(EngineParams)}


def test_unknown_simulate_key_is_named() -> None:
    import pytest

    from mocapik.engine.params import EngineError

    with pytest.raises(
        EngineError, match="unknown \\[simulate\\] key\\(s\\) gain; expected any of"
    ):
        EngineParams.from_config({"gain": 3.0})


def test_the_recording_kinds_are_the_schemas() -> None:
    from mocapik.ingest.metadata import METRES_PER_UNIT, TRACKER_KINDS
    from mocapik.ingest.reader import RAW_COLUMNS
    from mocapik.ingest.trackers import NDI, TRAKSTAR

    schema = contract_schema()["dataset"]
    required = schema["dataset_toml"]["required"]
    assert required["tracker.kind"] == list(TRACKER_KINDS)
    assert required["units.length"] == list(METRES_PER_UNIT)
    kinds = schema["raw_kinds"]
    assert list(kinds) == list(TRACKER_KINDS)
    assert kinds["flock-of-birds"]["header"] == list(RAW_COLUMNS)
    assert kinds["trakstar"]["header"] == list(TRAKSTAR)
    assert kinds["ndi"]["header"] == list(NDI)


def test_one_list_of_recording_kinds() -> None:
    from mocapik.ingest.kinds import KINDS
    from mocapik.ingest.metadata import INCLUDING_TABLES, MARKER_KINDS, TRACKER_KINDS
    from mocapik.synth.formats import FORMATS

    assert list(TRACKER_KINDS) == list(KINDS) == list(FORMATS)
    assert set(contract_schema()["dataset"]["raw_kinds"]) == set(KINDS)
    assert MARKER_KINDS == {"c3d-markers": "markers", "c3d-segments": "segments"}
    assert set(INCLUDING_TABLES) == {k.table for k in KINDS.values() if k.table}
    for kind in KINDS.values():  # a text kind reads text; a per-subject kind its subject's files
        assert (kind.read_text is None) == kind.per_subject, kind.name
        assert (kind.table is None) == (kind.parse_table is None), kind.name
