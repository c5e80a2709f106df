"""The coffee expert: grasp the pod, drop it into the holder, swing the lid shut.

Poses are planned in the machine's frame and follow its yaw, so the same script solves
``d0`` and ``d1``. The lid is closed as a person would: the closed fingers go behind the
open lid and push it along its arc until it lies flat, then press it down.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Observation, Pose, Scene
from demoforge.core.demo import GRIPPER_CLOSED, GRIPPER_OPEN
from demoforge.envs.experts.motion import HumanStyle, ScriptedExpert, Segment, Target
from demoforge.envs.experts.poses import (
    FINGER_BELOW_SITE,
    grasp_rotation,
    object_target,
    pose_target,
)
from demoforge.envs.robosuite_tasks.coffee import (
    FLOOR,
    HINGE,
    LID_HALF,
    LID_OPEN,
    POD_HALF_HEIGHT,
    WALL_HEIGHT,
)

GRASP_ABOVE_CENTRE = 0.01  # [m] grip site above the pod's centre
LIFT = 0.17  # [m] carrying height of the grip site above the table
DROP_ABOVE_RIM = 0.004  # [m] clearance of the fingertips over the holder's rim at release
ARC_RADIUS = 0.05  # [m] where along the lid the fingers push
ARC_CLEARANCE = 0.022  # [m] grip site off the lid's back face (finger half-depth + margin)
ARC_ANGLES = (LID_OPEN, 1.5, 1.05, 0.7, 0.35, 0.0)  # [rad] lid angles the push passes
PRESS_DEPTH = 0.003  # [m] how far the fingertips press into the closed lid
CLOSE_STEPS = 8  # control steps the gripper needs to close


def lid_arc_point(angle: float) -> NDArray[np.float64]:
    """Grip-site position (machine frame) behind the lid when the lid is at ``angle``."""
    direction = np.array([-np.cos(angle), 0.0, np.sin(angle)])  # hinge → lid edge
    normal = np.array([np.sin(angle), 0.0, np.cos(angle)])  # the lid's back (upper) face
    return np.array([HINGE[0], 0.0, HINGE[1]]) + ARC_RADIUS * direction + ARC_CLEARANCE * normal


def _machine_point(machine: Pose, point: NDArray[np.float64], rotation: Pose) -> Target:
    return pose_target(Pose(machine.transform_points(point), rotation.rotation))


def coffee_plan(scene: Scene) -> list[Segment]:
    """The segments that solve ``scene`` of the coffee task."""
    machine = scene.object_poses["coffee_machine"]
    down = Pose(np.zeros(3), grasp_rotation(0.0))
    facing = Pose(np.zeros(3), grasp_rotation(machine.rotation.as_euler("xyz")[2]))
    pod_z = scene.object_poses["coffee_pod"].position[2]

    def at_pod(dz: float) -> Target:
        return object_target("coffee_pod", np.array([0.0, 0.0, dz]))

    drop_z = FLOOR + WALL_HEIGHT + DROP_ABOVE_RIM + FINGER_BELOW_SITE
    above_holder = np.array([0.0, 0.0, LIFT])
    arc = [lid_arc_point(a) for a in ARC_ANGLES]
    press = arc[-1].copy()
    press[2] = HINGE[1] + LID_HALF[2] + FINGER_BELOW_SITE - PRESS_DEPTH
    assert POD_HALF_HEIGHT > GRASP_ABOVE_CENTRE  # the pads hold the pod's upper half
    return [
        Segment(at_pod(0.08)),
        Segment(None),  # line up over the pod before going down
        Segment(at_pod(GRASP_ABOVE_CENTRE)),
        Segment(None),
        Segment(None, gripper=GRIPPER_CLOSED, hold_steps=CLOSE_STEPS),
        Segment(at_pod(machine.position[2] + LIFT - pod_z), gripper=GRIPPER_CLOSED),
        Segment(_machine_point(machine, above_holder, down), gripper=GRIPPER_CLOSED),
        Segment(None, gripper=GRIPPER_CLOSED),  # settle over the holder before going in
        Segment(_machine_point(machine, np.array([0, 0, drop_z]), down), gripper=GRIPPER_CLOSED),
        Segment(None, gripper=GRIPPER_CLOSED),
        Segment(None, gripper=GRIPPER_OPEN, hold_steps=CLOSE_STEPS),
        Segment(_machine_point(machine, above_holder, down)),
        Segment(_machine_point(machine, arc[0] + [0, 0, 0.06], facing)),
        Segment(None, gripper=GRIPPER_CLOSED, hold_steps=CLOSE_STEPS),
        *[Segment(_machine_point(machine, p, facing), gripper=GRIPPER_CLOSED) for p in arc],
        Segment(_machine_point(machine, press, facing), gripper=GRIPPER_CLOSED),
        Segment(None, gripper=GRIPPER_CLOSED),
        Segment(_machine_point(machine, press + [0, 0, 0.05], facing), gripper=GRIPPER_CLOSED),
    ]


def coffee_expert(
    scene: Scene, first_obs: Observation, rng: np.random.Generator, style: HumanStyle | None = None
) -> ScriptedExpert:
    """A scripted coffee expert starting from the first observation's EE orientation."""
    return ScriptedExpert(coffee_plan(scene), first_obs.eef_pose.as_quat(), rng, style)
