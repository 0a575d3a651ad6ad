"""The head's held turn from where the reaches put the head-neck joint (mocapik.ingest.head_pivot).

Known truth: a neck turning on T1 and a head turning on the neck's end, their own motions; HNJ
placed at its offset below the head's markers, at a static whose head is solved 15 degrees off.
"""

from __future__ import annotations

import numpy as np

from mocapik.ingest.head_pivot import neck_spread_m, steadiest_neck_turn
from mocapik.linkage import axis_rotation

LEFT, UP = np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])
NECK_M = np.array([0.0, 0.0, 0.12])  # T1 to the head-neck joint at zero
MARKERS_M = np.array([0.01, 0.0, 0.09])  # the head markers' centroid from the joint, at zero
OFFSET_M = -MARKERS_M  # HNJ's offset from them: on the joint


def _turns(pitch_deg: np.ndarray, yaw_deg: np.ndarray) -> np.ndarray:
    return np.asarray(axis_rotation(UP, np.radians(yaw_deg))
                      @ axis_rotation(LEFT, np.radians(pitch_deg)))  # fmt: skip


def _reaches(head_moves: bool, n: int = 400) -> tuple[np.ndarray, ...]:
    """HNJ placed unturned, T1, how the head's bird carries a displacement, the static's head."""
    rng = np.random.default_rng(3)
    neck = _turns(rng.uniform(-10, 10, n), rng.uniform(-25, 25, n))
    head = neck @ _turns(rng.uniform(-15, 15, n) if head_moves else np.full(n, 5.0), np.zeros(n))
    static = _turns(np.array([-8.0]), np.zeros(1))[0] @ _turns(np.array([-15.0]), np.zeros(1))[0]
    carry = head @ static.T  # the head's bird turns with the head
    markers = np.einsum("nij,j->ni", neck, NECK_M) + np.einsum("nij,j->ni", head, MARKERS_M)
    hnj = markers + np.einsum("nij,j->ni", carry, OFFSET_M)  # placed in L's axes at the static
    return hnj, np.zeros((n, 3)), carry, static


def test_the_turn_that_keeps_the_neck_steadiest_is_the_heads_own() -> None:
    hnj, t1, carry, static = _reaches(head_moves=True)
    solved = axis_rotation(LEFT, np.radians(15.0)) @ static  # the template's head: 15 off
    turn = steadiest_neck_turn(hnj, t1, carry, OFFSET_M, solved)
    assert abs(np.degrees(turn) + 15.0) <= 0.25, np.degrees(turn)
    spread = neck_spread_m(np.array([turn, 0.0]), hnj, t1, carry, OFFSET_M, solved)
    assert spread[0] < 1e-6 < 1e-3 < spread[1], spread  # rigid at the head's own turn


def test_a_head_held_still_on_the_neck_keeps_the_solved_turn() -> None:
    """Every point of a head that does not turn on the neck keeps its distance from T1."""
    hnj, t1, carry, static = _reaches(head_moves=False)
    solved = axis_rotation(LEFT, np.radians(15.0)) @ static
    assert steadiest_neck_turn(hnj, t1, carry, OFFSET_M, solved) == 0.0


def test_the_spread_matches_turning_the_offset_sample_by_sample() -> None:
    """neck_spread_m's three-term form (Rodrigues) against the offset turned outright."""
    hnj, t1, carry, static = _reaches(head_moves=True, n=50)
    solved = axis_rotation(np.array([0.2, 0.9, 0.1]) / np.linalg.norm([0.2, 0.9, 0.1]),
                           np.radians(25.0)) @ static  # fmt: skip
    turns = np.radians([-40.0, -7.5, 0.0, 12.0, 55.0])
    direct = []
    for t in turns:
        moved = (axis_rotation(solved[:, 1], np.asarray(t)) @ solved - np.eye(3)) @ OFFSET_M
        at = hnj + np.einsum("nij,j->ni", carry, moved)
        direct.append(np.std(np.linalg.norm(at - t1, axis=1)))
    got = neck_spread_m(turns, hnj, t1, carry, OFFSET_M, solved)
    np.testing.assert_allclose(got, direct, rtol=0, atol=1e-12)


def test_samples_not_seen_are_left_out_and_too_few_keep_the_solved_turn() -> None:
    hnj, t1, carry, static = _reaches(head_moves=True)
    solved = axis_rotation(LEFT, np.radians(15.0)) @ static
    hnj[::3] = np.nan  # HNJ's markers hidden in a third of the samples
    carry[1::7] = np.nan  # the head's bird not placed in others
    turn = steadiest_neck_turn(hnj, t1, carry, OFFSET_M, solved)
    assert abs(np.degrees(turn) + 15.0) <= 0.25, np.degrees(turn)
    hnj[40:] = np.nan  # fewer than 50 samples left
    assert steadiest_neck_turn(hnj, t1, carry, OFFSET_M, solved) == 0.0
