"""Simulated angles kept in files a run of trials at a time: the same numbers as in memory."""

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mocapik.evaluate import trial_errors
from mocapik.linkage import build_linkage
from mocapik.measured import MeasuredTrials, trial_range
from mocapik.pipeline.runner import load_stage, run_pipeline
from mocapik.sim_store import StoredSimulation, chunk_bounds, store_simulation
from mocapik.simulation import SimulatedTrials
from mocapik.verdict import path_scores

MODELS = ("manual", "visual", "coordinated")


def _trials(seed: int = 5) -> tuple[MeasuredTrials, SimulatedTrials]:
    """Eleven trials of uneven lengths, their angles random; the simulation padded as the
    engine pads (each trial's last posture repeated)."""
    rng = np.random.default_rng(seed)
    lengths = np.array([12, 30, 7, 30, 21, 2, 16, 9, 30, 5, 18])
    pads = rng.integers(0, 5, size=(len(lengths), 2))
    starts = np.concatenate([[0], np.cumsum(lengths + pads.sum(axis=1))])
    table = pd.DataFrame({"subject_id": "S01", "trial_id": [f"T{i:02d}" for i in range(11)],
                          "target_azimuth_deg": 15.0 * np.arange(11), "target_height": "eye",
                          "target_distance_cm": 60.0, "repetition": 1, "onset_index": pads[:, 0],
                          "offset_index": pads[:, 0] + lengths - 1})  # fmt: skip
    measured = MeasuredTrials(
        table=table, time_s=np.arange(starts[-1]) / 100.0,
        q_rad=rng.normal(size=(starts[-1], 14)), fingertip_m=np.zeros((starts[-1], 3)),
        residual_rms_mm=np.zeros(starts[-1]), residual_max_mm=np.zeros(starts[-1]),
        trial_start=starts, linkages={"S01": build_linkage(stature_m=1.7)}, sampling_hz=100.0,
    )  # fmt: skip
    q = rng.normal(size=(3, len(lengths), int(lengths.max()), 14))
    for i, k in enumerate(lengths):
        q[:, i, k:] = q[:, i, k - 1 : k]
    sim = SimulatedTrials(MODELS, q, lengths, rng.integers(0, 4, size=(3, 11)),
                          rng.random((3, 11)), rng.random((3, 11)))  # fmt: skip
    return measured, sim


def _stored(sim: SimulatedTrials, folder: Path, size: int) -> StoredSimulation:
    """``sim`` stored ``size`` trials a file, each run padded to its own longest trial."""

    def run(a: int, b: int) -> SimulatedTrials:
        t = int(sim.n_samples[a:b].max())
        part = sim.part(a, b)
        return SimulatedTrials(MODELS, part.q_rad[:, :, :t].copy(), part.n_samples, part.flags,
                               part.max_error_m, part.max_error_image)  # fmt: skip

    return store_simulation(len(sim.n_samples), MODELS, run, folder, size=size)


def test_chunk_bounds_cover_every_trial_once() -> None:
    assert chunk_bounds(11, 4).tolist() == [0, 4, 8, 11]
    assert chunk_bounds(8, 4).tolist() == [0, 4, 8]
    assert chunk_bounds(0, 4).tolist() == [0]


