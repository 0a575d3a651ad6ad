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
