"""Benchmark: ingest + reconstruction at paper size, against OpenSim and scipy (issue 4).

    python bench/reconstruct.py --json OUT.json

(a) mocapik: ingest and reconstruct the built-in synthetic dataset (840 trials) as
    ``mocapik run`` does (``--workers`` processes, one subject per task), timed over
    ``--repeats`` runs after a warm-up (medians; frames per second from the reconstruction
    alone, rerun on the cleaned trials);
(b) OpenSim 4.6's InverseKinematicsSolver on the exported .osim and .trc of ``--opensim-trials``
    trials spread over the dataset, and on the same trials of the same subjects, motion and
    tracker noise without the landmark digitising error (``mocapik synth --no-digitising``,
    generated once): the issue's accuracy targets hold for tracker noise, the digitising
    error's constant per-subject offsets are reported apart (``*_with_digitising_error``);
(b2) biorbd's extended-Kalman-filter marker IK (``KalmanReconsMarkers``) on the same frames,
    its model written from each subject's linkage (tests/oracles/biorbd_ik.py, FK checked
    against mocapik's to 1e-12), one thread, against mocapik's reconstruction on one process
    (``--repeats`` runs of each, interleaved; their medians count);
(d) the optical variant (bench/optical.py, also run alone): synthetic C3D markers with skin motion
    and occlusions, mocapik and OpenSim's IK given the same markers, joint by joint (``optical_*``);
(c) ``scipy.optimize.least_squares`` per sample (the same residuals as mocapik's landmark
    pass, warm-started) on ``--scipy-samples`` samples. Frames
    per second of each; accuracy (RMS error per joint against the truth, max over joints, on the
    OpenSim trials) of mocapik and OpenSim. Needs the test extra (opensim).
"""

from __future__ import annotations

import argparse
import platform
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import report
from optical import DETERMINED, REDUNDANT, head_rms_deg, optical_against_opensim, truth_at
from threadpoolctl import threadpool_limits

from mocapik.export import trc_text
from mocapik.ingest.load import IngestResult, ingest
from mocapik.joints import JOINT_NAMES, LIMITS_RAD
from mocapik.linkage import forward_kinematics
from mocapik.osim import to_osim
from mocapik.parallel import Execution, default_workers
from mocapik.pipeline.config import StageParams, load_config, stage_params
from mocapik.pipeline.record import TaskMap
from mocapik.pipeline.subjects import ingest_and_reconstruct, reconstruct_ingested
from mocapik.reconstruct.solve import Reconstruction, reconstruct
from mocapik.synth.builtin import BUILTIN_OPTIONS, builtin_dataset
from tests.oracles import biorbd_ik
from tests.oracles.opensim_ik import solve

TARGETS = {"ratio_over_opensim": (">=", 100.0), "seconds_ingest_and_reconstruct": ("<", 5.0),
           "joints_determined_at_least_as_accurate": (">=", 11),
           "ratio_over_biorbd": (">=", 50.0),
           "joints_determined_at_least_as_accurate_as_biorbd": (">=", 11)}
