"""Kind ``tracker-table``: any 6-DOF tracker table described by dataset.toml's [table]."""

from __future__ import annotations

import re
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mocapik.ingest.metadata import DatasetSpec, IngestError, read_spec
from mocapik.ingest.problems import Repair
from mocapik.ingest.reader import TrialError, read_records
from mocapik.ingest.tracker_table import TableError, table_spec

N = 40
rng = np.random.default_rng(7)
TURNS = Rotation.random(2 * N, random_state=rng)
POS_MM = rng.uniform(-500.0, 500.0, (2 * N, 3))
TIME_MS = np.repeat(np.arange(N) * 1000.0 / 120.0, 2)
EPOCH_MS = 1.7e12
SENSOR = np.tile([1, 2], N)


def _spec(table: dict[str, object], **kw: object) -> DatasetSpec:
    base = DatasetSpec(root=Path("."), name="t", metres_per_unit=0.001,
                       radians_per_unit=np.pi / 180, length_unit="mm", angle_unit="deg",
                       sampling_hz=120.0, rot_tx_to_L=np.eye(3), pos_tx_in_L_m=np.zeros(3),
                       birds={1: "torso", 2: "head"}, hip_point_m=np.zeros(3),
                       kind="tracker-table", table=table_spec(table))  # fmt: skip
    return replace(base, **kw)  # type: ignore[arg-type]


def _same_rotations(quat_xyzw: np.ndarray, expected: Rotation) -> None:
    angle = (Rotation.from_quat(quat_xyzw).inv() * expected).magnitude()
    assert np.degrees(angle).max() < 1e-6


def _write(path: Path, header: list[str], columns: list[np.ndarray], sep: str = ",",
           preamble: str = "") -> Path:  # fmt: skip
    body = "\n".join(sep.join(f"{v:.17g}" for v in row) for row in np.column_stack(columns))
    path.write_text(preamble + sep.join(header) + "\n" + body + "\n")
    return path


@pytest.mark.parametrize(("order", "convention", "scipy_seq"), [
    ("ZYX", "intrinsic", "ZYX"), ("XYZ", "extrinsic", "xyz"), ("ZXZ", "intrinsic", "ZXZ"),
    ("yxz", "extrinsic", "yxz"),
])  # fmt: skip
def test_euler_angles_in_any_named_order_and_convention_give_the_logged_rotation(
        tmp_path: Path, order: str, convention: str, scipy_seq: str) -> None:  # fmt: skip
    with warnings.catch_warnings():  # gimbal lock: the angles still give the rotation
        warnings.simplefilter("ignore", UserWarning)
        angles = TURNS.as_euler(scipy_seq, degrees=True)
    path = _write(tmp_path / "t.txt", ["t", "id", "px", "py", "pz",
                  "a1", "a2", "a3"], [TIME_MS + EPOCH_MS, SENSOR, POS_MM, angles], sep=";",
                  preamble="Tracker export\nunits: mm, deg\n")  # fmt: skip
    spec = _spec({"layout": "long", "delimiter": ";", "skip_rows": 2, "time": "t",
                  "time_unit": "ms", "sensor": "id", "position": ["px", "py", "pz"],
                  "orientation": "euler", "orientation_columns": ["a1", "a2", "a3"],
                  "euler_order": order, "euler_convention": convention})  # fmt: skip
    rows, notes = read_records(path, spec)
    assert notes == [] and rows.shape == (2 * N, 9)
    np.testing.assert_allclose(rows[:, 0], (TIME_MS + EPOCH_MS) / 1000.0, rtol=1e-15)
    np.testing.assert_array_equal(rows[:, 1], SENSOR)
    np.testing.assert_allclose(rows[:, 2:5], POS_MM / 1000.0, rtol=1e-11)
    _same_rotations(rows[:, 5:], TURNS)