@pytest.mark.parametrize("size", [1, 4, 11, 50])
def test_stored_angles_are_the_simulated_ones(tmp_path: Path, size: int) -> None:
    _, sim = _trials()
    stored = _stored(sim, tmp_path, size)
    assert len(list(tmp_path.glob("q_*.npy"))) == -(-11 // size)
    np.testing.assert_array_equal(stored.flags, sim.flags)
    np.testing.assert_array_equal(stored.n_samples, sim.n_samples)
    for a, b in [(0, 11), (2, 9), (3, 4), (5, 6), (10, 11)]:  # across the files' bounds
        part = stored.part(a, b)
        for m, model in enumerate(MODELS):
            for i in range(a, b):
                k = int(sim.n_samples[i])
                np.testing.assert_array_equal(part.q_rad[m, i - a, :k], sim.q_rad[m, i, :k])
                # past its end a trial holds its last posture, however its file was padded
                np.testing.assert_array_equal(part.q_rad[m, i - a, k:],
                                              np.broadcast_to(sim.q_rad[m, i, k - 1],
                                                              part.q_rad[m, i - a, k:].shape))
                np.testing.assert_array_equal(stored.path(model, i), sim.path(model, i))
            np.testing.assert_array_equal(stored.movement_rows(m, a, b),
                                          sim.movement_rows(m, a, b))  # fmt: skip


def test_errors_and_scores_from_files_are_those_from_memory(tmp_path: Path) -> None:
    measured, sim = _trials()
    stored = _stored(sim, tmp_path, 4)
    pd.testing.assert_frame_equal(trial_errors(measured, stored), trial_errors(measured, sim))
    keep = np.array([True, False] * 5 + [True])
    pd.testing.assert_frame_equal(path_scores(measured, stored, keep),
                                  path_scores(measured, sim, keep))  # fmt: skip


def test_trial_range_is_the_trials_it_names() -> None:
    measured, _ = _trials()
    part = trial_range(measured, 3, 7)
    assert part.table["trial_id"].tolist() == ["T03", "T04", "T05", "T06"]
    for i in range(4):
        np.testing.assert_array_equal(part.q_rad[part.movement(i)],
                                      measured.q_rad[measured.movement(i + 3)])  # fmt: skip


def test_a_moved_output_folder_still_finds_its_stored_angles(tmp_path: Path,
                                                             tiny_clean: Path) -> None:  # fmt: skip
    first = tmp_path / "first"
    run_pipeline(tiny_clean, first, until="verdict")
    moved = tmp_path / "moved"
    shutil.move(first, moved)  # the stored angles' old folder is gone
    result = run_pipeline(tiny_clean, moved)  # the report reads them from the cache
    assert "simulate" in result.stages_cached and "report" in result.stages_run
    sim = load_stage(tiny_clean, moved, "simulate").sim
    assert sim.folder.is_relative_to(moved)
    fresh = tmp_path / "fresh"
    run_pipeline(tiny_clean, fresh, until="evaluate")  # what the two files come from
    for name in ("data/simulated.parquet", "tables/trial_errors.csv"):
        assert (moved / name).read_bytes() == (fresh / name).read_bytes(), name


def test_stored_measurement_is_the_one_in_memory(tmp_path: Path) -> None:
    """Two subjects written a file each read back as one: every accessor agrees with the
    trials concatenated in memory, across the files' bound and after a selection."""
    from mocapik.measured import concat_measured, save_measured
    from mocapik.measured_store import stored_measured

    first, _ = _trials(5)
    second, _ = _trials(6)
    second = replace(second, table=second.table.assign(subject_id="S02"),
                     linkages={"S02": build_linkage(stature_m=1.8)},
                     residual_rms_mm=np.random.default_rng(1).random(len(second.time_s)))
    whole = concat_measured([first, second], 100.0)
    stored = stored_measured([save_measured(first, tmp_path / "a.npz"),
                              save_measured(second, tmp_path / "b.npz")], 100.0)  # fmt: skip
    assert stored.chunks() == [(0, 11), (11, 22)]
    np.testing.assert_array_equal(stored.residual_rms_mm, whole.residual_rms_mm)
    np.testing.assert_array_equal(stored.peak_speed_rad_s, whole.peak_speed_rad_s)
    for a, b in [(0, 22), (9, 14), (11, 12), (3, 3)]:
        got, want = stored.part(a, b), whole.part(a, b)
        for name in ("time_s", "q_rad", "fingertip_m", "residual_rms_mm", "trial_start"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), name)
        np.testing.assert_array_equal(stored.times(a, b), whole.times(a, b))
        pd.testing.assert_frame_equal(got.table, want.table)
    for i in (0, 10, 11, 21):
        for x, y in zip(stored.angles(i), whole.angles(i), strict=True):
            np.testing.assert_array_equal(x, y)
    keep = np.arange(22) % 3 != 1
    picked, in_memory = stored.select(keep), whole.select(keep)
    np.testing.assert_array_equal(picked.in_memory().q_rad, in_memory.q_rad)
    np.testing.assert_array_equal(picked.residual_rms_mm, in_memory.residual_rms_mm)
    np.testing.assert_array_equal(picked.part(5, 9).time_s, in_memory.part(5, 9).time_s)
    moved = tmp_path / "moved"
    moved.mkdir()
    for name in ("a.npz", "b.npz"):
        (tmp_path / name).rename(moved / name)
    np.testing.assert_array_equal(stored.with_folder(moved).in_memory().q_rad, whole.q_rad)
