"""The ingest's Butterworth filter against scipy.signal's (the oracle: butter, sosfiltfilt)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from mocapik.ingest.lowpass import butterworth_sos, filtfilt


@pytest.mark.parametrize("order", range(1, 11))
def test_butterworth_is_scipys_filter(order: int) -> None:
    rng = np.random.default_rng(order)
    for cutoff in (0.004, 0.024, 0.12, 0.5, 0.73, 0.97):
        ours, oracle = butterworth_sos(order, cutoff), scipy.signal.butter(order, cutoff,
                                                                            output="sos")
        assert ours.shape == oracle.shape
        if order % 2 == 0:  # the same sections, to rounding
            np.testing.assert_allclose(ours, oracle, rtol=1e-12, atol=1e-300)
        _, h_ours = scipy.signal.sosfreqz(ours, worN=64)
        _, h_oracle = scipy.signal.sosfreqz(oracle, worN=64)
        np.testing.assert_allclose(h_ours, h_oracle, rtol=1e-9, atol=1e-12)
        signal = np.cumsum(rng.normal(size=(150, 3, 7)), axis=0) + 40.0
        if len(signal) <= 3 * (2 * len(ours) + 1):
            continue
        got, want = filtfilt(ours, signal), scipy.signal.sosfiltfilt(oracle, signal, axis=0)
        assert got.shape == signal.shape
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())


def test_filtfilt_is_sosfiltfilt_on_the_ingests_filter() -> None:
    """The default: order 2 at 6 Hz of 100 Hz samples, a trial's (T, B, 7) poses."""
    rng = np.random.default_rng(3)
    sos = butterworth_sos(2, 6.0 / 50.0)
    poses = np.cumsum(rng.normal(size=(175, 5, 7)), axis=0)
    got = filtfilt(sos, poses)
    want = scipy.signal.sosfiltfilt(sos, poses, axis=0)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    const = np.full((40, 2), 3.25)
    np.testing.assert_allclose(filtfilt(sos, const), const, rtol=1e-13)  # the steady state


def test_too_short_to_filter_is_said() -> None:
    sos = butterworth_sos(4, 0.2)  # 2 sections: 15 samples of extension each side
    with pytest.raises(ValueError, match="15 samples are too few to filter: the filter's ends "
                                         "take 15 samples each"):  # fmt: skip
        filtfilt(sos, np.zeros((15, 3)))
    assert filtfilt(sos, np.zeros((16, 3))).shape == (16, 3)
    with pytest.raises(ValueError, match="cut-off in \\(0, 1\\)"):
        butterworth_sos(2, 1.0)


def test_a_trial_too_short_for_the_filters_ends_is_set_aside_saying_so(tiny_clean: Path) -> None:
    import pandas as pd

    from mocapik.ingest.cleaning import CleaningParams, clean_records
    from mocapik.ingest.dataset_toml import read_spec
    from mocapik.ingest.reader import read_records
    from mocapik.ingest.records import TrialError

    spec = read_spec(tiny_clean)
    trials = pd.read_csv(tiny_clean / "trials.csv")
    rows, notes = read_records(tiny_clean / trials["file"].iloc[0], spec)
    middle = float(np.median(rows[:, 0]))  # the reach under way: every bird moves
    first = rows[(rows[:, 0] >= middle) & (rows[:, 0] < middle + 24.5 / spec.sampling_hz)]
    order_10 = CleaningParams(filter_order=10, min_samples=10)  # 5 sections: 33 a side
    with pytest.raises(TrialError, match=r"2[0-9] samples are too few to filter: the filter's "
                                         r"ends take 33 samples each \(an order-10 filter"):
        clean_records(first, spec, order_10, notes)
    assert 20 <= len(clean_records(first, spec, CleaningParams(min_samples=10), notes).time_s) < 26
