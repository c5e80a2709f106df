"""Gripper poses shared by the robosuite experts (Panda gripper, robosuite 1.5).

The grip site that OSC_POSE drives sits between the finger pads; the fingers' collision
boxes reach ``FINGER_BELOW_SITE`` below it. Pointing down, the fingers close along the
gripper's x axis, which is world +y at yaw 0.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Observation, Pose
from demoforge.core.demo import GRIPPER_CLOSED, GRIPPER_OPEN
from demoforge.envs.experts.motion import Segment, Target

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


def yaw_of(pose: Pose) -> float:
    """The yaw [rad] of ``pose`` about world z."""
    return float(pose.rotation.as_euler("xyz")[2])


def raised(pose: Pose, dz: float) -> Pose:
    """``pose`` moved up by ``dz`` [m], same orientation."""
    return Pose(pose.position + [0.0, 0.0, dz], pose.rotation)


def closed_to(pose: Pose) -> Segment:
    """Move to ``pose`` holding the gripper closed (carrying, pushing)."""
    return Segment(pose_target(pose), gripper=GRIPPER_CLOSED)


APPROACH_ABOVE = 0.08  # [m] approach height over a grasp or push point
HANDLE_CLOSE_STEPS = 12  # control steps the gripper needs to close on a handle
LINE_UP_STEPS = 10  # control steps to settle over a grasp point (after a large turn, too)


def grasp_from_above(
    at: Pose | Callable[[float], Target],
    *,
    then: list[Segment],
    above: float = APPROACH_ABOVE,
    line_up_steps: int = LINE_UP_STEPS,
    close_steps: int = HANDLE_CLOSE_STEPS,
) -> list[Segment]:
    """Come down onto ``at`` from ``above`` [m] over it, close, play ``then`` (closed), open.

    ``at`` is a pose, or a function from a height [m] over the grasp point to a target (a
    grasp point that is re-read from every observation). The hand settles
    ``line_up_steps`` over the grasp point before going down (after a large turn, too);
    closing and opening take ``close_steps`` each.
    """
    over = at if callable(at) else lambda dz: pose_target(raised(at, dz))
    return [
        Segment(over(above)),
        Segment(None, hold_steps=line_up_steps),
        Segment(over(0.0)),
        Segment(None),
        Segment(None, gripper=GRIPPER_CLOSED, hold_steps=close_steps),
        *then,
        Segment(None, gripper=GRIPPER_OPEN, hold_steps=close_steps),
    ]
