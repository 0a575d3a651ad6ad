"""Stage 2, reconstruct: joint angles per sample by least-squares inverse kinematics."""

from mocapik.reconstruct.params import ReconstructParams
from mocapik.reconstruct.solve import Reconstruction, joint_angle_frame, reconstruct

__all__ = ["ReconstructParams", "Reconstruction", "joint_angle_frame", "reconstruct"]
