"""The body's segments: what a sensor can be strapped to, and how segments meet the linkage.

Constants only, beside :mod:`mocapik.joints` (the joints and landmarks). A segment's frame moves
with one joint frame of the linkage; a landmark on a joint centre may be digitised on the
segment on either side of it.
"""

from __future__ import annotations

SEGMENTS = ("torso", "head", "upper_arm", "forearm", "hand")
# The joint frame each tracked segment moves with (joint indices of mocapik.joints).
SEGMENT_JOINT = {"torso": 2, "head": 13, "upper_arm": 7, "forearm": 8, "hand": 8}
# The segment each landmark belongs to; a landmark on a joint centre may sit on either side.
LANDMARK_SEGMENTS: dict[str, tuple[str, ...]] = {
    "HPT": ("torso",),  # or none: the seat's hip point
    "T1": ("torso",),
    "SC": ("torso",),
    "GH": ("upper_arm", "torso"),
    "EJC": ("upper_arm", "forearm"),
    "WJC": ("forearm", "hand"),
    "FT": ("hand", "forearm"),
    "HNJ": ("head",),
    "EYE": ("head",),
    "TRL": ("head",),
    "TRR": ("head",),
}