def test_the_trakstar_layout_described_by_a_table_reads_as_the_trakstar_preset(
        tmp_path: Path) -> None:  # fmt: skip
    header = ["time", "sensor", "x", "y", "z", "azimuth", "elevation", "roll", "quality"]
    quality = rng.uniform(0.0, 2.0, 2 * N)
    path = _write(tmp_path / "t.csv", header, [TIME_MS, SENSOR, POS_MM,
                  TURNS.as_euler("ZYX", degrees=True), quality])  # fmt: skip
    table = {"layout": "long", "time": "time", "time_unit": "ms", "position": ["x", "y", "z"],
             "orientation": "euler", "orientation_columns": ["azimuth", "elevation", "roll"],
             "euler_order": "ZYX", "quality": "quality"}  # fmt: skip
    preset, preset_notes = read_records(path, _spec(table, kind="trakstar", max_quality=1.5))
    generic, notes = read_records(path, _spec(table, max_quality=1.5))
    np.testing.assert_allclose(generic[:, :5], preset[:, :5], rtol=1e-15)
    kept = ~np.isnan(preset[:, 5])
    _same_rotations(generic[kept, 5:], Rotation.from_quat(preset[kept, 5:]))
    dropped = int((quality > 1.5).sum())
    assert dropped > 0 and np.isnan(generic[quality > 1.5, 2:]).all()
    assert [n.kind for n in notes] == ["quality_dropped"] and notes[0].number == dropped
    assert [str(n) for n in notes] == [str(n) for n in preset_notes]


@pytest.mark.parametrize(("orientation", "extra"), [
    ("matrix", {"matrix_order": "row"}), ("matrix", {"matrix_order": "column"}),
    ("quaternion", {"quaternion_order": "wxyz"}), ("quaternion", {"quaternion_order": "xyzw"}),
])  # fmt: skip
def test_a_wide_table_of_matrices_or_quaternions_gives_each_sensor_its_pose(
        tmp_path: Path, orientation: str, extra: dict[str, str]) -> None:  # fmt: skip
    names = {"matrix": [f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)],
             "quaternion": list(extra.get("quaternion_order", ""))}[orientation]
    header, columns = ["timestamp_us"], [TIME_MS[::2] * 1000.0]
    for k in (1, 2):
        turn = TURNS[k - 1 :: 2]
        if orientation == "matrix":
            m = turn.as_matrix()
            values = (m if extra["matrix_order"] == "row" else np.swapaxes(m, 1, 2)).reshape(-1, 9)
        else:
            xyzw = turn.as_quat()
            values = xyzw if extra["quaternion_order"] == "xyzw" else xyzw[:, [3, 0, 1, 2]]
        header += [f"S{k} {a}" for a in "XYZ"] + [f"S{k} {n}" for n in names]
        columns += [POS_MM[k - 1 :: 2], values]
    path = _write(tmp_path / "t.tsv", header, columns, sep="\t")
    spec = _spec({"layout": "wide", "delimiter": "\t", "time": "timestamp_us", "time_unit": "us",
                  "position": [f"S{{n}} {a}" for a in "XYZ"], "orientation": orientation,
                  "orientation_columns": [f"S{{n}} {n}" for n in names], **extra})  # fmt: skip
    rows, notes = read_records(path, spec)
    assert notes == [] and rows.shape == (2 * N, 9)
    np.testing.assert_array_equal(rows[:, 1], SENSOR)  # row i: sensor 1's, then sensor 2's
    np.testing.assert_allclose(rows[:, 0], TIME_MS / 1000.0, rtol=1e-15)
    np.testing.assert_allclose(rows[:, 2:5], POS_MM / 1000.0, rtol=1e-11)
    _same_rotations(rows[:, 5:], TURNS)