def _against_opensim(res: IngestResult, rec: Reconstruction, truth: pd.DataFrame,
                     n_trials: int) -> tuple[dict[str, object], float, int]:  # fmt: skip
    """Accuracy against the truth of mocapik's, OpenSim's and biorbd's IK on ``n_trials``
    trials spread over ``res`` (an ingest) and ``rec`` (its reconstruction): the figures,
    OpenSim's seconds and its frames (biorbd's are timed by
    :func:`_one_thread_against_biorbd`)."""
    picks = np.linspace(0, len(res.trials) - 1, n_trials).round().astype(int)
    err_os, err_mk, q_os_all, q_mk_all, q_ref_all = [], [], [], [], []
    err_bd, q_bd_all, err_mk_bd, q_mk_bd, q_ref_bd = [], [], [], [], []
    ax_all: list[np.ndarray] = []
    ax_bd: list[np.ndarray] = []
    diverged = 0
    t_os, n_os = 0.0, 0
    with tempfile.TemporaryDirectory() as tmp:
        models = _biorbd_models(res, rec, picks, Path(tmp))
        for k in picks:
            trial = res.trials[k]
            (Path(tmp) / "m.osim").write_text(to_osim(rec.linkages[trial.subject_id]))
            (Path(tmp) / "m.trc").write_text(trc_text("m", trial.poses.time_s, trial.landmarks_m,
                                                      100.0))  # fmt: skip
            t0 = time.perf_counter()
            q_os, times = solve(Path(tmp) / "m.osim", Path(tmp) / "m.trc")
            t_os += time.perf_counter() - t0
            n_os += len(times)
            with threadpool_limits(limits=1):
                q_bd = biorbd_ik.solve(models[trial.subject_id], trial.landmarks_m,
                                       res.dataset.spec.sampling_hz)  # fmt: skip
            ref = truth_at(truth, trial.subject_id, trial.trial_id, times)
            q_mk = rec.q_rad[rec.trial_start[k] : rec.trial_start[k + 1]]
            err_os.append(q_os - ref)
            err_mk.append(q_mk - ref)
            if np.all(np.isfinite(q_bd)) and np.abs(q_bd).max() < 4.0 * np.pi:
                err_bd.append(q_bd - ref)
                q_bd_all.append(q_bd)
                err_mk_bd.append(q_mk - ref)  # mocapik on the same trials, for the comparison
                q_mk_bd.append(q_mk)
                q_ref_bd.append(ref)
                ax_bd.append(np.broadcast_to(rec.linkages[trial.subject_id].joint_axis,
                                             (len(ref), 14, 3)))  # fmt: skip
            else:  # the filter ran away (the neck-head chain's unobserved turn, unbounded)
                diverged += 1
            q_os_all.append(q_os)
            q_mk_all.append(q_mk)
            q_ref_all.append(ref)
            ax_all.append(np.broadcast_to(rec.linkages[trial.subject_id].joint_axis,
                                          (len(ref), 14, 3)))  # fmt: skip
    # Per trial and joint, mocapik's RMS error minus OpenSim's [deg]: its mean over the trials
    # and that mean's standard error say whether a gap is more than the trials' scatter.
    per_trial = np.rad2deg(np.array([np.sqrt(np.mean(a**2, axis=0)) - np.sqrt(np.mean(b**2, axis=0))
                                     for a, b in zip(err_mk, err_os, strict=True)]))  # fmt: skip
    gap_mean = per_trial.mean(axis=0)
    gap_se = per_trial.std(axis=0, ddof=1) / np.sqrt(len(per_trial))
    rms_os = np.rad2deg(np.sqrt(np.mean(np.concatenate(err_os) ** 2, axis=0)))
    rms_mk = np.rad2deg(np.sqrt(np.mean(np.concatenate(err_mk) ** 2, axis=0)))
    ref_all = np.concatenate(q_ref_all)
    axes_all, axes_bd = np.concatenate(ax_all), np.concatenate(ax_bd)
    head_mk = head_rms_deg(np.concatenate(q_mk_all), ref_all, axes_all)
    head_os = head_rms_deg(np.concatenate(q_os_all), ref_all, axes_all)
    rms_bd = np.rad2deg(np.sqrt(np.mean(np.concatenate(err_bd) ** 2, axis=0)))
    ref_bd = np.concatenate(q_ref_bd)
    head_bd = head_rms_deg(np.concatenate(q_bd_all), ref_bd, axes_bd)
    rms_mk_bd = np.rad2deg(np.sqrt(np.mean(np.concatenate(err_mk_bd) ** 2, axis=0)))
    head_mk_bd = head_rms_deg(np.concatenate(q_mk_bd), ref_bd, axes_bd)
    keep = [j for j in range(14) if j not in REDUNDANT]
    figures: dict[str, object] = {
        "rms_deg_max_mocapik": float(rms_mk.max()), "rms_deg_max_opensim": float(rms_os.max()),
        "rms_deg_max_observable_mocapik": float(rms_mk[keep].max()),
        "rms_deg_max_observable_opensim": float(rms_os[keep].max()),
        "rms_deg_mocapik": dict(zip(JOINT_NAMES, rms_mk.round(3).tolist(), strict=True)),
        "rms_deg_opensim": dict(zip(JOINT_NAMES, rms_os.round(3).tolist(), strict=True)),
        "opensim_frames_compared": n_os, "opensim_trials_compared": len(picks),
        "joints_mocapik_at_least_as_accurate": int(np.sum(rms_mk <= rms_os)),
        "rms_deg_head_orientation_mocapik": head_mk,
        "rms_deg_head_orientation_opensim": head_os,
        "joints_determined_at_least_as_accurate": int(np.sum(rms_mk[DETERMINED]
                                                             <= rms_os[DETERMINED])
                                                      + (head_mk <= head_os)),
        "joints_determined_of": len(DETERMINED) + 1,
        "per_trial_rms_gap_deg_mocapik_minus_opensim": {
            JOINT_NAMES[j]: [round(float(gap_mean[j]), 4), round(float(gap_se[j]), 4)]
            for j in DETERMINED},  # [mean, standard error] over the trials compared
        "rms_deg_biorbd": dict(zip(JOINT_NAMES, rms_bd.round(3).tolist(), strict=True)),
        "rms_deg_head_orientation_biorbd": head_bd,
        "rms_deg_mocapik_on_biorbds_trials": dict(zip(JOINT_NAMES, rms_mk_bd.round(3).tolist(),
                                                      strict=True)),
        "joints_determined_at_least_as_accurate_as_biorbd": int(
            np.sum(rms_mk_bd[DETERMINED] <= rms_bd[DETERMINED]) + (head_mk_bd <= head_bd)),
        "biorbd_trials_diverged": diverged,
    }  # fmt: skip
    return figures, t_os, n_os


