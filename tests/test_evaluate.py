"""Time normalisation and the per-trial errors, against plain per-joint ``np.interp`` loops."""

import numpy as np
import pandas as pd
import pytest

from mocapik.evaluate import error_arrays, normalise_time
from mocapik.linkage import build_linkage
from mocapik.measured import MeasuredTrials
from mocapik.simulation import SimulatedTrials


def _reference(q: np.ndarray, n_points: int = 101) -> np.ndarray:
    u_old, u_new = np.linspace(0.0, 1.0, len(q)), np.linspace(0.0, 1.0, n_points)
    return np.stack([np.interp(u_new, u_old, q[:, j]) for j in range(q.shape[1])], axis=1)


@pytest.mark.parametrize("n_old", [1, 2, 3, 7, 100, 101, 102, 157, 1000])
def test_normalise_time_is_np_interp_to_the_bit(n_old: int) -> None:
    q = np.random.default_rng(n_old).normal(size=(n_old, 14))
    np.testing.assert_array_equal(normalise_time(q), _reference(q))
    batch = np.stack([q, 2.0 * q])  # leading axes: each path on its own
    np.testing.assert_array_equal(normalise_time(batch)[1], _reference(2.0 * q))


def test_error_arrays_match_a_loop_over_trials() -> None:
    rng = np.random.default_rng(3)
    lengths = np.array([40, 55, 40, 61, 55, 3])  # repeated lengths share a group
    pads = rng.integers(0, 9, size=(len(lengths), 2))
    starts = np.concatenate([[0], np.cumsum(lengths + pads.sum(axis=1))])
    table = pd.DataFrame({"subject_id": "S01", "onset_index": pads[:, 0],
                          "offset_index": pads[:, 0] + lengths - 1})  # fmt: skip
    measured = MeasuredTrials(
        table=table, time_s=np.zeros(starts[-1]), q_rad=rng.normal(size=(starts[-1], 14)),
        fingertip_m=np.zeros((starts[-1], 3)), residual_rms_mm=np.zeros(starts[-1]),
        residual_max_mm=np.zeros(starts[-1]), trial_start=starts,
        linkages={"S01": build_linkage(stature_m=1.7)}, sampling_hz=100.0,
    )  # fmt: skip
    t_max = int(lengths.max())
    sim = SimulatedTrials(models=("manual", "visual", "coordinated"),
                          q_rad=rng.normal(size=(3, len(lengths), t_max, 14)),
                          n_samples=lengths, flags=np.zeros((3, len(lengths)), np.int64),
                          max_error_m=np.zeros((3, len(lengths))),
                          max_error_image=np.zeros((3, len(lengths))))  # fmt: skip
    rms, end = error_arrays(measured, sim)
    for i, k in enumerate(lengths):
        meas = measured.q_rad[measured.movement(i)]
        assert len(meas) == k
        for m in range(3):
            pred = sim.q_rad[m, i, :k]
            diff = _reference(pred) - _reference(meas)
            np.testing.assert_array_equal(rms[m, i], np.sqrt(np.mean(diff**2, axis=0)))
            np.testing.assert_array_equal(end[m, i], pred[-1] - meas[-1])