def test_a_sample_that_is_no_rotation_is_a_dropout_and_noted(tmp_path: Path) -> None:
    m = TURNS.as_matrix().reshape(-1, 9)
    m[3] *= 2.0  # scaled: not a rotation
    m[5] = 0.0  # a blank pose some trackers log when the sensor is lost
    m[7, :3] = m[7, 3:6]  # two equal rows
    path = _write(tmp_path / "t.csv", ["t", "s", "x", "y", "z"] + [f"m{i}" for i in range(9)],
                  [TIME_MS / 1000.0, SENSOR, POS_MM, m])  # fmt: skip
    spec = _spec({"layout": "long", "time": "t", "sensor": "s", "position": ["x", "y", "z"],
                  "orientation": "matrix", "orientation_columns": [f"m{i}" for i in range(9)]})
    rows, notes = read_records(path, spec)
    bad = np.isnan(rows[:, 5:]).any(axis=1)
    assert list(np.flatnonzero(bad)) == [3, 5, 7]
    assert [(n.kind, n.number) for n in notes if isinstance(n, Repair)] == [
        ("no_rotation_dropped", 3)]  # fmt: skip


def test_a_column_the_table_names_but_the_file_lacks_is_named_with_the_header(
        tmp_path: Path) -> None:  # fmt: skip
    path = _write(tmp_path / "t.csv", ["t", "s", "x", "y", "z", "q0", "q1", "q2"],
                  [TIME_MS, SENSOR, POS_MM, TURNS.as_quat()[:, :3]])  # fmt: skip
    spec = _spec({"layout": "long", "time": "t", "sensor": "s", "position": ["x", "y", "z"],
                  "orientation": "quaternion", "orientation_columns": ["q0", "q1", "q2", "q3"]})
    with pytest.raises(TrialError, match=r"no column 'q3' as \[table\] names; the header has "
                                         r"t, s, x, y, z, q0, q1, q2"):  # fmt: skip
        read_records(path, spec)


def test_a_table_read_with_the_wrong_delimiter_names_the_files_own(tmp_path: Path) -> None:
    """A tab-separated log under [table].delimiter ';': the header reads as one column."""
    path = _write(tmp_path / "t.csv", ["t", "s", "x", "y", "z", "q0", "q1", "q2", "q3"],
                  [TIME_MS, SENSOR, POS_MM, TURNS.as_quat()], sep="\t")  # fmt: skip
    spec = _spec({"layout": "long", "time": "t", "sensor": "s", "position": ["x", "y", "z"],
                  "orientation": "quaternion", "orientation_columns": ["q0", "q1", "q2", "q3"],
                  "delimiter": ";"})  # fmt: skip
    with pytest.raises(TrialError, match=r"its fields are separated by '\\t', not ';' as "
                                         r"\[table\].delimiter says; set \[table\].delimiter "
                                         r"to '\\t'"):  # fmt: skip
        read_records(path, spec)


@pytest.mark.parametrize(("table", "message"), [
    (None, "kind tracker-table needs a \\[table\\]"),
    ({"layout": "long", "time": "t", "position": ["x", "y", "z"], "orientation": "euler",
      "orientation_columns": ["a", "b", "c"], "eular_order": "ZYX"}, "unknown key"),
    ({"layout": "tall"}, "\\[table\\].layout 'tall': expected one of long, wide"),
    ({"layout": "long", "time": "t", "position": ["x", "y"], "orientation": "euler"},
     "\\[table\\].position must list 3 column names"),
    ({"layout": "long", "time": "t", "position": ["x", "y", "z"], "orientation": "matrix",
      "orientation_columns": ["a", "b", "c"]}, "orientation_columns must list 9"),
    ({"layout": "long", "time": "t", "position": ["x", "y", "z"], "orientation": "euler",
      "orientation_columns": ["a", "b", "c"], "euler_order": "ZZX"}, "no axis twice"),
    ({"layout": "long", "time": "t", "time_unit": "min", "position": ["x", "y", "z"],
      "orientation": "euler", "orientation_columns": ["a", "b", "c"]}, "time_unit 'min'"),
    ({"layout": "wide", "time": "t", "position": ["x{n}", "y{n}", "z"], "orientation": "euler",
      "orientation_columns": ["a{n}", "b{n}", "c{n}"]}, "'z' does not"),
])  # fmt: skip
def test_a_table_that_cannot_describe_a_log_is_refused_saying_why(
        table: object, message: str) -> None:  # fmt: skip
    with pytest.raises(TableError, match=message):
        table_spec(table)


