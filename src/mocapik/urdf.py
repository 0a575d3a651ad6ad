"""Export a :class:`~mocapik.linkage.Linkage` as URDF.

One revolute joint per linkage joint (the data contract's names, limits included) and one link per
landmark (the data contract's names) fixed to its segment, so that a URDF reader (Pinocchio, ROS)
reproduces mocapik's forward kinematics. The root link ``L`` is the lab frame. Numbers are
written with ``repr(float)``: six significant digits moved the eye frame by 5e-6 m.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mocapik.joints import JOINT_NAMES, LANDMARKS
from mocapik.linkage import (
    BASE,
    JOINT_PARENT,
    LANDMARK_PARENT,
    Linkage,
)

ROOT_LINK = "L"
# URDF wants effort and velocity limits on revolute joints; kinematics ignores them.
_EFFORT_NM = 1000.0
_VELOCITY_RAD_S = 20.0


def _vec(values: NDArray[np.float64]) -> str:
    return " ".join(repr(float(v)) for v in values)


def segment_link_name(joint: int) -> str:
    """Name of the link moved by joint ``joint`` (BASE gives the root link)."""
    return ROOT_LINK if joint == BASE else f"{JOINT_NAMES[joint]}_link"


def to_urdf(linkage: Linkage, *, robot_name: str = "mocapik_linkage") -> str:
    """The URDF text of a linkage."""
    lines = [
        '<?xml version="1.0"?>',
        "<!-- Written by mocapik. Lengths in m, angles in rad; frame L: x forward, y left,"
        " z up, origin at the H-point. -->",
        f"<robot name={quoteattr(robot_name)}>",
        f'  <link name="{ROOT_LINK}"/>',
    ]
    for j, name in enumerate(JOINT_NAMES):
        axis = linkage.joint_axis[j]
        lower, upper = linkage.limits_rad[j]
        lines += [
            f'  <link name="{segment_link_name(j)}"/>',
            f'  <joint name="{name}" type="revolute">',
            f'    <parent link="{segment_link_name(int(JOINT_PARENT[j]))}"/>',
            f'    <child link="{segment_link_name(j)}"/>',
            f'    <origin xyz="{_vec(linkage.joint_offset_m[j])}" rpy="0.0 0.0 0.0"/>',
            f'    <axis xyz="{_vec(axis)}"/>',
            f'    <limit lower="{float(lower)!r}" upper="{float(upper)!r}" effort="{_EFFORT_NM!r}"'
            f' velocity="{_VELOCITY_RAD_S!r}"/>',
            "  </joint>",
        ]
    for i, name in enumerate(LANDMARKS):
        rpy = Rotation.from_matrix(linkage.landmark_rot_to_parent[i]).as_euler("xyz")
        lines += [
            f'  <link name="{name}"/>',
            f'  <joint name="{name}_fixed" type="fixed">',
            f'    <parent link="{segment_link_name(int(LANDMARK_PARENT[i]))}"/>',
            f'    <child link="{name}"/>',
            f'    <origin xyz="{_vec(linkage.landmark_offset_m[i])}" rpy="{_vec(rpy)}"/>',
            "  </joint>",
        ]
    lines.append("</robot>")
    return "\n".join(lines) + "\n"
