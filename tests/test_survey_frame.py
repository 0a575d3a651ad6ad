"""The lab frame ``mocapik init`` reads from the trunk's midline markers (ISB's IJ, PX, C7, T8;
Plug-in Gait's CLAV, STRN, C7, T10) when no pelvis or head marker shows up or forward."""

from __future__ import annotations

import numpy as np
import pytest

from mocapik.survey.frame import forward_axis, up_axis

# A seated thorax in L (x forward, y left, z up) [m], leaning 10 degrees forward: the sternum's
# markers 8-15 cm ahead of the spine's, the upper ones 15 cm above the lower ones.
THORAX_L = {"IJ": [0.06, 0.0, 0.45], "PX": [0.10, 0.0, 0.30], "C7": [-0.07, 0.0, 0.50],
            "T8": [-0.05, 0.0, 0.35]}  # fmt: skip


def _lab(heading_deg: float, up_axis_lab: int) -> np.ndarray:
    """The rotation taking L's coordinates to the lab's: L turned by ``heading_deg`` about up,
    with up along lab axis ``up_axis_lab``."""
    c, s = np.cos(np.radians(heading_deg)), np.sin(np.radians(heading_deg))
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    perm = np.roll(np.eye(3), up_axis_lab - 2, axis=0)  # L's z onto that lab axis
    return np.asarray(perm @ turn)


@pytest.mark.parametrize(("heading_deg", "up_lab"), [(0.0, 2), (37.0, 1), (-120.0, 2)])
def test_the_trunks_midline_markers_give_up_and_forward(heading_deg: float, up_lab: int) -> None:
    rng = np.random.default_rng(3)
    to_lab = _lab(heading_deg, up_lab)
    labels = (*THORAX_L, "RUA1", "RUA2")
    points_l = np.array([*THORAX_L.values(), [0.0, -0.2, 0.3], [0.02, -0.21, 0.25]])
    rest = (points_l @ to_lab.T)[None] + rng.normal(0.0, 0.001, (50, len(labels), 3))
    up, how_up = up_axis(labels, rest, "z" if up_lab != 2 else "y")
    assert np.allclose(up, to_lab[:, 2]), (up, how_up)
    assert "CHECK" not in how_up and "lower trunk" in how_up
    forward, how = forward_axis(labels, rest, up, (), ())
    off = np.degrees(np.arccos(np.clip(forward @ to_lab[:, 0], -1.0, 1.0)))
    assert off < 1.0, (off, how)
    assert "sternum" in how and "CHECK" not in how


def test_without_the_sternum_forward_is_still_marked_a_guess() -> None:
    labels = ("C7", "T8", "RUA1")
    rest = np.array([[[-0.07, 0.0, 0.50], [-0.05, 0.0, 0.35], [0.0, -0.2, 0.3]]])
    up, how_up = up_axis(labels, rest, "y")  # T8 to C7 still shows up
    assert np.allclose(up, [0.0, 0.0, 1.0]), how_up
    _, how = forward_axis(labels, rest, up, (), ())
    assert "CHECK" in how