def test_dataset_toml_checks_its_table_with_the_kind(tmp_path: Path) -> None:
    head = ('name = "t"\nformat_version = 1\n[units]\nlength = "mm"\nangle = "deg"\n'
            '[tracker]\nsampling_hz = 120\nkind = "{kind}"\n[transmitter]\n'
            "rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\ntranslation = [0, 0, 0]\n"
            '[birds]\n1 = "torso"\n')  # fmt: skip
    table = ('[table]\nlayout = "long"\ntime = "t"\nposition = ["x", "y", "z"]\n'
             'orientation = "quaternion"\norientation_columns = ["w", "x", "y", "z"]\n')
    (tmp_path / "dataset.toml").write_text(head.replace("{kind}", "tracker-table") + table)
    spec = read_spec(tmp_path)
    assert spec.table.orientation == "quaternion" and spec.table.quaternion_order == "wxyz"
    (tmp_path / "dataset.toml").write_text(head.replace("{kind}", "trakstar") + table)
    with pytest.raises(IngestError, match="\\[table\\] is for kind 'tracker-table'"):
        read_spec(tmp_path)
    (tmp_path / "dataset.toml").write_text(head.replace("{kind}", "tracker-table"))
    with pytest.raises(IngestError, match="needs a \\[table\\]"):
        read_spec(tmp_path)


def test_the_table_may_live_in_a_file_of_its_own(tmp_path: Path) -> None:
    head = ('name = "t"\nformat_version = 1\n[units]\nlength = "mm"\nangle = "deg"\n'
            '[tracker]\nsampling_hz = 120\nkind = "tracker-table"\n[transmitter]\n'
            "rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\ntranslation = [0, 0, 0]\n"
            '[birds]\n1 = "torso"\n')  # fmt: skip
    (tmp_path / "layout.toml").write_text(  # the keys at the top level
        'layout = "long"\ntime = "t"\ntime_unit = "ms"\nposition = ["x", "y", "z"]\n'
        'orientation = "quaternion"\norientation_columns = ["w", "x", "y", "z"]\n')  # fmt: skip
    (tmp_path / "dataset.toml").write_text(head + '[table]\nfile = "layout.toml"\n'
                                           'time_unit = "us"\n')  # fmt: skip
    spec = read_spec(tmp_path)
    assert spec.table.orientation == "quaternion" and spec.table.time_unit == "us"
    (tmp_path / "dataset.toml").write_text(head + "[table]\nfile = 3\n")
    with pytest.raises(IngestError, match=r"\[table\]\.file must be the path of a TOML file"):
        read_spec(tmp_path)


def test_the_real_polhemus_log_described_by_a_table_reads_as_its_preset() -> None:
    from .test_trackers import POLHEMUS
    from .test_trackers import _spec as preset_spec

    table = table_spec({"layout": "wide", "time": "Time", "position": ["loc{n}_x", "loc{n}_y",
                        "loc{n}_z"], "orientation": "quaternion",
                        "orientation_columns": ["w{n}", "x{n}", "y{n}", "z{n}"]})  # fmt: skip
    preset = preset_spec("polhemus-liberty")
    generic, notes = read_records(POLHEMUS, replace(preset, kind="tracker-table", table=table))
    expected, _ = read_records(POLHEMUS, preset)
    assert notes == [] and generic.shape == expected.shape == (2718 * 2, 9)
    np.testing.assert_array_equal(generic[:, :2], expected[:, :2])
    np.testing.assert_allclose(generic[:, 2:], expected[:, 2:], rtol=1e-15, atol=1e-15)


