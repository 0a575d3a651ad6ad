"""biorbd (pyomeca) as an oracle: mocapik's linkage as a .bioMod reproduces its kinematics, and
biorbd's Kalman marker IK recovers a known path from it (the anchor bench/reconstruct.py uses)."""

from pathlib import Path

import numpy as np

from mocapik.engine.scenarios import seated_start_posture
from mocapik.joints import LANDMARKS
from mocapik.linkage import Linkage, forward_kinematics

from .conftest import departing_linkage
from .oracles.biorbd_ik import MARKERS, load, markers, solve

FK_TOL_M = 1e-12  # the same sums in another order


def test_biomod_forward_kinematics_equals_mocapiks(linkage: Linkage, tmp_path: Path) -> None:
    model = load(linkage, tmp_path)
    rng = np.random.default_rng(5)
    keep = [LANDMARKS.index(name) for name in MARKERS]
    for q in rng.uniform(-1.2, 1.2, (40, 14)):
        np.testing.assert_allclose(markers(model, q), forward_kinematics(linkage, q)[0][keep],
                                   rtol=0, atol=FK_TOL_M)  # fmt: skip


def test_loading_a_model_leaves_the_locale_as_it_was(tmp_path: Path) -> None:
    import locale

    before = (locale.setlocale(locale.LC_ALL), locale.getpreferredencoding(False))
    load(departing_linkage(), tmp_path)
    assert (locale.setlocale(locale.LC_ALL), locale.getpreferredencoding(False)) == before


def test_biorbds_kalman_ik_recovers_a_known_path(tmp_path: Path) -> None:
    linkage = departing_linkage()
    t = np.linspace(0.0, 1.0, 100)[:, None]
    q = seated_start_posture()[None] + 0.1 * np.sin(2.0 * t * np.arange(1, 15)[None])
    path = forward_kinematics(linkage, q)[0]
    found = solve(load(linkage, tmp_path), path, 100.0)
    # The joints the landmarks determine, noise-free (the neck-head split is redundant). A
    # Kalman filter lags a fast turn a little: its RMS, not its worst sample, is the measure.
    determined = list(range(10))
    error_deg = np.degrees(found - q)[:, determined]
    rms = np.sqrt(np.mean(error_deg**2, axis=0))
    assert rms.max() < 0.5, rms  # measured 0.04-0.44 (torso axial rotation, clavicle)
    assert np.abs(error_deg).max() < 1.5
