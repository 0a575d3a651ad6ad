"""`mocapik synth`: contract files, truth, determinism, artifacts (issue 3)."""

import csv
import dataclasses
import hashlib
import io
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from mocapik.cli.main import app
from mocapik.joints import JOINT_NAMES, joint_index, landmark_index
from mocapik.linkage import forward_kinematics
from mocapik.resources import contract_schema
from mocapik.synth import SynthError, SynthOptions, generate, write_dataset

SMALL = {"subjects": 2, "repetitions": 1}
# FT from raw records vs the truth: tracker noise (1.8 mm RMS position, 0.5 degree over a
# ~10 cm lever), digitising (2 mm SD per axis) and the 2 ms bird delays.
FT_RMS_TOL_M = 0.006
UNIT_M = {"in": 0.0254, "cm": 0.01, "m": 1.0}


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("synth") / "clean"
    write_dataset(generate(SynthOptions(**SMALL, length_unit="cm")), out)
    return out


@pytest.fixture(scope="module")
def realistic(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("synth") / "realistic"
    write_dataset(generate(SynthOptions(**SMALL, artifacts="realistic", seed=5)), out)
    return out


def _euler_zyx(az: np.ndarray, el: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Rz(az) Ry(el) Rx(roll), written out independently of scipy."""
    ca, sa, ce, se, cr, sr = (
        np.cos(az),
        np.sin(az),
        np.cos(el),
        np.sin(el),
        np.cos(roll),
        np.sin(roll),
    )
    rz = np.zeros((len(az), 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = ca, -sa, sa, ca, 1
    ry = np.zeros_like(rz)
    ry[:, 0, 0], ry[:, 0, 2], ry[:, 2, 0], ry[:, 2, 2], ry[:, 1, 1] = ce, se, -se, ce, 1
    rx = np.zeros_like(rz)
    rx[:, 1, 1], rx[:, 1, 2], rx[:, 2, 1], rx[:, 2, 2], rx[:, 0, 0] = cr, -sr, sr, cr, 1
    return rz @ ry @ rx


def test_raw_records_put_fingertip_on_the_truth(clean: Path) -> None:
    cfg = tomllib.loads((clean / "dataset.toml").read_text())
    unit = UNIT_M[cfg["units"]["length"]]
    rot_tx = np.array(cfg["transmitter"]["rotation"])
    t_tx = np.array(cfg["transmitter"]["translation"]) * unit
    lms = pd.read_csv(clean / "landmarks.csv")
    truth = pd.read_parquet(clean / "truth" / "joint_angles.parquet")
    trials = pd.read_csv(clean / "trials.csv")
    import pinocchio as pin  # the subject's true linkage, as the exporter wrote it

    errors = []
    for _, trial in trials.iloc[::7].iterrows():
        sid, tid = trial["subject_id"], trial["trial_id"]
        raw = pd.read_csv(clean / trial["file"])
        hand = raw[raw["bird"] == 5]
        lm = lms[(lms["subject_id"] == sid) & (lms["landmark"] == "FT")].iloc[0]
        assert int(lm["bird"]) == 5
        pos_L = hand[["x", "y", "z"]].to_numpy() * unit @ rot_tx.T + t_tx
        rot_L = rot_tx @ _euler_zyx(
            *np.deg2rad(hand[["azimuth", "elevation", "roll"]].to_numpy().T)
        )
        ft_meas = pos_L + rot_L @ (lm[["x", "y", "z"]].to_numpy(float) * unit)
        q = truth[(truth["subject_id"] == sid) & (truth["trial_id"] == tid)]
        q_at = np.stack(
            [np.interp(hand["time_s"], q["time_s"], q[name]) for name in JOINT_NAMES], axis=-1
        )
        model = pin.buildModelFromUrdf(str(clean / "truth" / f"{sid}.urdf"))
        data = model.createData()
        idx = [model.idx_qs[model.getJointId(n)] for n in JOINT_NAMES]
        ft_true = []
        for row in q_at:
            pq = pin.neutral(model)
            pq[idx] = row
            pin.framesForwardKinematics(model, data, pq)
            ft_true.append(data.oMf[model.getFrameId("FT")].translation.copy())
        errors.append(ft_meas - np.array(ft_true))
    err = np.concatenate(errors)
    rms = float(np.sqrt(np.mean(np.sum(err**2, axis=-1))))
    assert 0.001 < rms < FT_RMS_TOL_M  # noise is there, and no more than the tracker's


def test_files_follow_the_contract(clean: Path) -> None:
    schema = contract_schema()["dataset"]
    for name in schema["required_files"]:
        assert (clean / name).is_file()
    for name, spec in schema["csv"].items():
        if name == "raw":
            continue
        header = (clean / name).read_text().splitlines()[0].split(",")
        assert header[: len(spec["required"])] == spec["required"]
    trials = pd.read_csv(clean / "trials.csv")
    assert len(trials) == 2 * 28 and set(trials["target_height"]) == {"eye", "low"}
    assert sorted(set(trials["target_azimuth_deg"])) == [0, 15, 30, 45, 60, 75, 90]
    raw_header = (clean / trials["file"].iloc[0]).read_text().splitlines()[0].split(",")
    assert raw_header == schema["csv"]["raw"]["required"]
    truth = pd.read_parquet(clean / "truth" / "joint_angles.parquet")
    assert list(truth.columns) == ["subject_id", "trial_id", "time_s", *JOINT_NAMES]
    gen = tomllib.loads((clean / "truth" / "generator.toml").read_text())
    assert gen["seed"] == 0 and len(gen["subject"]) == 2


def test_reaches_end_on_target_with_gaze_on_it() -> None:
    ds = generate(SynthOptions(**SMALL))
    assert ds.truth.ft_error_end_m.max() < 0.01
    assert ds.truth.gaze_error_end.max() < 1e-3
    move = ds.truth.offset_s - ds.truth.onset_s
    assert 0.7 < move.min() and move.max() < 1.6
    assert not np.any(ds.truth.flags & 8)  # no TASK_ERROR


def _digest(folder: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            h.update(str(path.relative_to(folder)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def test_same_seed_same_bytes(tmp_path: Path) -> None:
    for name in ("a", "b"):
        write_dataset(
            generate(SynthOptions(**SMALL, seed=7, artifacts="realistic")), tmp_path / name
        )
    write_dataset(generate(SynthOptions(**SMALL, seed=8, artifacts="realistic")), tmp_path / "c")
    assert _digest(tmp_path / "a") == _digest(tmp_path / "b") != _digest(tmp_path / "c")


def test_no_digitising_keeps_the_tracker_noise_and_drops_the_landmark_error(
        tmp_path: Path) -> None:  # fmt: skip
    """--no-digitising: the landmarks of a noise-free dataset, the raw records of a noisy one
    (the same random draws otherwise), so the two error sources can be measured apart."""
    for name, extra in (("both", {}), ("tracker", {"digitising": False}),
                        ("none", {"noise": False})):  # fmt: skip
        write_dataset(generate(SynthOptions(subjects=1, repetitions=1, seed=3, **extra)),
                      tmp_path / name)  # fmt: skip
    names = ("both", "tracker", "none")
    landmarks = {n: (tmp_path / n / "landmarks.csv").read_text() for n in names}
    raw = {n: (tmp_path / n / "raw" / "S01" / "T001.csv").read_text() for n in names}
    assert landmarks["tracker"] == landmarks["none"] != landmarks["both"]
    assert raw["tracker"] == raw["both"] != raw["none"]
    generator = (tmp_path / "tracker" / "truth" / "generator.toml").read_text()
    assert "digitising_sd_m = 0.0" in generator


def _rows(path: Path) -> list[list[str]]:
    return list(csv.reader(io.StringIO(path.read_text())))[1:]


def test_every_listed_artifact_is_in_the_files(realistic: Path) -> None:
    gen = tomllib.loads((realistic / "truth" / "generator.toml").read_text())
    kinds = {a["kind"] for a in gen["artifact"]}
    assert kinds == {"dropout", "blank_field", "hemisphere_flip", "time_jitter", "duplicated_row",
                     "out_of_order_row", "long_sensor_loss", "angle_wrap"}  # fmt: skip
    for a in gen["artifact"]:
        if a["subject_id"] == "*":
            continue
        rows = _rows(realistic / "raw" / a["subject_id"] / f"{a['trial_id']}.csv")
        bird_times = np.array([float(r[0]) for r in rows if r[1] == str(a["bird"])])
        if a["kind"] in ("dropout", "long_sensor_loss"):
            assert not np.any(
                (bird_times > a["start_s"] + 0.003) & (bird_times < a["end_s"] - 0.003)
            )
            assert np.diff(np.sort(bird_times)).max() >= (a["end_s"] - a["start_s"]) * 0.8
        elif a["kind"] == "blank_field":
            assert any("" in r for r in rows)
        elif a["kind"] == "duplicated_row":
            assert any(rows[i] == rows[i + 1] for i in range(len(rows) - 1))
        elif a["kind"] == "out_of_order_row":
            times = np.array([float(r[0]) for r in rows])
            assert np.any(np.diff(times) < 0)
        elif a["kind"] == "hemisphere_flip":
            pos = np.array(
                [[float(v) for v in r[2:5]] for r in rows if r[1] == str(a["bird"]) and all(r[2:5])]
            )
            jumps = np.linalg.norm(np.diff(pos, axis=0), axis=-1)
            assert jumps.max() > 10 * np.median(jumps)
    torso = [r for r in _rows(realistic / "raw" / "S01" / "T001.csv") if r[1] == "1" and r[5]]
    azimuth = np.array([float(r[5]) for r in torso])
    assert np.abs(azimuth).max() > 170  # backward-facing bird: near +-180, wrapping


def test_clean_dataset_has_no_artifacts(clean: Path) -> None:
    gen = tomllib.loads((clean / "truth" / "generator.toml").read_text())
    assert "artifact" not in gen
    rows = _rows(clean / "raw" / "S01" / "T001.csv")
    assert all(all(r) for r in rows)
    assert np.all(np.diff([float(r[0]) for r in rows]) > 0)


def test_truths_differ_where_coordination_matters() -> None:
    end_change = {}
    for truth in ("coordinated", "noncoordinated"):
        ds = generate(SynthOptions(subjects=4, repetitions=1, truth=truth, seed=3, noise=False))
        n = len(ds.specs)
        change = np.rad2deg(
            ds.truth.q_rad[np.arange(n), ds.truth.n_samples - 1] - ds.truth.q_rad[:, 0]
        )
        az = np.array([s.azimuth_deg for s in ds.specs])
        low = np.array([s.height == "low" for s in ds.specs])
        end_change[truth] = (change[(az >= 60) & low], change[low])
    q3, q1 = joint_index("torso_axial_rotation"), joint_index("torso_extension")
    # more torso rotation to the right (negative) and more flexion (negative) when coordinated
    rot_gap = (
        end_change["noncoordinated"][0][:, q3].mean() - end_change["coordinated"][0][:, q3].mean()
    )
    flex_gap = (
        end_change["noncoordinated"][1][:, q1].mean() - end_change["coordinated"][1][:, q1].mean()
    )
    assert rot_gap > 5.0
    assert flex_gap > 0.5


def test_the_joint_space_truth_is_neither_model() -> None:
    ds = generate(SynthOptions(subjects=2, repetitions=1, truth="joint-space", seed=2,
                               noise=False))  # fmt: skip
    # The end posture puts the fingertip on the target (1.5 mm SD scatter) and the gaze on it.
    assert ds.truth.ft_error_end_m.max() < 0.01 and ds.truth.gaze_error_end.max() < 1e-3
    onsets = []
    for i in range(len(ds.specs)):
        q = ds.truth.q_rad[i, : ds.truth.n_samples[i]]
        change = q - q[0]
        total = change[-1]
        moving = np.abs(total) > np.deg2rad(2.0)
        share = change[:, moving] / total[moving]
        # Each joint on its own minimum-jerk path: monotone from start to end...
        assert np.all(np.diff(share, axis=0) >= -1e-12) and np.allclose(share[-1], 1.0)
        # ...with its own timing: the joints leave their start at different times.
        onsets.append(np.ptp(ds.truth.time_s[np.argmax(share > 0.01, axis=0)]))
    assert np.median(onsets) > 0.05
    engine = generate(SynthOptions(subjects=2, repetitions=1, truth="noncoordinated", seed=2,
                                   noise=False))  # fmt: skip
    assert not np.allclose(engine.truth.q_rad, ds.truth.q_rad, atol=np.deg2rad(1.0))


def test_cli_synth_and_errors(tmp_path: Path) -> None:
    runner = CliRunner()
    out = tmp_path / "d"
    result = runner.invoke(
        app,
        [
            "synth",
            str(out),
            "--subjects",
            "1",
            "--repetitions",
            "1",
            "--quiet",
            "--length-unit",
            "m",
        ],
    )
    assert result.exit_code == 0, result.output
    assert result.output.strip().endswith(str(out))
    assert tomllib.loads((out / "dataset.toml").read_text())["units"]["length"] == "m"
    again = runner.invoke(app, ["synth", str(out), "--quiet"])
    assert again.exit_code == 2 and "exists and is not an empty folder" in again.output
    bad = runner.invoke(app, ["synth", str(tmp_path / "e"), "--truth", "both"])
    assert (
        bad.exit_code == 2
        and "--truth must be one of coordinated, noncoordinated, joint-space, got 'both'"
        in bad.output
    )
    assert not (tmp_path / "e").exists()
    skin = runner.invoke(app, ["synth", str(tmp_path / "f"), "--skin-motion", "10"])
    assert skin.exit_code == 2 and "needs --format c3d-markers, not flock-of-birds" in skin.output
    with pytest.raises(SynthError, match="--length-unit must be one of in, cm, mm, m"):
        SynthOptions(length_unit="ft")  # type: ignore[arg-type]
    pig = runner.invoke(app, ["synth", str(tmp_path / "g"), "--marker-set", "plug-in-gait"])
    assert pig.exit_code == 2
    assert "--marker-set plug-in-gait names optical markers: it needs --format c3d-markers" in \
        " ".join(pig.output.split())
    with pytest.raises(SynthError, match="--marker-set must be one of clusters, plug-in-gait"):
        SynthOptions(format="c3d-markers", marker_set="vicon")  # type: ignore[arg-type]


def test_fk_of_truth_is_a_seated_reach() -> None:
    ds = generate(SynthOptions(subjects=1, repetitions=1))
    lk = ds.subjects[0].linkage
    pos, _ = forward_kinematics(lk, ds.truth.q_rad[0, 0])
    assert pos[landmark_index("FT")][2] < pos[landmark_index("GH")][2]  # hand starts low


def test_builtin_dataset_is_generated_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from mocapik.synth.builtin import builtin_dataset

    monkeypatch.setenv("MOCAPIK_CACHE", str(tmp_path / "cache"))
    options = SynthOptions(**SMALL)
    first = builtin_dataset(options)
    assert (first / "dataset.toml").is_file() and first.parent == tmp_path / "cache"
    stamp = (first / "trials.csv").stat().st_mtime_ns
    assert builtin_dataset(options) == first
    assert (first / "trials.csv").stat().st_mtime_ns == stamp  # not regenerated


def test_new_code_is_never_served_a_dataset_older_code_wrote(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:  # fmt: skip
    import mocapik.synth.builtin as builtin

    monkeypatch.setenv("MOCAPIK_CACHE", str(tmp_path / "cache"))
    options = SynthOptions(**SMALL)
    old = builtin.builtin_dataset(options)
    assert builtin.source_fingerprint() in old.name
    # The same version string, another generator (a change between releases): a new folder,
    # and the old one, which no code of this version can use, is gone.
    monkeypatch.setattr(builtin, "source_fingerprint", lambda: "0123456789ab")
    new = builtin.builtin_dataset(options)
    assert new != old and "0123456789ab" in new.name and (new / "dataset.toml").is_file()
    assert not old.exists()
    other = builtin.builtin_dataset(dataclasses.replace(options, static=not options.static))
    assert new.exists() and other.exists()  # other options are another dataset


def test_builtin_dataset_race(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import mocapik.synth.builtin as builtin

    monkeypatch.setenv("MOCAPIK_CACHE", str(tmp_path / "cache"))
    options = SynthOptions(**SMALL)

    def other_process_wins(ds, path, **_):  # type: ignore[no-untyped-def]
        write_dataset(ds, path)  # the other process's dataset lands first ...
        raise SynthError(f"{path}: exists and is not an empty folder")  # ... and ours loses

    monkeypatch.setattr(builtin, "write_dataset", other_process_wins)
    path = builtin.builtin_dataset(options)
    assert (path / "dataset.toml").is_file()

    def disk_full(ds, path, **_):  # type: ignore[no-untyped-def]
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(builtin, "write_dataset", disk_full)
    monkeypatch.setenv("MOCAPIK_CACHE", str(tmp_path / "other"))
    with pytest.raises(OSError, match="No space left"):
        builtin.builtin_dataset(options)


def test_the_format_writers_table_text_is_pandas_csv() -> None:
    """The tracker logs' writer gives the bytes pandas' ``to_csv(float_format="%.10g")`` gives:
    integers, negative zero, tiny and huge floats, either separator."""
    import pandas as pd

    from mocapik.synth.formats import table_text

    rng = np.random.default_rng(3)
    columns = {"time": np.arange(200) * 0.01, "sensor": np.tile(np.arange(1, 5), 50),
               "x": rng.normal(0.0, 300.0, 200), "tiny": rng.normal(0.0, 1e-14, 200),
               "huge": rng.normal(0.0, 1e13, 200), "zero": np.where(rng.random(200) < 0.5,
                                                                     -0.0, 0.0)}  # fmt: skip
    for sep in (",", "\t"):
        assert table_text(columns, sep) == pd.DataFrame(columns).to_csv(
            index=False, sep=sep, lineterminator="\n", float_format="%.10g")