def test_sensors_named_in_the_file_are_mapped_by_sensor_labels(tmp_path: Path) -> None:
    labels = {"1": "Torso", "2": "Head"}
    quat = TURNS.as_quat()  # x, y, z, w
    # Wide, as NDI Track names its tools: "Torso Q0", ..., "Head Tz".
    header, columns = ["Time"], [TIME_MS[::2] / 1000.0]
    for k, name in ((1, "Torso"), (2, "Head")):
        header += [f"{name} {c}" for c in ("Q0", "Qx", "Qy", "Qz", "Tx", "Ty", "Tz")]
        columns += [quat[k - 1 :: 2][:, [3, 0, 1, 2]], POS_MM[k - 1 :: 2]]
    path = _write(tmp_path / "wide.csv", header, columns)
    spec = _spec({"layout": "wide", "time": "Time", "sensor_labels": labels,
                  "position": ["{n} Tx", "{n} Ty", "{n} Tz"], "orientation": "quaternion",
                  "orientation_columns": ["{n} Q0", "{n} Qx", "{n} Qy", "{n} Qz"]})  # fmt: skip
    rows, notes = read_records(path, spec)
    assert notes == []
    np.testing.assert_array_equal(rows[:, 1], SENSOR)
    np.testing.assert_allclose(rows[:, 2:5], POS_MM / 1000.0, rtol=1e-11)
    _same_rotations(rows[:, 5:], TURNS)
    # Long, with the sensor column holding the names (and one row of a sensor nobody named).
    body = ["time,tool,x,y,z,qw,qx,qy,qz"] + [
        ",".join([f"{t:.17g}", ("Torso", "Head")[s - 1]] + [f"{v:.17g}" for v in (*p, *q[[3, 0,
                  1, 2]])]) for t, s, p, q in zip(TIME_MS / 1000.0, SENSOR, POS_MM, quat,
                                                 strict=True)]  # fmt: skip
    body.insert(5, "0.02,Wand,1,2,3,1,0,0,0")
    (tmp_path / "long.csv").write_text("\n".join(body) + "\n")
    spec = _spec({"layout": "long", "time": "time", "sensor": "tool", "sensor_labels": labels,
                  "position": ["x", "y", "z"], "orientation": "quaternion",
                  "orientation_columns": ["qw", "qx", "qy", "qz"]})  # fmt: skip
    rows, notes = read_records(tmp_path / "long.csv", spec)
    assert [(n.kind, n.number) for n in notes] == [("text_rows_dropped", 1)]
    assert "line 6, 'Wand'" in str(notes[0])
    kept = ~np.isnan(rows[:, 1])
    np.testing.assert_array_equal(rows[kept, 1], SENSOR)
    _same_rotations(rows[kept, 5:], TURNS)
    with pytest.raises(TableError, match="two sensors the same name"):
        table_spec({"layout": "long", "time": "t", "position": ["x", "y", "z"],
                    "orientation": "euler", "orientation_columns": ["a", "b", "c"],
                    "sensor_labels": {"1": "A", "2": "A"}})  # fmt: skip


@pytest.mark.parametrize(("written_ms", "declared", "says"), [
    (True, "s", 'looks like ms, not s: set [table].time_unit = "ms"'),
    (False, "ms", 'looks like s, not ms: set [table].time_unit = "s"'),
    (True, "us", 'looks like ms, not us: set [table].time_unit = "ms"'),
])  # fmt: skip
def test_a_time_unit_that_does_not_fit_the_rate_is_named(
        tmp_path: Path, written_ms: bool, declared: str, says: str) -> None:  # fmt: skip
    from mocapik.ingest.cleaning import CleaningParams, clean_records

    time = TIME_MS if written_ms else TIME_MS / 1000.0
    path = _write(tmp_path / "t.csv", ["t", "s", "x", "y", "z", "w", "i", "j", "k"],
                  [time, SENSOR, POS_MM, TURNS.as_quat()[:, [3, 0, 1, 2]]])  # fmt: skip
    spec = _spec({"layout": "long", "time": "t", "time_unit": declared, "sensor": "s",
                  "position": ["x", "y", "z"], "orientation": "quaternion",
                  "orientation_columns": ["w", "i", "j", "k"]})  # fmt: skip
    rows, notes = read_records(path, spec)
    with pytest.raises(TrialError, match=re.escape(says)):
        clean_records(rows, spec, CleaningParams(min_samples=5), notes)