def _biorbd_models(res: IngestResult, rec: Reconstruction, picks: np.ndarray,
                   folder: Path) -> dict[str, object]:  # fmt: skip
    """biorbd's model of each subject of the trials ``picks``, written under ``folder``."""
    models: dict[str, object] = {}
    for sid in sorted({res.trials[k].subject_id for k in picks}):
        (folder / sid).mkdir()
        models[sid] = biorbd_ik.load(rec.linkages[sid], folder / sid)
    return models


def _one_thread_against_biorbd(res: IngestResult, rec: Reconstruction, params: StageParams,
                               n_trials: int, repeats: int) -> tuple[list[float], list[float]]:
    """Seconds of mocapik's whole reconstruction on one process and one thread, and of
    biorbd's filter on the ``n_trials`` trials :func:`_against_opensim` compares, ``repeats``
    runs of each, interleaved (this machine is shared: their ratio should not depend on which
    ran at a busier moment). biorbd's models are built untimed, once per subject."""
    picks = np.linspace(0, len(res.trials) - 1, n_trials).round().astype(int)
    one, bd = [], []
    with tempfile.TemporaryDirectory() as tmp, threadpool_limits(limits=1):
        models = _biorbd_models(res, rec, picks, Path(tmp))
        for _ in range(repeats):
            t0 = time.perf_counter()
            again = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds,
                                params.reconstruct)  # fmt: skip
            one.append(time.perf_counter() - t0)
            assert np.array_equal(again.q_rad, rec.q_rad)
            t0 = time.perf_counter()
            for k in picks:
                trial = res.trials[k]
                biorbd_ik.solve(models[trial.subject_id], trial.landmarks_m,
                                res.dataset.spec.sampling_hz)  # fmt: skip
            bd.append(time.perf_counter() - t0)
    return one, bd


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--opensim-trials", type=int, default=84,
                        help="trials compared with OpenSim, spread evenly over the dataset "
                             "(every subject's digitising error is in its joints' error: too "
                             "few trials and one subject decides a joint)")
    parser.add_argument("--scipy-samples", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=3,
                        help="timed runs of ingest + reconstruct (after a warm-up); their "
                             "medians count")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        help="a pipeline parameter, stage.key=value (repeatable), e.g. "
                             "reconstruct.orientation_weight=0.1")
    parser.add_argument("--workers", type=int, default=default_workers(),
                        help="worker processes (as mocapik run; default every core)")
    args = parser.parse_args()
    root = builtin_dataset()
    truth = pd.read_parquet(root / "truth" / "joint_angles.parquet")

    execution = Execution(workers=args.workers)
    params = stage_params(load_config(overrides=args.overrides, validate=False))
    runs: list[tuple[float, float]] = []  # (ingest, reconstruct) [s]
    with tempfile.TemporaryDirectory() as tmp:
        # As `mocapik run` does it: one task per subject, which cleans the subject's trials,
        # writes them to a folder and reconstructs them, with one BLAS thread; then the
        # reconstruction alone, from that folder (as a rerun with new reconstruct parameters
        # does). The first round warms the caches; medians of the others count (this
        # machine is shared), the two kinds of run interleaved.
        folder = Path(tmp) / "ingest"
        for k in range(1 + args.repeats):
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir()
            with threadpool_limits(limits=1, user_api="blas"):
                start = time.perf_counter()
                manifest, outcomes = ingest_and_reconstruct(root, folder, params,
                                                            TaskMap(execution))  # fmt: skip
                mid = time.perf_counter()
                again = reconstruct_ingested(manifest, folder, params, TaskMap(execution))
                end = time.perf_counter()
            if k > 0:
                runs.append((mid - start, end - mid))
    t_total = float(np.median([r[0] for r in runs]))
    t_reconstruct = float(np.median([r[1] for r in runs]))
    t_ingest = t_total - t_reconstruct
    staged_q = np.concatenate([o.measured.q_rad for o in outcomes if o.measured is not None])
    assert np.array_equal(staged_q, np.concatenate([o.measured.q_rad for o in again
                                                    if o.measured is not None]))  # fmt: skip
    n_frames = len(staged_q)
    res = ingest(root, execution=execution)  # the trials in memory, for the comparisons
    rec = reconstruct(res.trials, res.anthropometry, res.dataset.spec.birds, params.reconstruct)
    assert np.array_equal(rec.q_rad, staged_q), "in-memory and streamed stages differ"

    compared, t_os, n_os = _against_opensim(res, rec, truth, args.opensim_trials)
    one_process, biorbd_runs = _one_thread_against_biorbd(res, rec, params, args.opensim_trials,
                                                          args.repeats)  # fmt: skip
    t_one, t_bd = float(np.median(one_process)), float(np.median(biorbd_runs))
    # The accuracy targets hold for tracker noise without the digitising error (a
    # constant per subject, reported apart): the same subjects, motion and tracker noise.
    plain_root = builtin_dataset(replace(BUILTIN_OPTIONS, digitising=False))
    plain = ingest(plain_root, execution=execution)
    plain_rec = reconstruct(plain.trials, plain.anthropometry, plain.dataset.spec.birds,
                            params.reconstruct)  # fmt: skip
    plain_truth = pd.read_parquet(plain_root / "truth" / "joint_angles.parquet")
    accuracy, _, _ = _against_opensim(plain, plain_rec, plain_truth, args.opensim_trials)
    picks = np.linspace(0, len(res.trials) - 1, args.opensim_trials).round().astype(int)

    # scipy: landmark residuals per sample, warm-started, bounds = limits.
    trial = res.trials[picks[len(picks) // 2]]
    linkage = rec.linkages[trial.subject_id]
    lm = trial.landmarks_m[:, 1:]
    q = rec.q_rad[rec.trial_start[picks[len(picks) // 2]]].copy()
    n_sc = min(args.scipy_samples, len(lm))
    t0 = time.perf_counter()
    for i in range(n_sc):
        def residual(x: np.ndarray, i: int = i) -> np.ndarray:
            pos, _ = forward_kinematics(linkage, x)
            return (pos[1:] - lm[i]).reshape(-1)

        q = least_squares(residual, np.clip(q, LIMITS_RAD[:, 0], LIMITS_RAD[:, 1]),
                          bounds=(LIMITS_RAD[:, 0], LIMITS_RAD[:, 1])).x  # fmt: skip
    t_sc = time.perf_counter() - t0

    figures = {
        "trials": len(res.trials), "frames": n_frames,
        "seconds_ingest": t_ingest, "seconds_ingest_and_reconstruct": t_total,
        "seconds_ingest_and_reconstruct_runs": [round(r[0], 3) for r in runs],
        "seconds_reconstruct_runs": [round(r[1], 3) for r in runs],
        "frames_per_s_mocapik": n_frames / t_reconstruct,
        "frames_per_s_opensim": n_os / t_os,
        "frames_per_s_scipy": n_sc / t_sc,
        "ratio_over_opensim": (n_frames / t_reconstruct) / (n_os / t_os),
        "frames_per_s_mocapik_one_process": n_frames / t_one,
        "frames_per_s_biorbd": n_os / t_bd,
        "ratio_over_biorbd": (n_frames / t_one) / (n_os / t_bd),
        "seconds_one_process_runs": [round(t, 3) for t in one_process],
        "seconds_biorbd_runs": [round(t, 3) for t in biorbd_runs],
        "biorbd": "KalmanReconsMarkers on the landmarks (HPT left out, as OpenSim weighs it 0), "
                  "one thread, from the seated start posture (tests/oracles/biorbd_ik.py)",
        **accuracy,
        **{f"{k}_with_digitising_error": v for k, v in compared.items()},
        "accuracy_dataset": "the built-in subjects, motion and tracker noise without the 2 mm "
                            "landmark digitising error (mocapik synth --no-digitising); "
                            "*_with_digitising_error: the built-in dataset",
        "residual_mm_median_mocapik": float(np.median(rec.residual_rms_mm)),
        "geometry": "calibrated from each subject's static trial (mocapik and OpenSim alike)",
        "overrides": args.overrides,
        "machine": platform.platform(),
    }  # fmt: skip
    figures.update(optical_against_opensim(4, 24))  # (d): bench/optical.py
    report(figures, TARGETS, args.json)


if __name__ == "__main__":
    main()
