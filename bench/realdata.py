"""Benchmark: real and paper-size marker data through import and reconstruction (issue 19).

    python bench/realdata.py --json OUT.json

(a) The real Plug-in Gait tennis serve (tests/data/kinematics_tennis_serve.c3d, its first
    0.8 s as the static trial, ``reconstruct.limits = "anatomical"``, ``[markers]
    follow_pelvis`` as ``--follow-pelvis`` says, "heading" by default: the server turns):
    mocapik's import and
    reconstruction, and OpenSim 4.6's InverseKinematicsSolver on the same landmarks (a .trc of
    the landmark paths mocapik's clusters give, and the .osim of the same calibrated linkage
    with the same limits), timed over ``--repeats`` interleaved runs (medians). Both residuals
    are the RMS over the 10 landmarks per frame (median over frames), computed the same way
    from each one's angles. mocapik also fits the clusters' orientations, which OpenSim is not
    given; the ``_landmarks_only`` figures are mocapik given what OpenSim is given
    (``reconstruct.orientation_weight = 0``): the same least-squares problem.
(b) A paper-size synthetic ``c3d-markers`` dataset (10 subjects x 28 targets x 3, a static
    trial each, generated once, not timed): import plus reconstruction as ``mocapik run`` does
    it (one task per subject, ``--workers`` processes), median of ``--repeats`` runs.

Needs the test extra (opensim).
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

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import report
from threadpoolctl import threadpool_limits

from mocapik.export import trc_text
from mocapik.ingest.load import ingest
from mocapik.linkage import forward_kinematics
from mocapik.osim import to_osim
from mocapik.parallel import Execution, default_workers
from mocapik.pipeline.config import load_config, stage_params
from mocapik.pipeline.record import TaskMap
from mocapik.pipeline.subjects import ingest_and_reconstruct
from mocapik.reconstruct.params import ReconstructParams
from mocapik.reconstruct.solve import IK_LANDMARKS, reconstruct
from mocapik.synth import SynthOptions, generate, write_dataset
from tests.oracles.opensim_ik import solve
from tests.test_c3d import tennis_dataset

# The residual target (mocapik <= OpenSim) as a difference, so that it can be checked alone.
TARGETS = {"ratio_over_opensim": (">=", 100.0), "seconds_paper_size_c3d": ("<", 5.0),
           "residual_mm_median_mocapik_minus_opensim": ("<=", 0.0),
           "residual_mm_median_mocapik_landmarks_only_minus_opensim": ("<=", 0.0)}


def _residual_mm(linkage: object, q: np.ndarray, landmarks_m: np.ndarray) -> np.ndarray:
    """Per frame, the RMS over the IK landmarks of model minus measured [mm]."""
    pos, _ = forward_kinematics(linkage, q)  # type: ignore[arg-type]
    d = pos[:, list(IK_LANDMARKS)] - landmarks_m[:, list(IK_LANDMARKS)]
    return np.asarray(np.sqrt(np.mean(np.sum(d**2, axis=-1), axis=-1)) * 1000.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=default_workers())
    parser.add_argument("--follow-pelvis", choices=("heading", "none"), default="heading")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="mocapik-realdata-") as tmp_name:
        tmp = Path(tmp_name)
        root, _ = tennis_dataset(tmp / "tennis")
        with (root / "dataset.toml").open("a") as toml:
            toml.write(f'[markers]\nfollow_pelvis = "{args.follow_pelvis}"\n')
        config = load_config(overrides=["reconstruct.limits=anatomical"])
        ing = ingest(root)
        params: ReconstructParams = stage_params(config).reconstruct.for_recording(
            markers=ing.dataset.spec.birds_are_technical_clusters)  # as the pipeline does
        landmarks_only = replace(params, orientation_weight=0.0)
        trial = ing.trials[0]
        t_mk, t_os, t_import, t_lm = [], [], [], []
        rec = rec_lm = None
        q_os = np.empty(0)
        for _ in range(1 + args.repeats):  # the first round warms the caches
            start = time.perf_counter()
            ing = ingest(root)
            mid = time.perf_counter()
            rec = reconstruct(ing.trials, ing.anthropometry, ing.dataset.spec.birds, params)
            end = time.perf_counter()
            rec_lm = reconstruct(ing.trials, ing.anthropometry, ing.dataset.spec.birds,
                                 landmarks_only)  # fmt: skip
            t_lm.append(time.perf_counter() - end)
            (tmp / "m.osim").write_text(to_osim(rec.linkages["S1"]))
            (tmp / "m.trc").write_text(trc_text("m", trial.poses.time_s, trial.landmarks_m,
                                                50.0))  # fmt: skip
            t0 = time.perf_counter()
            q_os, _ = solve(tmp / "m.osim", tmp / "m.trc")
            t_os.append(time.perf_counter() - t0)
            t_mk.append(end - mid)
            t_import.append(mid - start)
        assert rec is not None and rec_lm is not None
        frames = len(rec.q_rad)
        linkage = rec.linkages["S1"]
        resid_mk = _residual_mm(linkage, rec.q_rad, trial.landmarks_m)
        resid_os = _residual_mm(linkage, q_os, trial.landmarks_m)
        resid_lm = _residual_mm(linkage, rec_lm.q_rad, trial.landmarks_m)

        options = SynthOptions(geometry="departing", static=True, format="c3d-markers")
        paper = tmp / "paper"
        write_dataset(generate(options), paper)
        run_params = stage_params(load_config())
        seconds = []
        for k in range(1 + args.repeats):
            folder = tmp / f"ingest{k}"
            folder.mkdir()
            with threadpool_limits(limits=1, user_api="blas"):
                start = time.perf_counter()
                manifest, outcomes = ingest_and_reconstruct(
                    paper, folder, run_params, TaskMap(Execution(workers=args.workers)))
                seconds.append(time.perf_counter() - start)
            shutil.rmtree(folder)
        n_paper = sum(len(o.measured.q_rad) for o in outcomes if o.measured is not None)
    t_mk_s, t_os_s = float(np.median(t_mk[1:])), float(np.median(t_os[1:]))
    t_lm_s = float(np.median(t_lm[1:]))
    figures = {
        "tennis_frames": frames,
        "tennis_follow_pelvis": args.follow_pelvis,
        "frames_per_s_mocapik": frames / t_mk_s,
        "frames_per_s_opensim": len(q_os) / t_os_s,
        "ratio_over_opensim": (frames / t_mk_s) / (len(q_os) / t_os_s),
        "seconds_import_tennis": float(np.median(t_import[1:])),
        "residual_mm_median_mocapik": float(np.median(resid_mk)),
        "residual_mm_median_opensim": float(np.median(resid_os)),
        "residual_mm_max_mocapik": float(np.max(resid_mk)),
        "residual_mm_max_opensim": float(np.max(resid_os)),
        "residual_mm_median_mocapik_landmarks_only": float(np.median(resid_lm)),
        "residual_mm_max_mocapik_landmarks_only": float(np.max(resid_lm)),
        "residual_mm_median_mocapik_minus_opensim": float(np.median(resid_mk)
                                                          - np.median(resid_os)),
        "residual_mm_median_mocapik_landmarks_only_minus_opensim": float(
            np.median(resid_lm) - np.median(resid_os)),
        "frames_per_s_mocapik_landmarks_only": frames / t_lm_s,
        "ratio_over_opensim_landmarks_only": (frames / t_lm_s) / (len(q_os) / t_os_s),
        "seconds_paper_size_c3d": float(np.median(seconds[1:])),
        "seconds_paper_size_c3d_runs": [round(s, 3) for s in seconds[1:]],
        "paper_size_c3d_trials": len(manifest.dataset.trials),
        "paper_size_c3d_frames": n_paper,
        "workers": args.workers,
        "machine": platform.platform(),
    }  # fmt: skip
    report(figures, TARGETS, args.json)


if __name__ == "__main__":
    main()