def test_a_column_with_no_number_says_why_not_that_a_sensor_has_no_records() -> None:
    """A table exported with decimal commas (tab-separated, so it parses) had every row
    dropped as text, then read "bird 1 (torso) has no records in this trial"."""
    import pandas as pd

    from mocapik.ingest.records import TrialError, column_numbers

    with pytest.raises(TrialError, match=r"column s1_x holds no number \(line 3: '12,68744'\): "
                                         r"decimal commas\? Export with decimal points"):
        column_numbers(pd.Series(["12,68744", "12,66053"]), "s1_x", 1, [])
    with pytest.raises(TrialError, match=r"column Time holds no number \(line 2: '12:01:02.125'"
                                         r"\): a clock time\? The column must hold numbers"):
        column_numbers(pd.Series(["12:01:02.125", "12:01:02.129"]), "Time", 0, [])
    with pytest.raises(TrialError, match=r"column q holds no number \(line 2: 'ok'\)$"):
        column_numbers(pd.Series(["ok", "ok"]), "q", 0, [])
    notes: list[str] = []  # a sensor that saw nothing, and one text field among numbers
    assert np.isnan(column_numbers(pd.Series(["NaN", "nan"]), "s3_x", 0, notes)).all()
    assert np.isnan(column_numbers(pd.Series(["MISSING"] * 2), "s4_x", 0, notes)).all()
    assert np.isnan(column_numbers(pd.Series(["1.5", "x"]), "s2_x", 0, notes)[1])
    assert len(notes) == 3


def test_columns_parsed_as_read_give_what_the_text_path_gives(tmp_path: Path) -> None:
    """Columns of numbers are taken as the CSV parser reads them, a column with any text goes
    field by field (:func:`column_numbers`): blank, "nan", "MISSING", padded, signed and
    exponent fields, and a text field among numbers read alike either way, notes included."""
    import io

    import pandas as pd

    from mocapik.ingest.records import column_numbers

    fields = {"t": ["0", "8.333", "16.667", "25", "33.333", "41.667"],
              "s": ["1"] * 6,
              "x": ["1.5", " 2.5", "", "+3", "1e3", "-0"],  # numbers and one blank
              "y": ["1", "nan", "2", "NaN", "3", "4"],  # "nan" is text here: noted
              "z": ["MISSING"] * 6,  # a sensor out of view all along
              "w": ["1", "1", "ok", "1", "1", "1"],  # one text field
              "i": ["0"] * 6, "j": ["0"] * 6, "k": ["0"] * 6}  # fmt: skip
    text = ",".join(fields) + "\n" + "\n".join(",".join(row) for row in zip(*fields.values(),
                                                                          strict=True)) + "\n"
    path = tmp_path / "t.csv"
    path.write_text(text)
    spec = _spec({"layout": "long", "time": "t", "time_unit": "ms", "sensor": "s",
                  "position": ["x", "y", "z"], "orientation": "quaternion",
                  "orientation_columns": ["w", "i", "j", "k"]}, birds={1: "torso"})  # fmt: skip
    rows, notes = read_records(path, spec)
    frame = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
    expected: list[str] = []
    by_text = {c: column_numbers(frame[c], c, 0, expected) for c in fields}
    np.testing.assert_array_equal(rows[:, 0], by_text["t"] / 1000.0)
    np.testing.assert_array_equal(rows[:, 2:5], np.column_stack([by_text[c] for c in "xyz"])
                                  / 1000.0)  # fmt: skip
    assert [str(n) for n in notes if getattr(n, "kind", "") == "text_rows_dropped"] == [
        str(n) for n in expected]
    assert len(expected) == 3  # y's two "nan", z's MISSING, w's "ok"
