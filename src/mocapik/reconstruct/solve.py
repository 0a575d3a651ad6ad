"""Stage 2, reconstruct: joint angles of every sample by least-squares IK on the linkage.

Two passes, both compiled (:mod:`mocapik.reconstruct.kernel`), batched over all trials:

1. landmarks only, on every ``calibration_stride``-th sample: a first posture estimate;
2. landmarks plus three points on each bird's axes (``axis_length_m`` from its origin): the
   tracker's orientations enter as positions, so the same solver weighs them against landmark
   positions (``orientation_weight``; at 0.1 m, one degree of orientation error is 1.7 mm). A
   bird's mounting on its segment is not digitised, so each axis point's place in its segment's
   frame is estimated per subject from pass 1 (the mean over that subject's samples).

Pass 2 fixes what landmark positions leave open, chiefly upper-arm axial rotation while the
elbow is straight. Residuals (RMS and max landmark error [mm]) are kept per sample.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mocapik.anthropometry import Anthropometry
from mocapik.body import SEGMENT_JOINT
from mocapik.engine.scenarios import seated_start_posture
from mocapik.ingest.trial import IngestedTrial
from mocapik.joints import JOINT_NAMES, LANDMARKS
from mocapik.linkage import LANDMARK_PARENT, Linkage, build_linkage
from mocapik.reconstruct import kernel
from mocapik.reconstruct.params import ReconstructParams

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

IK_COLUMNS = slice(1, len(LANDMARKS))  # every landmark but HPT (OpenSim weighs it 0 too)
IK_LANDMARKS = tuple(range(len(LANDMARKS)))[IK_COLUMNS]
assert LANDMARKS[0] == "HPT"
ELBOW = JOINT_NAMES.index("elbow_flexion")


@dataclass(frozen=True, eq=False)
class Reconstruction:
    """Joint angles of every usable sample, trials concatenated in ingest order.

    Attributes:
        q_rad: (N, 14) joint angles [rad].
        residual_rms_mm, residual_max_mm: (N,) landmark residuals [mm].
        residual_landmark_mm: (N, 10) each landmark's residual [mm], order
            :data:`IK_LANDMARKS` (every landmark but HPT).
        iterations: (N,) solver iterations per sample.
        trial_start: (n + 1,) first row of each trial.
        linkages: each subject's linkage, by subject id.
    """

    q_rad: FloatArray
    residual_rms_mm: FloatArray
    residual_max_mm: FloatArray
    iterations: IntArray
    trial_start: IntArray
    linkages: dict[str, Linkage]
    residual_landmark_mm: NDArray[np.float32]

    def select(self, keep: NDArray[np.bool_]) -> Reconstruction:
        """The trials where ``keep`` (n,) is True, in order."""
        rows = np.concatenate([np.arange(a, b) for a, b, k in zip(
            self.trial_start[:-1], self.trial_start[1:], keep, strict=True) if k]
            or [np.empty(0, dtype=np.int64)])  # fmt: skip
        lengths = np.diff(self.trial_start)[keep]
        start = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        return Reconstruction(self.q_rad[rows], self.residual_rms_mm[rows],
                              self.residual_max_mm[rows], self.iterations[rows], start,
                              self.linkages, self.residual_landmark_mm[rows])  # fmt: skip


def _axis_points(pos_m: FloatArray, rot_bird_to_L: FloatArray, length_m: float) -> FloatArray:
    """(T, 3 B, 3): bird origin + length times each bird axis, in ``L``.

    ``pos_m`` (T, B, 3) and ``rot_bird_to_L`` (T, B, 3, 3): the birds' poses.
    """
    pts = pos_m[:, :, None, :] + length_m * np.swapaxes(rot_bird_to_L, -1, -2)  # rows: axes
    return pts.reshape(len(pos_m), -1, 3)


def _axis_offsets_held(linkage: Linkage, held: FloatArray, held_q: FloatArray,
                       bird_joint: IntArray, length_m: float) -> FloatArray:  # fmt: skip
    """(3 B, 3): each bird-axis point in its segment's frame, from a static trial.

    ``linkage``: the subject's; ``held`` (B, 12): the birds' poses
    there (origin, rotation rows, in ``L``); ``held_q`` (14,): the posture it holds [rad].
    """
    points = _axis_points(held[None, :, :3], held[None, :, 3:].reshape(1, -1, 3, 3), length_m)
    local = np.empty((1, 3 * len(held), 3))
    joff, jax = np.array(linkage.joint_offset_m[None]), np.array(linkage.joint_axis[None])
    kernel.segment_points(held_q[None], np.zeros(1, dtype=np.int64), joff, jax,
                          np.repeat(bird_joint, 3), points, local)  # fmt: skip
    return np.asarray(local[0])


def reconstruct(
    trials: list[IngestedTrial],
    anthropometry: dict[str, Anthropometry],
    birds: dict[int, str],
    params: ReconstructParams | None = None,
) -> Reconstruction:
    """Joint angles of every sample of ``trials`` (see the module docstring).

    Solved one subject at a time (a subject's calibration uses only its own samples), so the
    working arrays scale with the largest subject, not the dataset. It runs in this thread;
    the pipeline runs one subject per worker process.
    """
    p = params if params is not None else ReconstructParams()
    lengths = np.array([len(t.poses.time_s) for t in trials], dtype=np.int64)
    trial_start = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    n = int(trial_start[-1])
    q, rms, worst = np.empty((n, 14)), np.empty(n), np.empty(n)
    each = np.empty((n, len(IK_LANDMARKS)), dtype=np.float32)
    iters = np.empty(n, dtype=np.int64)
    linkages: dict[str, Linkage] = {}
    for sid in sorted({t.subject_id for t in trials}):
        mine = [i for i, t in enumerate(trials) if t.subject_id == sid]
        part = _reconstruct_group([trials[i] for i in mine], anthropometry, birds, p)
        rows = np.concatenate([np.arange(trial_start[i], trial_start[i + 1]) for i in mine])
        q[rows], rms[rows], worst[rows] = part.q_rad, part.residual_rms_mm, part.residual_max_mm
        each[rows] = part.residual_landmark_mm
        iters[rows] = part.iterations
        linkages.update(part.linkages)
    return Reconstruction(q, rms, worst, iters, trial_start, linkages, each)


def _held_posture(a: Anthropometry) -> FloatArray:
    """The posture (14,) [rad] a subject's static trial held.

    Zero but for the elbow's bend, or the whole posture of a static trial not held at zero.
    """
    if a.static_q_rad is not None:
        return np.asarray(a.static_q_rad, dtype=np.float64)
    held = np.zeros(14)
    held[ELBOW] = a.static_elbow_rad
    return held


def _stacked_geometry(linkages: list[Linkage]) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The subjects' joint offsets and axes (S, 14, 3) and IK landmark offsets (S, M, 3)."""
    return (np.stack([lk.joint_offset_m for lk in linkages]),
            np.stack([lk.joint_axis for lk in linkages]),
            np.stack([lk.landmark_offset_m[list(IK_LANDMARKS)] for lk in linkages]))  # fmt: skip


def _reconstruct_group(
    trials: list[IngestedTrial],
    anthropometry: dict[str, Anthropometry],
    birds: dict[int, str],
    p: ReconstructParams,
) -> Reconstruction:
    """:func:`reconstruct` of some trials at once (all arrays for them in memory)."""
    subjects = sorted({t.subject_id for t in trials})
    limits = np.ascontiguousarray(np.deg2rad(np.asarray(p.limits_deg, dtype=np.float64)))
    linkages = {sid: build_linkage(anthropometry[sid], limits_rad=limits) for sid in subjects}
    geom_index = np.array([subjects.index(t.subject_id) for t in trials], dtype=np.int64)
    joff, jax, lm_offset = _stacked_geometry([linkages[s] for s in subjects])
    lm_parent = LANDMARK_PARENT[list(IK_LANDMARKS)].astype(np.int64)
    bird_joint = np.array([SEGMENT_JOINT[birds[b]] for b in sorted(birds)], dtype=np.int64)
    axis_joint = np.repeat(bird_joint, 3)
    lengths = np.array([len(t.poses.time_s) for t in trials], dtype=np.int64)
    trial_start = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    # Pass 2's measurements, landmarks then bird-axis points, written in place: the dataset's
    # largest arrays, so no stacked copies of them.
    n_lm = len(IK_LANDMARKS)
    meas = np.empty((int(trial_start[-1]), n_lm + len(axis_joint), 3))
    for t, a, b in zip(trials, trial_start[:-1], trial_start[1:], strict=True):
        meas[a:b, :n_lm] = t.landmarks_m[:, IK_COLUMNS]
        meas[a:b, n_lm:] = _axis_points(t.poses.pos_m, t.poses.rot_bird_to_L, p.axis_length_m)
    lm_meas = meas[:, :n_lm]
    prior = p.prior_weight * np.asarray(p.prior_joint_weights, dtype=np.float64)
    q_start = np.repeat(seated_start_posture()[None], len(trials), axis=0)

    # Pass 1: landmarks on every stride-th sample. Where a static trial places every bird,
    # only each trial's first sample (pass 2's start) is needed.
    placed = [a.birds_zero is not None and len(a.birds_zero) == len(bird_joint)
              for a in (anthropometry[sid] for sid in subjects)]  # fmt: skip
    stride = int(lengths.max()) if all(placed) else p.calibration_stride
    sub = np.concatenate([np.arange(a, b, stride) for a, b in itertools.pairwise(trial_start)])
    sub_len = np.array([len(range(0, n, stride)) for n in lengths])
    sub_start = np.concatenate([[0], np.cumsum(sub_len)]).astype(np.int64)
    q1 = np.empty((len(sub), 14))
    it1 = np.empty(len(sub), dtype=np.int64)
    kernel.solve_trials(lm_meas[sub], sub_start, geom_index, q_start, joff,
                        jax, lm_parent, lm_offset, np.ones(len(lm_parent)), prior, limits,
                        p.first_iterations, p.max_iterations, p.tolerance_rad, q1, it1)  # fmt: skip

    # Each bird-axis point in its segment's frame: the subject's mean over pass-1 samples.
    sample_geom = np.repeat(geom_index, sub_len)
    local = np.empty((len(sub), len(axis_joint), 3))
    kernel.segment_points(q1, sample_geom, joff, jax, axis_joint, meas[sub, n_lm:], local)
    axis_offset = np.stack([local[sample_geom == s].mean(axis=0) for s in range(len(subjects))])
    for s, sid in enumerate(subjects):  # a static trial places the birds directly
        a = anthropometry[sid]
        if placed[s]:
            assert a.birds_zero is not None
            held_q = _held_posture(a)
            axis_offset[s] = _axis_offsets_held(linkages[sid], np.asarray(a.birds_zero), held_q,
                                                bird_joint, p.axis_length_m)  # fmt: skip

    # Pass 2: landmarks and bird axes on every sample.
    parent = np.concatenate([lm_parent, axis_joint])
    offset = np.ascontiguousarray(np.concatenate([lm_offset, axis_offset], axis=1))
    weight = np.concatenate([np.ones(len(lm_parent)),
                             np.full(len(axis_joint), p.orientation_weight)])  # fmt: skip
    q = np.empty((len(meas), 14))
    iters = np.empty(len(meas), dtype=np.int64)
    q_first = np.ascontiguousarray(q1[sub_start[:-1]])
    kernel.solve_trials(meas, trial_start, geom_index, q_first, joff, jax, parent, offset, weight,
                        prior, limits, p.first_iterations, p.max_iterations,
                        p.tolerance_rad, q, iters)  # fmt: skip

    # Residuals over the landmarks measured (without a head sensor, not the head's).
    seen = np.flatnonzero(np.any(np.isfinite(lm_meas[..., 0]), axis=0))
    rms_mm, max_mm = np.empty(len(q)), np.empty(len(q))
    each_mm = np.full((len(q), len(lm_parent)), np.nan, dtype=np.float32)
    kernel.marker_residuals(q, np.repeat(geom_index, lengths), joff, jax, lm_parent[seen],
                            np.ascontiguousarray(lm_offset[:, seen]), meas, seen, rms_mm,
                            max_mm, each_mm)  # fmt: skip
    return Reconstruction(
        q_rad=q,
        residual_rms_mm=rms_mm,
        residual_max_mm=max_mm,
        iterations=iters,
        trial_start=trial_start,
        linkages=linkages,
        residual_landmark_mm=each_mm,
    )


def joint_angle_frame(trials: list[IngestedTrial], rec: Reconstruction) -> pd.DataFrame:
    """``data/joint_angles.parquet``: one row per trial sample, angles in [rad]."""
    lengths = np.diff(rec.trial_start)
    frame = pd.DataFrame(rec.q_rad, columns=list(JOINT_NAMES))
    frame.insert(0, "time_s", np.concatenate([t.poses.time_s for t in trials]))
    frame.insert(0, "trial_id", np.repeat([t.trial_id for t in trials], lengths))
    frame.insert(0, "subject_id", np.repeat([t.subject_id for t in trials], lengths))
    frame["residual_rms_mm"] = rec.residual_rms_mm
    frame["residual_max_mm"] = rec.residual_max_mm
    return frame
