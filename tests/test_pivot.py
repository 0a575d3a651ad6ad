"""The hip point from the trunk's motion (mocapik init, issue 35): the torso cluster's pivot."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mocapik.survey.pivot import torso_pivot

PIVOT = np.array([0.4, -0.6, 0.3])


def _cluster_paths(turns: np.ndarray, noise_m: float, seed: int) -> list[np.ndarray]:
    """A 4-marker cluster 45 cm above PIVOT, turned about it by ``turns`` (T, 3) rotation
    vectors [rad], in two files, with marker noise."""
    rng = np.random.default_rng(seed)
    cluster = PIVOT + np.array([[0.0, 0.0, 0.45], [0.08, 0.0, 0.45], [0.0, 0.08, 0.5],
                                [0.05, -0.05, 0.4]])  # fmt: skip
    rot = Rotation.from_rotvec(turns).as_matrix()
    xyz = PIVOT + np.einsum("tij,kj->tki", rot, cluster - PIVOT)
    xyz = xyz + rng.normal(0, noise_m, xyz.shape)
    xyz[rng.random(xyz.shape[:2]) < 0.05] = np.nan  # occlusions
    half = len(xyz) // 2
    return [xyz[:half], xyz[half:]]


def test_the_point_a_turning_trunk_keeps_is_found() -> None:
    rng = np.random.default_rng(1)
    turns = np.cumsum(rng.normal(0, 0.01, (2000, 3)), axis=0)  # flexion, bend and rotation
    pivot = torso_pivot(_cluster_paths(turns, 0.0003, 2))  # an optical system's noise
    assert pivot is not None
    assert np.linalg.norm(pivot.point_m - PIVOT) < 0.003, pivot.point_m
    assert pivot.rms_m < 0.005 and pivot.turn_deg > 5.0


def test_a_trunk_turning_about_one_axis_leaves_the_point_free() -> None:
    angle = np.radians(20.0) * np.sin(np.linspace(0, 6 * np.pi, 2000))
    turns = np.stack([np.zeros_like(angle), angle, np.zeros_like(angle)], axis=1)  # flexion
    assert torso_pivot(_cluster_paths(turns, 0.001, 3)) is None


def test_markers_that_turn_about_no_fixed_point_give_none() -> None:
    rng = np.random.default_rng(4)
    turns = np.cumsum(rng.normal(0, 0.01, (2000, 3)), axis=0)
    paths = _cluster_paths(turns, 0.001, 5)
    drift = np.linspace(0, 0.3, sum(len(p) for p in paths))[:, None, None] * np.array([1, 0, 0])
    moved = np.concatenate(paths) + drift  # the seat slides 30 cm: no point stays
    assert torso_pivot([moved]) is None
