"""Markers that move together: rigid groups (candidate clusters), and a guess of each segment.

Pure functions on (T, M, 3) marker paths [m]. Two markers are rigid with each other when their
distance stays within :data:`RIGID_SD_M` (its standard deviation over the frames where the
subject moves and both are seen); a group is a set of markers every pair of which is rigid
(complete linkage), of at least 3 markers. A marker seen only while everything holds still
cannot be judged: it is listed apart.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

RIGID_SD_M = 0.004  # skin markers of one cluster drift 1-2 mm; across a joint, centimetres
MIN_MOVING_FRAMES = 20  # fewer shared moving frames: the pair cannot be judged
MIN_GROUP = 3
# Words in labels that name a segment (upper case; a label containing one).
SEGMENT_WORDS = {
    "head": ("HEAD", "HD", "HAT", "FHD", "BHD"),
    "torso": ("TORSO", "TRUNK", "THORAX", "CHEST", "STRN", "CLAV", "C7", "T10", "BACK", "STERN"),
    "upper_arm": ("UPA", "UARM", "UPPER", "HUM", "BICEP"),
    "forearm": ("FRM", "FARM", "FORE", "RAD", "ULN"),
    "hand": ("HAND", "FIN", "MCP", "MC2", "MC5", "PALM"),
}
ORDER = ("torso", "upper_arm", "forearm", "hand")  # least to most moving along the arm


@dataclass(frozen=True)
class Group:
    """A rigid group: its markers, the largest pair spread [m], its segment guess and why.

    ``family``: groups cut by their labels from one rigid group share it (-1: not cut); they
    ride one segment, or two the linkage joins rigidly (the forearm and the hand).
    """

    markers: tuple[str, ...]
    spread_m: float
    segment: str = ""
    how: str = ""
    family: int = -1


def pair_spread(xyz: FloatArray, moving: NDArray[np.bool_]) -> FloatArray:
    """(M, M) standard deviation [m] of each pair's distance over the ``moving`` frames.

    NaN where the pair shares fewer than :data:`MIN_MOVING_FRAMES` moving frames.
    """
    part = xyz[moving]
    m = part.shape[1]
    out = np.full((m, m), np.nan)
    for i in range(m):
        d = np.linalg.norm(part[:, i:i + 1] - part[:, i:], axis=-1)  # (T, M - i)
        ok = np.isfinite(d)
        count = ok.sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(ok, d, 0.0).sum(axis=0) / count
            var = np.where(ok, (d - mean) ** 2, 0.0).sum(axis=0) / np.maximum(count - 1, 1)
        sd = np.where(count >= MIN_MOVING_FRAMES, np.sqrt(var), np.nan)
        out[i, i:] = sd
        out[i:, i] = sd
    return out


def rigid_groups(labels: tuple[str, ...], spread: FloatArray,
                 tolerance_m: float = RIGID_SD_M) -> tuple[list[Group], list[str]]:  # fmt: skip
    """Groups of markers rigid with each other, and the markers no group holds.

    Complete linkage on the pair spreads, cut at ``tolerance_m``; an unjudged pair counts as
    not rigid.
    """
    from scipy.cluster.hierarchy import fcluster, linkage
    from scipy.spatial.distance import squareform

    m = len(labels)
    if m < MIN_GROUP:
        return [], list(labels)
    dist = np.where(np.isfinite(spread), spread, 1.0)
    np.fill_diagonal(dist, 0.0)
    tree = linkage(squareform(dist, checks=False), method="complete")
    ids = fcluster(tree, t=tolerance_m, criterion="distance")
    groups, loose = [], []
    for g in sorted(set(ids), key=lambda g: int(np.flatnonzero(ids == g)[0])):
        members = np.flatnonzero(ids == g)
        if len(members) < MIN_GROUP:
            loose += [labels[i] for i in members]
            continue
        sub = spread[np.ix_(members, members)]
        groups.append(Group(tuple(labels[i] for i in members), float(np.nanmax(sub))))
    return groups, loose


def split_by_prefix(groups: list[Group]) -> tuple[list[Group], list[str]]:
    """Groups split by their labels' prefixes, and the markers split off (landmark candidates).

    Labs name a cluster's markers by a common prefix (FOREARM1, FOREARM2, ...): a group holding
    such a prefix of 3 or more markers is cut into those clusters. Two clusters that move
    rigidly together (a hand with the wrist held) stay apart by their names, and a marker of
    no such prefix riding rigidly with one (a marker on a bony landmark of the segment) is set
    apart as a landmark candidate. A group with no prefix of 3 stays whole (C7, T10, CLAV, STRN).
    """
    out: list[Group] = []
    apart: list[str] = []
    for k, g in enumerate(groups):
        by: dict[str, list[str]] = {}
        for label in g.markers:
            by.setdefault(_prefix(label), []).append(label)
        parts = [tuple(v) for v in by.values() if len(v) >= MIN_GROUP]
        held = {m for part in parts for m in part}
        if parts and (len(parts) >= 2 or len(held) < len(g.markers)):
            out += [Group(p, g.spread_m, family=k if len(parts) >= 2 else -1) for p in parts]
            apart += [m for m in g.markers if m not in held]
        else:
            out.append(g)
    return out, apart


def _prefix(label: str) -> str:
    """A marker label without its index: ``FOREARM1`` and ``CL3_1`` -> ``FOREARM``, ``CL3``.

    Only the last run of digits goes (and a separator before it), so a cluster's own number
    stays: stripping every trailing digit and separator made ``CL3_1`` and ``CL4_1`` one.
    """
    return re.sub(r"[_\-\s]*\d+$", "", label.strip()).upper()


def name_segments(groups: list[Group], xyz: FloatArray, labels: tuple[str, ...],
                  up: FloatArray) -> list[Group]:  # fmt: skip
    """Each group's segment: from its labels where they say, else from the geometry (a guess).

    Geometry: the highest group is the head when it sits above the other families' groups by
    10 cm or more (a head's landmark markers, cut from its cluster by their labels, ride it: they
    take no segment); the rest, by how far their centroid moves about its mean (RMS), torso
    (least) to hand (most). Not by the length of its path: a tracker's noise adds to that in
    every frame, and over a subject's files it hid the trunk among the arm's segments.
    """
    index = {n: i for i, n in enumerate(labels)}
    named = _by_labels(groups)
    riding: set[int] = set()
    centroid = [np.nanmean(xyz[:, [index[m] for m in g.markers]], axis=1) for g in groups]
    height = np.array([np.nanmedian(c @ up) for c in centroid])
    motion = np.array([np.sqrt(np.nanmean(np.sum((c - np.nanmean(c, axis=0)) ** 2, axis=-1)))
                       for c in centroid])  # fmt: skip
    rest = [k for k in range(len(groups)) if k not in named]
    if "head" not in {s for s, _ in named.values()} and len(rest) >= 2:
        found = _highest(groups, rest, height)
        if found is not None:
            head, kin, above = found
            named[head] = ("head", "a guess from the geometry: the highest group, "
                           f"{100 * above:.0f} cm above the others")
            rest = [k for k in rest if k not in kin]
            riding.update(k for k in kin if k != head)
    _by_motion(named, rest, motion)
    left = ("", "no segment left to give it")
    return [Group(g.markers, g.spread_m, *named.get(k, RIDES_HEAD if k in riding else left),
                  family=g.family) for k, g in enumerate(groups)]  # fmt: skip


def _by_motion(named: dict[int, tuple[str, str]], rest: list[int], motion: FloatArray) -> None:
    """The arm's and trunk's segments not yet ``named``, to ``rest`` ranked by ``motion``."""
    free = [s for s in ORDER if s not in {s for s, _ in named.values()}]
    ranked = sorted(rest, key=lambda k: motion[k])
    for seg, k in zip(free, ranked, strict=False):
        named[k] = (seg, f"a guess from the motion: its centroid moves {100 * motion[k]:.1f} cm "
                    f"RMS, rank {ranked.index(k) + 1} of {len(rest)} from the least (torso) to "
                    "the most (hand)")


def _highest(groups: list[Group], rest: list[int],
             height: FloatArray) -> tuple[int, list[int], float] | None:  # fmt: skip
    """The head among ``rest``: the highest group's family, 10 cm or more above the others'.

    Returns its group (the family's largest), the family, and how far above [m]; or None.
    """
    top = max(rest, key=lambda k: height[k])
    kin = [k for k in range(len(groups)) if _kin(groups[k], groups[top])]
    others = [height[k] for k in range(len(groups)) if k not in kin]
    above = float(height[top] - max(others)) if others else 0.0
    if above < 0.10:
        return None
    return max(kin, key=lambda k: (len(groups[k].markers), -k)), kin, above


RIDES_HEAD = ("", "it rides the head's cluster: markers on the head's landmarks")


def _kin(a: Group, b: Group) -> bool:
    """Whether two groups are one, or were cut from one rigid group."""
    return a is b or (a.family >= 0 and a.family == b.family)


def _by_labels(groups: list[Group]) -> dict[int, tuple[str, str]]:
    """Group index -> (segment, why) where most of a group's labels name one segment."""
    named: dict[int, tuple[str, str]] = {}
    for k, g in enumerate(groups):
        votes = {seg: sum(any(w in label.upper() for w in words) for label in g.markers)
                 for seg, words in SEGMENT_WORDS.items()}  # fmt: skip
        best = max(votes, key=lambda s: votes[s])
        if votes[best] * 2 > len(g.markers) and best not in {s for s, _ in named.values()}:
            named[k] = (best, f"from its labels ({votes[best]} of {len(g.markers)})")
    return named
