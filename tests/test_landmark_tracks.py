"""Position-only sensors declared as landmark tracks ([landmark_tracks] in dataset.toml)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from mocapik.ingest.metadata import IngestError, read_spec

from .conftest import DETERMINED, truth_errors

TRACK = 6


def _fingertip_as_track(root: Path) -> None:
    """The hand's bird (5) replaced by a position-only sensor 6 at the fingertip.

    Sensor 6 logs where bird 5 and landmarks.csv put FT (transmitter frame, the file's unit),
    with its orientation fields blank; bird 5, FT's row of landmarks.csv and the hand's entry
    of [birds] go.
    """
    landmarks = pd.read_csv(root / "landmarks.csv")
    ft = landmarks[landmarks["landmark"] == "FT"].set_index("subject_id")
    for path in sorted((root / "raw").rglob("*.csv")):
        rows = pd.read_csv(path)
        hand = rows[rows["bird"] == 5]
        rot = Rotation.from_euler("ZYX", hand[["azimuth", "elevation", "roll"]].to_numpy(),
                                  degrees=True)  # fmt: skip
        offset = np.array(ft.loc[path.parent.name, ["x", "y", "z"]], dtype=np.float64)
        tip = hand[["x", "y", "z"]].to_numpy() + rot.apply(offset)
        track = hand.assign(bird=TRACK, x=tip[:, 0], y=tip[:, 1], z=tip[:, 2], azimuth=np.nan,
                            elevation=np.nan, roll=np.nan)  # fmt: skip
        out = pd.concat([rows[rows["bird"] != 5], track]).sort_values("time_s", kind="stable")
        out.to_csv(path, index=False, lineterminator="\n", float_format="%.6f")
    landmarks[landmarks["landmark"] != "FT"].to_csv(root / "landmarks.csv", index=False,
                                                    lineterminator="\n")  # fmt: skip
    toml = (root / "dataset.toml").read_text()
    toml = re.sub(r'\n5 = "hand"', "", toml)
    (root / "dataset.toml").write_text(toml + f'\n[landmark_tracks]\n{TRACK} = "FT"\n')


@pytest.fixture(scope="module")
def tracked(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    from mocapik.synth import SynthOptions, generate, write_dataset

    roots = []
    for name in ("birds", "track"):
        root = tmp_path_factory.mktemp("tracks") / name
        write_dataset(generate(SynthOptions(subjects=2, repetitions=1, seed=4, length_unit="mm",
                                            geometry="departing", static=True)), root)
        roots.append(root)
    _fingertip_as_track(roots[1])
    return roots[0], roots[1]


def test_a_fingertip_track_in_place_of_the_hand_bird_reconstructs_as_well(
        tracked: tuple[Path, Path]) -> None:  # fmt: skip
    birds_root, track_root = tracked
    spec = read_spec(track_root)
    assert spec.tracks == {TRACK: "FT"} and 5 not in spec.birds
    rms0, head0, _, _ = truth_errors(birds_root)
    rms, head, ing, rec = truth_errors(track_root)
    assert len(ing.trials) == 56 and not ing.problems
    assert all(t.poses.birds == (1, 2, 3, 4) for t in ing.trials)  # the track is no bird
    # The fingertip path is the track's: FT's residual stays at the tracker's noise.
    assert max(rms[j] for j in DETERMINED) < 1.5, rms
    assert head < 1.5 and abs(head - head0) < 0.2
    for joint in DETERMINED:  # the hand bird's orientation added next to nothing
        assert abs(rms[joint] - rms0[joint]) < 0.3, (joint, rms[joint], rms0[joint])
    assert np.median(rec.residual_rms_mm) < 2.0


@pytest.mark.parametrize(("table", "message"), [
    ('[landmark_tracks]\n4 = "FT"\n', "sensor 4 is a bird in \\[birds\\] too"),
    ('[landmark_tracks]\n6 = "HPT"\n', "'HPT' is not a landmark a sensor can track"),
    ('[landmark_tracks]\n6 = "FT"\n7 = "FT"\n', "FT is tracked by two sensors"),
    ('[landmark_tracks]\nsix = "FT"\n', "'six' is not a sensor number"),
])  # fmt: skip
def test_a_track_that_cannot_be_is_refused_by_dataset_toml(
        tracked: tuple[Path, Path], tmp_path: Path, table: str, message: str) -> None:  # fmt: skip
    toml = (tracked[1] / "dataset.toml").read_text()
    toml = toml[: toml.index("[landmark_tracks]")] + table
    (tmp_path / "dataset.toml").write_text(toml)
    with pytest.raises(IngestError, match=message):
        read_spec(tmp_path)


def test_a_track_in_a_polhemus_log_has_its_position_columns_only(tmp_path: Path) -> None:
    from dataclasses import replace

    from mocapik.ingest.reader import read_records

    from .test_trackers import POLHEMUS, _spec

    log = pd.read_csv(POLHEMUS)
    log[["loc3_x", "loc3_y", "loc3_z"]] = log[["loc2_x", "loc2_y", "loc2_z"]].to_numpy() + 5.0
    path = tmp_path / "t.csv"
    log.to_csv(path, index=False, lineterminator="\n")
    spec = replace(_spec("polhemus-liberty"), tracks={3: "FT"})
    rows, _ = read_records(path, spec)
    mine = rows[rows[:, 1] == 3]
    assert len(mine) == len(log) and np.isnan(mine[:, 5:]).all()
    np.testing.assert_allclose(mine[:, 2:5], (log[["loc3_x", "loc3_y", "loc3_z"]] * 0.01))
    with pytest.raises(Exception, match="a polhemus-liberty log has the header"):
        read_records(path, _spec("polhemus-liberty"))  # undeclared, loc3 is not a sensor


def _zero_posture_paths(stature_m: float = 1.75) -> np.ndarray:
    """(1, 11, 3) landmark positions [m] in L of the stature template at the zero posture."""
    from mocapik.anthropometry import from_stature
    from mocapik.linkage import build_linkage, forward_kinematics

    pos, _ = forward_kinematics(build_linkage(from_stature(stature_m)), np.zeros(14))
    return np.asarray(pos)[None]


def test_a_forearm_too_long_is_blamed_on_its_landmarks_where_the_unit_is_right() -> None:
    """A wrong length unit scales every length; a misplaced EJC or WJC only the forearm."""
    from mocapik.ingest.landmarks import LANDMARKS, measured_anthropometry
    from mocapik.ingest.records import TrialError

    paths = _zero_posture_paths()
    assert measured_anthropometry(1.75, [paths], "in").forearm_m == pytest.approx(
        np.linalg.norm(paths[0, LANDMARKS.index("WJC")] - paths[0, LANDMARKS.index("EJC")]))
    wrist_far = paths.copy()
    wrist_far[:, LANDMARKS.index("WJC"), 2] -= 0.3  # WJC 30 cm below its place
    with pytest.raises(TrialError) as misplaced:
        measured_anthropometry(1.75, [wrist_far], "in")
    said = str(misplaced.value)
    assert "the torso (HPT to T1) is 0.5" in said and "the head's breadth (TRL to TRR)" in said
    assert "so EJC or WJC is misplaced" in said and "look like" not in said
    with pytest.raises(TrialError) as unit:  # positions in cm read as inches: 2.54x too long
        measured_anthropometry(1.75, [paths * 2.54], "in")
    assert "the positions look like cm, not 'in'" in str(unit.value)
    assert "misplaced" not in str(unit.value)


def test_a_recording_at_another_scale_is_named_before_its_reach_is_judged() -> None:
    """Lengths read in the wrong unit: a C3D whose POINT:UNITS says mm over metres had every
    reach set aside as "the fingertip never moves faster than 0.1 cm/s"."""
    from mocapik.ingest.landmarks import implausible_scale

    paths = np.repeat(_zero_posture_paths(), 5, axis=0)
    assert implausible_scale(paths, "m") is None and implausible_scale(paths, None) is None
    said = implausible_scale(paths / 1000.0, None)
    assert said is not None and said.startswith("the fingertip lies 0.")
    assert "mm from T1 (median over the trial; a seated arm puts it 300-1000 mm away): check " \
           "the file's own length unit (a C3D's POINT:UNITS, a TRC's Units)" in said
    in_mm = implausible_scale(paths * 25.4, "in")  # millimetres declared as inches
    assert in_mm is not None and in_mm.endswith(
        "the positions look like mm, not 'in' as dataset.toml [units].length says")


def test_a_recording_not_in_l_is_named_before_its_reach_is_judged() -> None:
    """A transmitter rotation that leaves z down or x backward: old main judged each reach in
    that frame ("the fingertip ends ... from the listed target", "out of reach")."""
    from scipy.spatial.transform import Rotation

    from mocapik.ingest.landmarks import misturned_frame

    paths = np.repeat(_zero_posture_paths(), 5, axis=0)
    assert misturned_frame(paths) is None
    for turn, expect in ((Rotation.from_euler("y", 180, degrees=True),  # z down, x backward
                          "T1 lies 180 degrees from straight above HPT"),
                         (Rotation.from_euler("z", 180, degrees=True),
                          "the right shoulder (GH) lies 1")):  # fmt: skip
        said = misturned_frame(turn.apply(paths.reshape(-1, 3)).reshape(paths.shape))
        assert said is not None and said.startswith(expect), said
        assert said.endswith("the recording is not in L (x ahead, y left, z up, the seat's hip "
                             "point under the torso); check dataset.toml [transmitter].rotation "
                             "(p_L = R p_lab), its translation and [seat].hip_point")
    # A left arm's recording in L (the zero posture mirrored, left for right): upright and
    # facing ahead, GH on the left. The reason also says mocapik models the right arm; the
    # half turn above, facing backward, is not taken for one.
    mirrored = paths * np.array([1.0, -1.0, 1.0])
    said = misturned_frame(mirrored)
    assert said is not None and said.startswith("the right shoulder (GH) lies 1"), said
    assert said.endswith("or the arm recorded is the left one: mocapik models the right arm, "
                         "so a left arm's recording is mirrored first (its y negated, left for "
                         "right)"), said  # fmt: skip
    leaning = Rotation.from_euler("y", 100, degrees=True)  # bent over the table, turned 60
    turned = Rotation.from_euler("z", -60, degrees=True) * leaning
    assert misturned_frame(turned.apply(paths.reshape(-1, 3)).reshape(paths.shape)) is None
