"""OpenSim model (.osim, OpenSim 4 XML) of a subject's linkage, written without OpenSim.

One body per joint frame (``<joint>_link``, its frame equal to mocapik's joint frame), one
``PinJoint`` per joint whose coordinate has the joint's column name (so .mot files from
:mod:`mocapik.export` load directly), and one marker per landmark. A PinJoint turns about the
Z axis of its offset frames; both offset frames are oriented to carry Z onto the joint's
axis (``Linkage.joint_axis``), so the child body turns by q about that axis, as in
:mod:`mocapik.linkage`. Numbers are written at full precision (``repr``). Masses are nominal
(inverse kinematics ignores them).
"""

from __future__ import annotations

from collections.abc import Sequence
from xml.sax.saxutils import quoteattr

import numpy as np
from scipy.spatial.transform import Rotation

from mocapik.joints import JOINT_NAMES, LANDMARKS
from mocapik.linkage import (
    BASE,
    JOINT_PARENT,
    LANDMARK_PARENT,
    Linkage,
)

# Body-fixed x-y-z angles [rad] of a rotation taking +Z onto the signed coordinate axis.
_Z_ONTO = {
    (0, 1.0): (0.0, np.pi / 2, 0.0),
    (0, -1.0): (0.0, -np.pi / 2, 0.0),
    (1, 1.0): (-np.pi / 2, 0.0, 0.0),
    (1, -1.0): (np.pi / 2, 0.0, 0.0),
    (2, 1.0): (0.0, 0.0, 0.0),
    (2, -1.0): (np.pi, 0.0, 0.0),
}


def z_onto(axis: object) -> tuple[float, float, float]:
    """Body-fixed x-y-z angles [rad] of a rotation taking +Z onto the unit ``axis`` (3,).

    A signed coordinate axis gets its exact angles (:data:`_Z_ONTO`); any other the shortest
    rotation (about Z x axis).
    """
    u = np.asarray(axis, dtype=np.float64)
    k = int(np.argmax(np.abs(u)))
    if abs(abs(u[k]) - 1.0) < 1e-15:
        return _Z_ONTO[(k, float(np.sign(u[k])))]
    turn = np.cross([0.0, 0.0, 1.0], u)
    angle = float(np.arctan2(np.linalg.norm(turn), u[2]))
    rot = Rotation.from_rotvec(turn / np.linalg.norm(turn) * angle)
    x, y, z = rot.as_euler("XYZ")
    return float(x), float(y), float(z)


def _vec(v: object) -> str:
    return " ".join(repr(float(x)) for x in np.asarray(v, dtype=np.float64))


def _body(j: int) -> str:
    return f"{JOINT_NAMES[j]}_link"


def _offset_frame(name: str, parent_path: str, translation: object, orientation: object) -> str:
    return (f"<PhysicalOffsetFrame name={quoteattr(name)}><socket_parent>{parent_path}"
            f"</socket_parent><translation>{_vec(translation)}</translation><orientation>"
            f"{_vec(orientation)}</orientation></PhysicalOffsetFrame>")  # fmt: skip


def to_osim(linkage: Linkage, model_name: str = "mocapik_linkage",
            extra_markers: Sequence[tuple[str, int, object]] = ()) -> str:  # fmt: skip
    """The linkage as an OpenSim 4 model document.

    ``extra_markers``: more markers, each (name, the joint whose frame carries it, its location
    in that frame [m]): a lab's skin markers, for OpenSim's IK on the same markers.
    """
    bodies = []
    joints = []
    for j, name in enumerate(JOINT_NAMES):
        bodies.append(f"<Body name={quoteattr(_body(j))}><mass>1</mass><mass_center>0 0 0"
                      "</mass_center><inertia>0.01 0.01 0.01 0 0 0</inertia></Body>")  # fmt: skip
        parent = int(JOINT_PARENT[j])
        parent_path = "/ground" if parent == BASE else f"/bodyset/{_body(parent)}"
        orient = z_onto(linkage.joint_axis[j])
        lo, hi = linkage.limits_rad[j]
        joints.append(
            f"<PinJoint name={quoteattr(name + '_joint')}>"
            f"<socket_parent_frame>{name}_parent_offset</socket_parent_frame>"
            f"<socket_child_frame>{name}_child_offset</socket_child_frame>"
            f"<coordinates><Coordinate name={quoteattr(name)}><default_value>0</default_value>"
            f"<range>{float(lo)!r} {float(hi)!r}</range><clamped>true</clamped>"
            f"</Coordinate></coordinates><frames>"
            + _offset_frame(f"{name}_parent_offset", parent_path, linkage.joint_offset_m[j], orient)
            + _offset_frame(f"{name}_child_offset", f"/bodyset/{_body(j)}", np.zeros(3), orient)
            + "</frames></PinJoint>"
        )
    markers = []
    for i, lm in enumerate(LANDMARKS):
        parent = int(LANDMARK_PARENT[i])
        path = "/ground" if parent == BASE else f"/bodyset/{_body(parent)}"
        markers.append(f"<Marker name={quoteattr(lm)}><socket_parent_frame>{path}"
                       f"</socket_parent_frame><location>{_vec(linkage.landmark_offset_m[i])}"
                       "</location><fixed>true</fixed></Marker>")  # fmt: skip
    for label, joint, location in extra_markers:
        markers.append(f"<Marker name={quoteattr(label)}><socket_parent_frame>/bodyset/"
                       f"{_body(int(joint))}</socket_parent_frame><location>{_vec(location)}"
                       "</location><fixed>true</fixed></Marker>")  # fmt: skip
    nl = "\n      "
    return (
        '<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40600">\n'
        f"  <Model name={quoteattr(model_name)}>\n"
        "    <!-- mocapik linkage: frames as in mocapik.linkage; lengths in m, angles in rad -->\n"
        "    <gravity>0 0 -9.8066499999999994</gravity>\n"
        f"    <BodySet name=\"bodyset\"><objects>{nl}{nl.join(bodies)}\n    </objects></BodySet>\n"
        f"    <JointSet name=\"jointset\"><objects>{nl}{nl.join(joints)}\n    </objects>"
        "</JointSet>\n"
        f"    <MarkerSet name=\"markerset\"><objects>{nl}{nl.join(markers)}\n    </objects>"
        "</MarkerSet>\n  </Model>\n</OpenSimDocument>\n"
    )
