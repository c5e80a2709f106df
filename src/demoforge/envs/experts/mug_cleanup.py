"""The mug-cleanup expert: pull the drawer out, carry the mug in by its handle, push it shut.

Drawer poses are planned in the cabinet's frame and mug poses in the mug's, each with its
yaw, so the same script solves ``d0`` and ``d1``. The mug is held by its handle, so the
gripper turns with the mug and the mug keeps that yaw all the way into the drawer.
"""

from __future__ import annotations

import numpy as np

from demoforge.core import Observation, Pose, Scene
from demoforge.core.demo import GRIPPER_CLOSED
from demoforge.envs.experts.motion import HumanStyle, ScriptedExpert, Segment
from demoforge.envs.experts.poses import (
    APPROACH_ABOVE,
    closed_to,
    grasp_from_above,
    grasp_rotation,
    pose_target,
    raised,
    yaw_of,
)
from demoforge.envs.robosuite_tasks.mug_cleanup import (
    MUG_HALF_HEIGHT,
    TRAVEL,
    drawer_handle_grip,
    mug_grip_point,
    open_drawer_floor,
)

LIFT = 0.2  # [m] carrying height of the grip site above the table
DROP = 0.006  # [m] the mug's base over the drawer floor at release
PULL_SHORT = 0.004  # [m] stop the pull this short of the drawer's end stop
PUSH_PAST = 0.008  # [m] push this far past the closed position (the end stop holds it)


def mug_cleanup_plan(scene: Scene) -> list[Segment]:
    """The segments that solve ``scene`` of the mug-cleanup task."""
    cabinet, mug = scene.object_poses["cabinet"], scene.object_poses["mug"]
    facing = grasp_rotation(yaw_of(cabinet))
    handle = drawer_handle_grip().position

    def at_handle(out: float) -> Pose:
        return Pose(cabinet.transform_points(handle + [-out, 0.0, 0.0]), facing)

    mug_rotation = grasp_rotation(yaw_of(mug))
    grip = mug.transform_points(mug_grip_point().position)
    offset = grip - mug.position  # the grip point from the mug's centre, world frame
    table = cabinet.position[2]
    lifted = Pose(np.array([grip[0], grip[1], table + LIFT]), mug_rotation)
    floor = open_drawer_floor(cabinet).position
    release = floor + offset + [0.0, 0.0, MUG_HALF_HEIGHT + DROP]
    over_drawer = Pose(np.array([release[0], release[1], table + LIFT]), mug_rotation)
    opened = at_handle(TRAVEL - PULL_SHORT)
    return [
        *grasp_from_above(
            at_handle(0.0), then=[closed_to(opened), Segment(None, gripper=GRIPPER_CLOSED)]
        ),
        Segment(pose_target(raised(opened, APPROACH_ABOVE))),
        *grasp_from_above(
            Pose(grip, mug_rotation),
            then=[
                closed_to(lifted),
                closed_to(over_drawer),
                Segment(None, gripper=GRIPPER_CLOSED),  # let the mug stop swinging
                closed_to(Pose(release, mug_rotation)),
                Segment(None, gripper=GRIPPER_CLOSED),
            ],
        ),
        Segment(pose_target(over_drawer)),
        *grasp_from_above(
            opened, then=[closed_to(at_handle(-PUSH_PAST)), Segment(None, gripper=GRIPPER_CLOSED)]
        ),
        Segment(pose_target(raised(at_handle(0.0), APPROACH_ABOVE))),
    ]


def mug_cleanup_expert(
    scene: Scene, first_obs: Observation, rng: np.random.Generator, style: HumanStyle | None = None
) -> ScriptedExpert:
    """A scripted mug-cleanup expert starting from the first observation's EE orientation."""
    return ScriptedExpert(mug_cleanup_plan(scene), first_obs.eef_pose.as_quat(), rng, style)
