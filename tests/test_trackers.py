"""Today's 6-DOF tracker logs: the presets' readers, on a real Polhemus Liberty log and on
synthetic logs written from the same truth as a Flock-of-Birds dataset."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from mocapik.ingest.cleaning import CleaningParams, clean_records
from mocapik.ingest.metadata import DatasetSpec
from mocapik.ingest.reader import TrialError, read_records

DATA = Path(__file__).parent / "data"
POLHEMUS = DATA / "polhemus_liberty_90degZ.csv"


def _spec(kind: str, **kw: object) -> DatasetSpec:
    base = DatasetSpec(root=DATA, name="t", metres_per_unit=0.01, radians_per_unit=np.pi / 180,
                       length_unit="cm", angle_unit="deg", sampling_hz=240.0,
                       rot_tx_to_L=np.eye(3), pos_tx_in_L_m=np.zeros(3),
                       birds={1: "torso", 2: "head"}, hip_point_m=np.zeros(3),
                       kind=kind)  # fmt: skip
    return replace(base, **kw)  # type: ignore[arg-type]


def test_a_real_polhemus_liberty_log_round_trips_through_the_preset() -> None:
    rows, notes = read_records(POLHEMUS, _spec("polhemus-liberty"))
    log = pd.read_csv(POLHEMUS)
    assert rows.shape == (2 * len(log), 9) and notes == []
    for k in (1, 2):  # file row i gives records 2 i (sensor 1) and 2 i + 1 (sensor 2)
        mine = rows[k - 1 :: 2]
        assert (mine[:, 1] == k).all()
        np.testing.assert_array_equal(mine[:, 0], log["Time"].to_numpy())
        np.testing.assert_allclose(mine[:, 2:5], log[[f"loc{k}_{a}" for a in "xyz"]] * 0.01,
                                   rtol=1e-15)  # fmt: skip
        q = log[[f"x{k}", f"y{k}", f"z{k}", f"w{k}"]].to_numpy()  # scalar first in the file
        np.testing.assert_allclose(mine[:, 5:], q / np.linalg.norm(q, axis=1)[:, None],
                                   atol=1e-12)  # fmt: skip


def test_its_repeated_samples_are_recognised_and_its_bench_turn_is_seen() -> None:
    spec = _spec("polhemus-liberty")
    rows, notes = read_records(POLHEMUS, spec)
    with pytest.raises(TrialError, match=r"bird 1 \(torso\) has no records for 0.137 s"):
        clean_records(rows, spec, CleaningParams())  # the log pauses for up to 137 ms
    poses = clean_records(rows, spec, CleaningParams(max_gap_s=0.2, cutoff_hz=0.0), notes)
    log = pd.read_csv(POLHEMUS)
    for k in (1, 2):
        pose = log[[f"w{k}", f"x{k}", f"y{k}", f"z{k}", f"loc{k}_x", f"loc{k}_y", f"loc{k}_z"]]
        repeats = int((pose.diff().abs().sum(axis=1) == 0).iloc[1:].sum())
        assert any(f"bird {k}: {repeats} repeated sample(s)" in n for n in poses.notes), (
            poses.notes)
    turn = Rotation.from_matrix(poses.rot_bird_to_L[:, 1])
    still = Rotation.from_matrix(poses.rot_bird_to_L[:, 0])
    assert 85.0 < np.degrees((turn[0].inv() * turn).magnitude()).max() < 95.0  # about 90
    assert np.degrees((still[0].inv() * still).magnitude()).max() < 0.5


def test_a_log_of_the_wrong_preset_names_the_header_it_expects(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    path.write_text("time,sensor,x,y,z,Q0,Qx,Qy,Qz\n0,1,0,0,0,1,0,0,0\n")
    with pytest.raises(TrialError, match="a trakstar log has the header time,sensor,x,y,z,"
                                         "azimuth,elevation,roll,quality"):  # fmt: skip
        read_records(path, _spec("trakstar"))
    with pytest.raises(TrialError, match="a polhemus-liberty log has the header Time,w1"):
        read_records(path, _spec("polhemus-liberty"))


@pytest.mark.parametrize(("kind", "header"), [
    ("trakstar", "time,sensor,x,y,z,quality"), ("ndi", "time,tool,Tx,Ty,Tz,Error"),
    ("flock-of-birds", "time_s,bird,x,y,z"), ("polhemus-liberty", "Time,loc1_x,loc1_y,loc1_z"),
])  # fmt: skip
def test_position_only_sensors_are_refused_saying_what_the_linkage_needs(
        tmp_path: Path, kind: str, header: str) -> None:  # fmt: skip
    path = tmp_path / "t.csv"
    path.write_text(header + "\n" + ",".join("0" for _ in header.split(",")) + "\n")
    with pytest.raises(TrialError, match="positions but no orientations") as err:
        read_records(path, _spec(kind))
    assert "6 DOF" in str(err.value) and "c3d-markers" in str(err.value)


@pytest.fixture(scope="module")
def same_truth(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """One truth, written in every recording kind (millimetres), ingested and reconstructed."""
    from mocapik.ingest.load import ingest
    from mocapik.reconstruct.solve import reconstruct
    from mocapik.synth import SynthOptions, generate, write_dataset
    from mocapik.synth.formats import FORMATS

    out = {}
    for kind in (k for k in FORMATS if not k.startswith("c3d")):  # c3d: tests/test_c3d.py
        root = tmp_path_factory.mktemp("formats") / kind
        write_dataset(generate(SynthOptions(subjects=2, repetitions=1, seed=11, length_unit="mm",
                                            format=kind)), root)  # fmt: skip
        res = ingest(root)
        out[kind] = (root, res, reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds))
    return out


@pytest.mark.parametrize("kind", ["trakstar", "ndi", "polhemus-liberty", "tracker-table"])
def test_every_kind_of_log_reconstructs_as_the_flock_of_birds_records_do(
    same_truth: dict[str, tuple], kind: str
) -> None:
    root, res, rec = same_truth[kind]
    _, base_res, base = same_truth["flock-of-birds"]
    assert f'kind = "{kind}"' in (root / "dataset.toml").read_text()
    assert len(res.trials) == len(base_res.trials) == 56 and not res.problems
    worst, squares, count = 0.0, 0.0, 0
    for i, (a, b) in enumerate(zip(res.trials, base_res.trials, strict=True)):
        assert (a.subject_id, a.trial_id) == (b.subject_id, b.trial_id)
        q = rec.q_rad[rec.trial_start[i] : rec.trial_start[i + 1]]
        q0 = base.q_rad[base.trial_start[i] : base.trial_start[i + 1]]
        # The wide log shares the first sensor's clock (the others lag 2 ms): same base only
        # up to that.
        at = np.column_stack([np.interp(b.poses.time_s, a.poses.time_s, q[:, j])
                              for j in range(14)])  # fmt: skip
        diff = np.degrees(at[5:-5] - q0[5:-5])
        worst = max(worst, float(np.abs(diff).max()))
        squares, count = squares + float(np.sum(diff**2)), count + diff.size
    if kind not in ("polhemus-liberty", "tracker-table"):
        assert worst < 1e-6, worst  # the same samples: the same angles
    else:  # wide: 2 ms of clock at a few hundred degrees per second
        assert np.sqrt(squares / count) < 0.25 and worst < 1.5, (worst, squares / count)


@pytest.mark.parametrize(("fmt", "artifacts"), [("c3d-markers", "none"),
                                                ("polhemus-liberty", "realistic"),
                                                ("flock-of-birds", "none"),
                                                ("flock-of-birds", "realistic")])  # fmt: skip
def test_frames_are_cleaned_all_sensors_at_once_as_one_by_one(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fmt: str,
        artifacts: str) -> None:  # fmt: skip
    """Rows in frames (a C3D file's, a wide log's, a Flock of Birds polling its birds in turn,
    each at its own time) are cleaned for every sensor at once, to the same poses and notes as
    sensor by sensor; a frame needing a repair goes one by one."""
    import mocapik.ingest.cleaning as cleaning
    from mocapik.ingest.load import ingest
    from mocapik.synth import SynthOptions, generate, write_dataset

    write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=5, format=fmt,
                                        artifacts=artifacts)), tmp_path / "d")  # type: ignore[arg-type]
    taken: list[bool] = []
    at_once = cleaning._clean_frames

    def counted(*args: object) -> object:
        out = at_once(*args)  # type: ignore[arg-type]
        taken.append(out is not None)
        return out

    monkeypatch.setattr(cleaning, "_clean_frames", counted)
    fast = ingest(tmp_path / "d")
    monkeypatch.setattr(cleaning, "_common_clock", lambda rows, sensors: None)
    slow = ingest(tmp_path / "d")
    if artifacts == "none":
        assert len(taken) == 28 and all(taken)  # every reach in frames, nothing to repair
    else:  # the dropouts, repeats and flips: rows out of frames, or frames to repair
        assert 0 < taken.count(True) and (len(taken) < 28 or not all(taken)), taken
    assert [t.trial_id for t in fast.trials] == [t.trial_id for t in slow.trials]
    assert len(fast.trials) >= 27
    # The same functions on the same numbers, only batched: the same bits here.
    for a, b in zip(fast.trials, slow.trials, strict=True):
        assert np.array_equal(a.poses.time_s, b.poses.time_s)
        np.testing.assert_allclose(a.poses.pos_m, b.poses.pos_m, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.poses.rot_bird_to_L, b.poses.rot_bird_to_L, rtol=0,
                                   atol=1e-12)  # fmt: skip
        assert a.poses.notes == b.poses.notes