def test_the_datasets_rotation_is_the_subjects_mean_heading() -> None:
    """Three subjects' frames, up the lab's -z, facing 31, 35 and 42 degrees: the rotation
    written faces their circular mean (36.0), and its spread is the farthest's 6 degrees;
    a subject whose up differs is left out of the mean (and shows in the spread). Before, the
    first subject's frame was written for all."""
    from mocapik.survey.frame import LabFrame, heading_words
    from mocapik.survey.toml_out import dataset_rotation

    up = np.array([0.0, 0.0, -1.0])

    def frame(deg: float, up: np.ndarray = up) -> tuple[LabFrame, list, list]:  # type: ignore[type-arg]
        a = np.radians(deg)
        forward = np.array([np.cos(a), np.sin(a), 0.0]) if up[2] else np.array(
            [np.cos(a), 0.0, np.sin(a)])  # fmt: skip
        return LabFrame(np.stack([forward, np.cross(up, forward), up]), "", ""), [], []

    rot, spread = dataset_rotation({"S1": frame(31.0), "S2": frame(35.0), "S3": frame(42.0)})
    assert np.allclose(rot @ rot.T, np.eye(3)) and np.isclose(np.linalg.det(rot), 1.0)
    assert np.allclose(rot[2], up)
    heading = np.degrees(np.arctan2(rot[0, 1], rot[0, 0]))
    assert heading == pytest.approx(np.mean([31.0, 35.0, 42.0]), abs=0.05), heading
    assert spread == pytest.approx(6.0, abs=0.05)
    assert heading_words(rot[0], rot[2]).startswith("-36.0 degrees from +x")  # seen from -z
    other = frame(10.0, np.array([0.0, 1.0, 0.0]))
    rot2, spread2 = dataset_rotation({"S1": frame(31.0), "S2": frame(35.0), "S3": other})
    assert np.degrees(np.arctan2(rot2[0, 1], rot2[0, 0])) == pytest.approx(33.0, abs=0.05)
    assert spread2 > 45.0


@pytest.mark.parametrize(("heading_deg", "up_lab"), [(35.0, 2), (-97.8, 1), (170.0, 2)])
def test_the_reaches_and_their_targets_give_the_heading(heading_deg: float, up_lab: int) -> None:
    """28 fingertip ends 1 cm (RMS per axis) off their targets (the paper's 0-90 degrees of
    azimuth, 60 and 95 cm, two heights), in a lab turned ``heading_deg`` and shifted: the turn
    found is within 0.5 degrees, the fit's RMS about the 1.7 cm put in. Fewer than 3 reaches,
    or targets bunched within 10 cm, fix no heading; targets in inches fit far worse than
    reach_heading.MAX_FIT_RMS_M."""
    from mocapik.ingest.reach_heading import MAX_FIT_RMS_M, heading_from_targets

    rng = np.random.default_rng(8)
    to_lab = _lab(heading_deg, up_lab)  # columns: L's axes in the lab
    az = np.radians(np.tile(np.repeat([0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0], 2), 2))
    dist = np.tile([0.6, 0.95], 14)
    height = np.repeat([0.13, 0.63], 14)
    targets = np.stack([dist * np.cos(az), -dist * np.sin(az), height], axis=1)
    ends = (targets + rng.normal(0.0, 0.01, targets.shape)) @ to_lab.T + [1.2, -0.4, 0.9]
    forward, rms = heading_from_targets(ends, targets, to_lab[:, 2])
    off = np.degrees(np.arccos(np.clip(forward @ to_lab[:, 0], -1.0, 1.0)))
    assert off < 0.5, off
    assert 0.01 < rms < 0.025, rms
    assert heading_from_targets(ends[:2], targets[:2], to_lab[:, 2]) is None
    bunched = 0.02 * (targets - targets.mean(axis=0)) + targets.mean(axis=0)
    assert heading_from_targets(bunched @ to_lab.T, bunched, to_lab[:, 2]) is None
    _, inches = heading_from_targets(ends, targets / 0.0254, to_lab[:, 2])
    assert inches > 10 * MAX_FIT_RMS_M


def test_a_fingertip_marker_is_known_by_its_common_labels() -> None:
    """FT, Plug-in Gait's RFIN and the spellings labs use for a finger's marker, in any case and
    with separators; a hand cluster's markers are none."""
    from mocapik.ingest.reach_heading import fingertip_label

    for labels, expect in ((["HAND1", "R_Finger"], "R_Finger"), (["C7", "RFIN"], "RFIN"),
                           (["Index-Tip"], "Index-Tip"), (["r.fin"], "r.fin"),
                           (["HAND1", "HAND2", "RWRA"], None)):  # fmt: skip
        assert fingertip_label(labels) == expect, labels
