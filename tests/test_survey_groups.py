"""Rigid groups split by their labels, and the segment guessed from the motion (survey.groups)."""

from __future__ import annotations

import numpy as np

from mocapik.survey.groups import Group, name_segments, split_by_prefix


def test_clusters_moving_together_split_by_their_numbers_and_odd_markers_set_apart() -> None:
    forearm, hand = [f"CL3_{i}" for i in range(1, 5)], [f"CL4_{i}" for i in range(1, 5)]
    rigid = Group((*forearm, "LM05", *hand, "LM06"), 0.002)
    trunk = Group(("C7", "T10", "CLAV", "STRN"), 0.001)  # no prefix of 3: one cluster
    groups, apart = split_by_prefix([rigid, trunk])
    assert [g.markers for g in groups] == [tuple(forearm), tuple(hand), trunk.markers]
    assert apart == ["LM05", "LM06"]


def test_the_trunk_is_the_group_that_moves_least_however_noisy_its_markers() -> None:
    """A still trunk seen with 1.5 mm of noise per frame has the longest path of all (noise
    adds in every frame), yet its centroid moves least about its mean: ranked by that."""
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 50.0, 5000)
    swing = np.stack([np.sin(t), np.zeros_like(t), np.zeros_like(t)], axis=1)  # 1 m amplitude
    offsets = 0.05 * np.eye(3)
    paths = {"trunk": rng.normal(0.0, 0.0015, (len(t), 3)),
             "upper": 0.05 * swing, "fore": 0.15 * swing, "hand": 0.30 * swing}  # fmt: skip
    xyz = np.concatenate([(paths[g][:, None, :] + offsets) for g in paths], axis=1)
    labels = tuple(f"{g}{i}" for g in ("A", "B", "C", "D") for i in range(3))
    groups = [Group(labels[3 * k:3 * k + 3], 0.001) for k in range(4)]
    named = name_segments(groups, xyz, labels, np.array([0.0, 0.0, 1.0]))
    assert [g.segment for g in named] == ["torso", "upper_arm", "forearm", "hand"]
    assert "moves" in named[0].how and "RMS" in named[0].how
