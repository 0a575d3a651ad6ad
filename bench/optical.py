"""bench/reconstruct.py's optical variant: synthetic C3D markers, mocapik and OpenSim's IK.

    python bench/optical.py --json OUT.json [--subjects 4] [--trials 24]

A ``c3d-markers`` dataset like other labs' optical files: clusters of 4 markers per segment,
sliding on the skin by 2 mm per radian the segment turns, 5 % of marker samples missing at
random, subjects departing from the stature template, a zero-posture static trial each.
mocapik reconstructs it as ``mocapik reconstruct`` does (its virtual birds: rigid fits of the
clusters; its calibration from the static trial). OpenSim 4.6's InverseKinematicsSolver gets
the same markers: each subject's .osim is mocapik's calibrated linkage with every cluster
marker fixed in its segment's frame where the static trial held it, and each trial's marker
paths as a .trc (a marker not seen is NaN, left out of that frame). Both are scored
against the truth, joint by joint (RMS over the frames of ``--trials`` trials spread over the
dataset), with the head's orientation in the torso.

Keys: ``optical_rms_deg_mocapik``, ``optical_rms_deg_opensim`` (per joint),
``optical_rms_deg_head_orientation_*``, ``optical_joints_determined_at_least_as_accurate`` (of
11: the 10 determined joints and the head), ``optical_frames_compared``: all on seed 7.
``optical_by_seed``: the same comparison on other datasets (``--other-seeds``), each with the
count, the worst determined joint of each and the joints where mocapik is behind.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _common import report

from mocapik.ingest.dataset_toml import read_spec
from mocapik.ingest.markers import read_marker_file
from mocapik.joints import JOINT_NAMES, joint_index
from mocapik.linkage import head_in_torso, joint_frames, rotation_angle_rad
from mocapik.osim import to_osim
from mocapik.pipeline.cache import StageCache
from mocapik.pipeline.config import load_config
from mocapik.pipeline.runner import run_pipeline, stage_keys
from mocapik.synth import SynthOptions, generate, write_dataset
from tests.oracles.opensim_ik import solve

# The joint frame that carries each segment (its landmarks' parent frame in mocapik.linkage).
SEGMENT_JOINT = {"torso": joint_index("torso_axial_rotation"),
                 "head": joint_index("head_axial_rotation"),
                 "upper_arm": joint_index("upperarm_axial_rotation"),
                 "forearm": joint_index("elbow_flexion"), "hand": joint_index("elbow_flexion")}
REDUNDANT = [joint_index(n) for n in ("neck_horizontal", "head_axial_rotation")]
# What the data determine: 10 joints (not the neck/head split, nor head_extension and head_tilt,
# into which the split leaks when the head is pitched) and the head's orientation in the torso.
DETERMINED = [j for j in range(14) if j not in REDUNDANT and not JOINT_NAMES[j].startswith("head_")]


def _to_l(xyz_lab: np.ndarray, rot: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.asarray(xyz_lab @ rot.T + t)


def _trc(path: Path, time_s: np.ndarray, xyz: np.ndarray, names: list[str]) -> None:
    """A .trc of marker paths (T, M, 3) [m]; a marker not seen is NaN (OpenSim skips it)."""
    n = len(time_s)
    rate = 1.0 / float(np.median(np.diff(time_s)))
    lines = ["PathFileType\t4\t(X/Y/Z)\tm.trc",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
             "OrigDataStartFrame\tOrigNumFrames",
             f"{rate!r}\t{rate!r}\t{n}\t{len(names)}\tm\t{rate!r}\t1\t{n}",
             "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t",
             "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(len(names))), ""]
    for k in range(n):
        values = ["NaN" if not np.isfinite(v) else repr(float(v)) for v in xyz[k].reshape(-1)]
        lines.append(f"{k + 1}\t{round(float(time_s[k]), 9)!r}\t" + "\t".join(values))
    path.write_text("\n".join(lines) + "\n")


def truth_at(truth: pd.DataFrame, sid: str, tid: str, times: np.ndarray) -> np.ndarray:
    """The true angles (T, 14) [rad] of a trial at ``times``, interpolated linearly."""
    tr = truth[(truth.subject_id == sid) & (truth.trial_id == tid)]
    return np.stack([np.interp(times, tr.time_s, tr[c]) for c in JOINT_NAMES], axis=1)


def head_rms_deg(q: np.ndarray, q_true: np.ndarray, axes: np.ndarray) -> float:
    """RMS [deg] of the angle between reconstructed and true head orientations in the torso.

    ``axes`` (N, 14, 3): each row's calibrated joint axes, both orientations taken through them.
    """
    angle = rotation_angle_rad(head_in_torso(q, axes), head_in_torso(q_true, axes))
    return float(np.rad2deg(np.sqrt(np.mean(angle**2))))


def optical_against_opensim(subjects: int, n_trials: int, seed: int = 7,
                            overrides: list[str] | None = None) -> dict[str, object]:  # fmt: skip
    """The figures of the module docstring (``overrides``: pipeline parameters, as --set)."""
    with tempfile.TemporaryDirectory(prefix="mocapik-optical-") as tmp:
        root, out = Path(tmp) / "ds", Path(tmp) / "out"
        write_dataset(generate(SynthOptions(
            subjects=subjects, repetitions=1, seed=seed, format="c3d-markers",
            skin_motion_m_per_rad=0.002, occlusion=0.05, geometry="departing",
            static=True)), root)  # fmt: skip
        config = load_config(overrides=overrides or [], validate=False)
        run_pipeline(root, out, config, until="reconstruct")
        keys = stage_keys(root, config, "reconstruct")
        stored = StageCache(out / ".cache").load("reconstruct", keys["reconstruct"])
        measured = stored.measured.in_memory()
        spec = read_spec(root)
        assert spec.markers is not None and not isinstance(spec.markers, type(None))
        clusters = spec.markers.clusters  # type: ignore[union-attr]
        rot, t = spec.rot_tx_to_L, spec.pos_tx_in_L_m
        truth = pd.read_parquet(root / "truth" / "joint_angles.parquet")
        listed = pd.read_csv(root / "trials.csv")
        names = [m for seg in clusters for m in clusters[seg]]
        models = {}
        for sid, linkage in measured.linkages.items():
            static = listed[(listed.subject_id == sid) & (listed.kind == "static")]["file"].iloc[0]
            trial = read_marker_file(root / static)
            held = _to_l(np.nanmedian(trial.get(tuple(names), "static"), axis=0), rot, t)
            pos, frames = joint_frames(linkage, np.zeros(14))
            extra = []
            for seg, markers in clusters.items():
                j = SEGMENT_JOINT[seg]
                for m in markers:
                    extra.append((m, j, frames[j].T @ (held[names.index(m)] - pos[j])))
            models[sid] = to_osim(linkage, extra_markers=extra)
        table = measured.table
        picks = np.linspace(0, len(table) - 1, n_trials).round().astype(int)
        err_mk, err_os, q_mk_all, q_os_all, ref_mk_all, ref_os_all = [], [], [], [], [], []
        ax_mk, ax_os = [], []
        frames_compared = 0
        for k in picks:
            sid, tid, file = (str(table.at[k, c]) for c in ("subject_id", "trial_id", "file"))
            trial = read_marker_file(root / file)
            xyz = _to_l(trial.get(tuple(names), "trial"), rot, t)
            (Path(tmp) / "m.osim").write_text(models[sid])
            _trc(Path(tmp) / "m.trc", trial.time_s, xyz, names)
            q_os, times = solve(Path(tmp) / "m.osim", Path(tmp) / "m.trc", markers=tuple(names))
            ref_os = truth_at(truth, sid, tid, times)
            rows = slice(int(measured.trial_start[k]), int(measured.trial_start[k + 1]))
            q_mk = measured.q_rad[rows]
            ref_mk = truth_at(truth, sid, tid, measured.time_s[rows])
            err_os.append(q_os - ref_os)
            err_mk.append(q_mk - ref_mk)
            q_os_all.append(q_os)
            q_mk_all.append(q_mk)
            ref_os_all.append(ref_os)
            ref_mk_all.append(ref_mk)
            axes = measured.linkages[sid].joint_axis
            ax_mk.append(np.broadcast_to(axes, (len(q_mk), 14, 3)))
            ax_os.append(np.broadcast_to(axes, (len(q_os), 14, 3)))
            frames_compared += len(times)
    rms_mk = np.rad2deg(np.sqrt(np.mean(np.concatenate(err_mk) ** 2, axis=0)))
    rms_os = np.rad2deg(np.sqrt(np.mean(np.concatenate(err_os) ** 2, axis=0)))
    head_mk = head_rms_deg(np.concatenate(q_mk_all), np.concatenate(ref_mk_all),
                           np.concatenate(ax_mk))  # fmt: skip
    head_os = head_rms_deg(np.concatenate(q_os_all), np.concatenate(ref_os_all),
                           np.concatenate(ax_os))  # fmt: skip
    return {
        "optical_subjects": subjects, "optical_trials_compared": len(picks),
        "optical_frames_compared": frames_compared,
        "optical_rms_deg_mocapik": dict(zip(JOINT_NAMES, rms_mk.round(3).tolist(), strict=True)),
        "optical_rms_deg_opensim": dict(zip(JOINT_NAMES, rms_os.round(3).tolist(), strict=True)),
        "optical_rms_deg_head_orientation_mocapik": head_mk,
        "optical_rms_deg_head_orientation_opensim": head_os,
        "optical_rms_deg_max_determined_mocapik": float(rms_mk[DETERMINED].max()),
        "optical_rms_deg_max_determined_opensim": float(rms_os[DETERMINED].max()),
        "optical_joints_determined_at_least_as_accurate": int(
            np.sum(rms_mk[DETERMINED] <= rms_os[DETERMINED]) + (head_mk <= head_os)),
        "optical_joints_determined_of": len(DETERMINED) + 1,
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the figures to this file")
    parser.add_argument("--subjects", type=int, default=4)
    parser.add_argument("--trials", type=int, default=24)
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        help="a pipeline parameter, stage.key=value (repeatable)")
    parser.add_argument("--other-seeds", default="1,2,3,4",
                        help="more datasets (comma-separated seeds) for optical_by_seed; '' none")
    args = parser.parse_args()
    figures: dict[str, object] = {"machine": platform.platform(), "overrides": args.overrides}
    figures.update(optical_against_opensim(args.subjects, args.trials, overrides=args.overrides))
    by_seed = {}
    for seed in [int(v) for v in args.other_seeds.split(",") if v.strip()]:
        other = optical_against_opensim(args.subjects, args.trials, seed, args.overrides)
        mk, os_ = other["optical_rms_deg_mocapik"], other["optical_rms_deg_opensim"]
        assert isinstance(mk, dict) and isinstance(os_, dict)
        by_seed[str(seed)] = {
            "at_least_as_accurate": other["optical_joints_determined_at_least_as_accurate"],
            "worst_mocapik": round(float(other["optical_rms_deg_max_determined_mocapik"]), 3),
            "worst_opensim": round(float(other["optical_rms_deg_max_determined_opensim"]), 3),
            "behind": [JOINT_NAMES[j] for j in DETERMINED
                       if mk[JOINT_NAMES[j]] > os_[JOINT_NAMES[j]]]}  # fmt: skip
    figures["optical_by_seed"] = by_seed
    targets = {"optical_joints_determined_at_least_as_accurate": (">=", 11)}
    report(figures, targets, args.json)


if __name__ == "__main__":
    main()
