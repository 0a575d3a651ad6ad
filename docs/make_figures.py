"""Draw docs/zero_posture.png: the linkage at the zero posture with every joint axis.

python docs/make_figures.py
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from mocapik.jacobians import joint_axes_in_L
from mocapik.joints import JOINT_IDS, LANDMARKS
from mocapik.linkage import build_linkage, forward_kinematics, joint_frames

SEGMENTS = [
    ("HPT", "T1"), ("T1", "SC"), ("SC", "GH"), ("GH", "EJC"), ("EJC", "WJC"),
    ("WJC", "FT"), ("T1", "HNJ"), ("HNJ", "EYE"), ("HNJ", "TRL"), ("HNJ", "TRR"),
]  # fmt: skip
AXIS_LEN_M = 0.07
VIEWS = [("side view (from the right)", 0, 2, "x forward [m]"),
         ("front view", 1, 2, "y left [m]"),
         ("top view", 0, 1, "x forward [m]")]  # fmt: skip


def main() -> None:
    linkage = build_linkage(stature_m=1.75)
    q = np.zeros(14)
    pos, _ = forward_kinematics(linkage, q)
    jpos, jrot = joint_frames(linkage, q)
    axes = joint_axes_in_L(jrot)
    p = dict(zip(LANDMARKS, pos, strict=True))
    fig, panels = plt.subplots(1, 3, figsize=(15, 6.5))
    for ax, (title, h, v, xlabel) in zip(panels, VIEWS, strict=True):
        for a, b in SEGMENTS:
            ax.plot([p[a][h], p[b][h]], [p[a][v], p[b][v]], "-", color="0.3", lw=3)
        for name, xyz in p.items():
            ax.plot(xyz[h], xyz[v], "o", color="k", ms=4)
            ax.annotate(
                name, (xyz[h], xyz[v]), xytext=(4, 4), textcoords="offset points", fontsize=8
            )
        for j, jid in enumerate(JOINT_IDS):
            start, d = jpos[j], axes[j] * AXIS_LEN_M
            offset = 0.004 * (j % 3)
            ax.annotate(
                "", xy=(start[h] + d[h] + offset, start[v] + d[v] + offset),
                xytext=(start[h] + offset, start[v] + offset),
                arrowprops={"arrowstyle": "->", "color": f"C{j % 10}", "lw": 1.5},
            )  # fmt: skip
            if abs(d[h]) + abs(d[v]) > 1e-9:
                ax.annotate(jid, (start[h] + d[h], start[v] + d[v]), fontsize=7, color=f"C{j % 10}")
        eye = p["EYE"]
        gaze = np.array([0.25, 0.0, 0.0])
        ax.annotate("", xy=(eye[h] + gaze[h], eye[v] + gaze[v]), xytext=(eye[h], eye[v]),
                    arrowprops={"arrowstyle": "-|>", "ls": "--", "color": "tab:red"})  # fmt: skip
        ax.set_title(title)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("z up [m]" if v == 2 else "y left [m]")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        if h == 1:
            ax.invert_xaxis()  # seen from the front, the subject's left is on the viewer's right
    fig.suptitle(
        "mocapik linkage, zero posture (stature 1.75 m). Arrows: joint axes (positive rotation by "
        "the right-hand rule); red dashed: line of sight (eye +z)."
    )
    fig.tight_layout()
    out = Path(__file__).with_name("zero_posture.png")
    fig.savefig(out, dpi=110)
    print(out)


if __name__ == "__main__":
    main()
