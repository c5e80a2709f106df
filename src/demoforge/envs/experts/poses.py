"""Gripper poses shared by the robosuite experts (Panda gripper, robosuite 1.5).

The grip site that OSC_POSE drives sits between the finger pads; the fingers' collision
boxes reach ``FINGER_BELOW_SITE`` below it. Pointing down, the fingers close along the
gripper's x axis, which is world +y at yaw 0.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Observation, Pose
from demoforge.envs.experts.motion import Target

FINGER_BELOW_SITE = 0.011  # [m] from the grip site down to the fingertips
_DOWN = Rotation.from_matrix([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def grasp_rotation(yaw: float) -> Rotation:
    """The gripper pointing straight down, turned by ``yaw`` [rad] about world z."""
    return Rotation.from_euler("z", yaw) * _DOWN


def pose_target(pose: Pose) -> Target:
    """Target: a fixed world pose (position and orientation)."""
    values = pose.as_pos_quat()
    return lambda obs: values


def object_target(name: str, offset: NDArray[np.float64], yaw: float = 0.0) -> Target:
    """Target: object ``name``'s current position plus a world ``offset`` [m], pointing down."""
    quat = grasp_rotation(yaw).as_quat()

    def target(obs: Observation) -> NDArray[np.float64]:
        return np.concatenate([obs.object_poses[name].position + offset, quat])

    return target
