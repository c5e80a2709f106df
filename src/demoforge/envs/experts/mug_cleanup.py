"""The mug-cleanup expert: pull the drawer out, carry the mug in by its handle, push it shut.

Drawer poses are planned in the cabinet's frame, so the same script solves ``d0`` and ``d1``.
The drawer is pulled and pushed by its handle's bar, the fingers closed across it. The mug is
held by its handle's outer bar, the fingers closing across the handle, so the hand turns with
the mug's yaw to pick it up; on the way to the drawer it turns the mug until the fingers close
along the cabinet's x: the Panda's hand, 20 cm along that axis and 3 cm over the grip site, then
clears the drawer's sides, where along the drawer it would meet its front or the cabinet's top.
The mug goes down with its extent (wall to handle) centred in the drawer.

The hand turns between these yaws slowly and over the end of the move further from the robot,
never on the way: OSC_POSE lags a quick turn by tenths of a radian, and near the robot's base
(where the wrist is close to its singularity) a turn on the move swings joint 5 round until
joint 6 meets its limit, the hand centimetres off its goal.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Observation, Pose, Scene
from demoforge.core.demo import GRIPPER_CLOSED, GRIPPER_OPEN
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
from demoforge.envs.registry import task_spec
from demoforge.envs.robosuite_tasks.mug_cleanup import (
    DRAWER_TRAVEL,
    MUG_BOTTOM,
    MUG_HANDLE_Y,
    drawer_cavity,
    drawer_in_cabinet,
    handle_grip,
    mug_extent_centre,
)

BAR_GRIP_BELOW = 0.004  # [m] grip site under the handle bar's middle: the pads' centres on it
MUG_GRIP = np.array([0.0, sum(MUG_HANDLE_Y) / 2, 0.012])  # [m] on the handle's outer bar
CARRY = 0.2  # [m] grip site over the table while the mug is carried
RELEASE_ABOVE = 0.002  # [m] the mug's bottom over the drawer's when it is let go
PULL_SHORT = 0.003  # [m] stop the pull this short of the drawer's end stop
PUSH_PAST = 0.006  # [m] push this far past the closed position (the end stop holds it)


TURN_X = 0.05  # [m] the least world x where the hand turns (see turn_station)
TURN_SPEED = 0.6  # [rad/s] the hand's turns, on average: faster, OSC_POSE lags them by tenths
# of a radian and pulls the hand centimetres off its goal, the wrist swinging round

ARM_BASE = np.array([-0.56, 0.0])  # [m] the Panda's base, world x, y
WRIST_LIMIT = 2.8973  # [rad] joint 7 turns within ± this; the hand's yaw is 0 at π/4
YAW_MARGIN = 0.35  # [rad] kept from joint 7's limits (joints 3 and 5 turn the hand a little)


def hand_yaws(*at: NDArray[np.float64]) -> tuple[float, float]:
    """The hand's yaws [rad] (lowest, highest) that joint 7 reaches at each of the points ``at``.

    Pointing down, the hand's yaw is about joint 1's angle (toward the point) plus π/4 less
    joint 7's.
    """
    toward = [float(np.arctan2(*(p[:2] - ARM_BASE)[::-1])) for p in at]
    reach = WRIST_LIMIT - YAW_MARGIN
    return max(toward) + np.pi / 4 - reach, min(toward) + np.pi / 4 + reach


def pick_and_drop_yaws(
    facing: float, mug: float, picks: tuple[float, float], drops: tuple[float, float]
) -> tuple[float, float]:
    """The hand's yaws [rad] picking the mug up and putting it down, the least turning overall.

    The hand turns from ``facing`` (the drawer's bar) to the pick yaw, which closes the fingers
    along the mug's x (``mug`` − π/2 + kπ, within ``picks``), to the drop yaw, which closes
    them along the cabinet's x (``facing`` + π/2 + kπ, within ``drops``), and back to
    ``facing``.
    """
    turns = np.pi * np.arange(-3, 4)
    pick = [y for y in mug - np.pi / 2 + turns if picks[0] <= y <= picks[1]]
    drop = [y for y in facing + np.pi / 2 + turns if drops[0] <= y <= drops[1]]
    p, d = min(
        ((p, d) for p in pick for d in drop),
        key=lambda pd: abs(pd[0] - facing) + abs(pd[1] - pd[0]) + abs(facing - pd[1]),
    )
    return float(p), float(d)


def turn_station(a: Pose, b: Pose) -> NDArray[np.float64]:
    """Where the hand turns from ``a``'s yaw to ``b``'s: over the end further from the robot.

    Near the robot's base the Panda's wrist is close to its singularity (joints 5 and 7 in
    line: the hand's home already is), and a large turn there swings joint 5 round until
    joint 6 meets its limit; translations there are fine. So the hand turns over the end of the
    move further out in x, at least at :data:`TURN_X`, at the higher end's height.
    """
    far = a if a.position[0] >= b.position[0] else b
    return np.array(
        [max(far.position[0], TURN_X), far.position[1], max(a.position[2], b.position[2])]
    )


def turn_then_move(a: Pose, b: Pose, gripper: float = GRIPPER_OPEN) -> list[Segment]:
    """From ``a`` to ``b``, the hand turning only at :func:`turn_station`."""
    station = turn_station(a, b)
    return [
        Segment(pose_target(Pose(station, a.rotation)), gripper=gripper),
        Segment(pose_target(Pose(station, b.rotation)), gripper=gripper, turn_speed=TURN_SPEED),
        Segment(pose_target(b), gripper=gripper),
    ]


def mug_cleanup_plan(scene: Scene) -> list[Segment]:
    """The segments that solve ``scene`` of the mug-cleanup task."""
    cabinet, mug = scene.object_poses["cabinet"], scene.object_poses["mug"]
    facing = grasp_rotation(yaw_of(cabinet))  # the fingers close along the cabinet's y
    bar = handle_grip().position - [0.0, 0.0, BAR_GRIP_BELOW]

    def at_bar(out: float) -> Pose:
        return Pose(cabinet.transform_points(drawer_in_cabinet(out).transform_points(bar)), facing)

    grip = mug.transform_points(MUG_GRIP)
    cavity = (cabinet @ drawer_in_cabinet(DRAWER_TRAVEL) @ drawer_cavity()).position
    opened = at_bar(DRAWER_TRAVEL - PULL_SHORT)
    # the fingers close along the mug's x to pick it up, along the cabinet's x to put it down;
    # the hand turns where turn_station says (the release is about over the cavity)
    bar_at, mug_at, cavity_at = (Pose.from_position(p) for p in (opened.position, grip, cavity))
    picked_turn = turn_station(bar_at, mug_at)
    carried_turn = turn_station(mug_at, cavity_at)
    pushed_turn = turn_station(cavity_at, bar_at)
    pick_yaw, drop_yaw = pick_and_drop_yaws(
        yaw_of(cabinet),
        yaw_of(mug),
        hand_yaws(grip, picked_turn, carried_turn),
        hand_yaws(carried_turn, cavity, pushed_turn),
    )
    mug_yaw = yaw_of(mug) + drop_yaw - pick_yaw  # the mug's yaw once turned
    pick = grasp_rotation(pick_yaw)
    # where the grip goes so that the turned mug's extent is centred in the open drawer
    turn = Rotation.from_euler("z", mug_yaw)
    release = cavity + turn.apply(MUG_GRIP - mug_extent_centre().position)
    release[2] = cavity[2] + MUG_GRIP[2] - MUG_BOTTOM + RELEASE_ABOVE
    drop = grasp_rotation(drop_yaw)
    over_drawer = Pose(np.array([release[0], release[1], cabinet.position[2] + CARRY]), drop)
    lifted = Pose(np.array([grip[0], grip[1], cabinet.position[2] + CARRY]), pick)
    above_opened = raised(opened, APPROACH_ABOVE)
    above_grip = Pose(grip + [0.0, 0.0, APPROACH_ABOVE], pick)
    return [
        *grasp_from_above(
            at_bar(0.0), then=[closed_to(opened), Segment(None, gripper=GRIPPER_CLOSED)]
        ),
        Segment(pose_target(above_opened)),
        *turn_then_move(above_opened, above_grip),
        *grasp_from_above(
            Pose(grip, pick),
            then=[
                closed_to(lifted),
                *turn_then_move(lifted, over_drawer, GRIPPER_CLOSED),
                Segment(None, gripper=GRIPPER_CLOSED),  # let the mug stop swinging
                closed_to(Pose(release, drop)),
                Segment(None, gripper=GRIPPER_CLOSED),
            ],
        ),
        Segment(pose_target(over_drawer)),
        *turn_then_move(over_drawer, above_opened),
        *grasp_from_above(
            opened, then=[closed_to(at_bar(-PUSH_PAST)), Segment(None, gripper=GRIPPER_CLOSED)]
        ),
        Segment(pose_target(raised(at_bar(0.0), APPROACH_ABOVE))),
    ]


def mug_cleanup_expert(
    scene: Scene, first_obs: Observation, rng: np.random.Generator, style: HumanStyle | None = None
) -> ScriptedExpert:
    """A scripted mug-cleanup expert starting from the first observation's EE orientation."""
    period = task_spec(scene.task).control_period
    return ScriptedExpert(mug_cleanup_plan(scene), first_obs.eef_pose.as_quat(), rng, style, period)
