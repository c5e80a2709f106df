"""The kitchen expert: switch on, pot onto the burner, bread in, pot served, switch off.

Stove poses are planned in the stove's frame and follow its yaw, so the same script solves
``d0`` and ``d1``. The switch is pushed as a person would with a fist: the closed fingers
come down on the raised end of the switch. The pot is carried by its handle and turned on
the way so that it meets the burner handle-first toward the robot (its handle then stays
clear of the switch); it keeps that yaw to the serving area. The second pot grasp and the
bread drop read the pot's live pose, as a person looks where the pot actually landed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Observation, Pose, Scene
from demoforge.core.demo import GRIPPER_CLOSED
from demoforge.envs.experts.motion import HumanStyle, ScriptedExpert, Segment, Target
from demoforge.envs.experts.poses import (
    APPROACH_ABOVE,
    FINGER_BELOW_SITE,
    HANDLE_CLOSE_STEPS,
    closed_to,
    grasp_from_above,
    grasp_rotation,
    pose_target,
    raised,
    yaw_of,
)
from demoforge.envs.robosuite_tasks.kitchen import (
    BREAD_HALF,
    POT_HEIGHT,
    SWITCH_RANGE,
    burner_top,
    pot_grip_point,
    switch_point,
)

LIFT = 0.2  # [m] carrying height of the grip site above the table
PUSH_DEPTH = 0.002  # [m] push the switch's end this far past its end stop
SET_DOWN = 0.003  # [m] the pot's underside over its support at release
GRASP_ABOVE_CENTRE = 0.004  # [m] grip site above the bread's centre
RIM_CLEARANCE = 0.01  # [m] fingertips over the pot's rim when the bread is let go


def _push_switch(stove: Pose, side: float) -> list[Segment]:
    """Push the raised ``side`` (+1 on, -1 off) of the switch down, with a fist."""
    start_angle = -side * SWITCH_RANGE  # the pushed end is up before the push
    facing = grasp_rotation(yaw_of(stove))
    fingertips = np.array([0.0, 0.0, FINGER_BELOW_SITE])

    def at(angle: float, dz: float) -> Pose:
        return Pose(stove.transform_points(switch_point(angle, side) + fingertips + dz), facing)

    touch, pushed = at(start_angle, 0.002), at(-start_angle, -PUSH_DEPTH)
    return [
        Segment(pose_target(raised(touch, APPROACH_ABOVE))),
        Segment(None, gripper=GRIPPER_CLOSED, hold_steps=HANDLE_CLOSE_STEPS),
        closed_to(touch),
        closed_to(pushed),
        Segment(None, gripper=GRIPPER_CLOSED),
        closed_to(raised(touch, APPROACH_ABOVE)),
    ]


def _live_pot_target(offset: Pose, dz: float = 0.0) -> Target:
    """Target: ``offset`` in the pot's current frame raised ``dz`` [m], on the pot's yaw."""

    def target(obs: Observation) -> NDArray[np.float64]:
        pot = obs.object_poses["pot"]
        at = Pose((pot @ offset).position + [0.0, 0.0, dz], grasp_rotation(yaw_of(pot)))
        return at.as_pos_quat()

    return target


def _nearest_grasp_yaw(yaw: float, reference: float) -> float:
    """``yaw`` or ``yaw + π`` (the same two-finger grasp), whichever is nearer ``reference``."""
    return reference + (yaw - reference + np.pi / 2) % np.pi - np.pi / 2


def kitchen_plan(scene: Scene) -> list[Segment]:
    """The segments that solve ``scene`` of the kitchen task."""
    stove, pot = scene.object_poses["stove"], scene.object_poses["pot"]
    serving, bread = scene.object_poses["serving_region"], scene.object_poses["bread"]
    table = stove.position[2]
    grip = pot_grip_point()
    on_burner = burner_top(stove) @ Pose.from_position([0.0, 0.0, SET_DOWN]) @ grip
    placed = Pose(on_burner.position, grasp_rotation(yaw_of(stove)))
    served_pot = Pose(serving.position + [0.0, 0.0, SET_DOWN], stove.rotation) @ grip
    served = Pose(served_pot.position, placed.rotation)
    pot_grasp = Pose((pot @ grip).position, grasp_rotation(yaw_of(pot)))
    bread_yaw = _nearest_grasp_yaw(yaw_of(bread), yaw_of(stove))
    bread_grasp = Pose(bread.position + [0.0, 0.0, GRASP_ABOVE_CENTRE], grasp_rotation(bread_yaw))
    drop_dz = POT_HEIGHT + RIM_CLEARANCE + FINGER_BELOW_SITE
    over_pot = _live_pot_target(Pose.identity(), LIFT)
    assert BREAD_HALF[2] > GRASP_ABOVE_CENTRE  # the pads hold the bread's upper half

    def at_lift(pose: Pose) -> Pose:
        return Pose(np.append(pose.position[:2], table + LIFT), pose.rotation)

    def bread_over_pot(dz: float) -> Target:
        # The bread keeps its grasp yaw; only the position follows the pot.
        quat = bread_grasp.as_quat()
        return lambda obs: np.concatenate([_live_pot_target(Pose.identity(), dz)(obs)[:3], quat])

    return [
        *_push_switch(stove, +1.0),
        *grasp_from_above(
            pot_grasp,
            then=[
                closed_to(at_lift(pot_grasp)),
                closed_to(at_lift(placed)),
                Segment(None, gripper=GRIPPER_CLOSED),  # let the pot stop swinging
                closed_to(placed),
                Segment(None, gripper=GRIPPER_CLOSED),
            ],
        ),
        Segment(pose_target(raised(placed, APPROACH_ABOVE))),
        *grasp_from_above(
            bread_grasp,
            then=[
                closed_to(at_lift(bread_grasp)),
                Segment(bread_over_pot(LIFT), gripper=GRIPPER_CLOSED),
                Segment(bread_over_pot(drop_dz), gripper=GRIPPER_CLOSED),
                Segment(None, gripper=GRIPPER_CLOSED),
            ],
        ),
        Segment(over_pot),
        *grasp_from_above(
            lambda dz: _live_pot_target(grip, dz),
            then=[
                closed_to(at_lift(placed)),
                closed_to(at_lift(served)),
                Segment(None, gripper=GRIPPER_CLOSED),
                closed_to(served),
                Segment(None, gripper=GRIPPER_CLOSED),
            ],
        ),
        Segment(pose_target(raised(served, APPROACH_ABOVE))),
        *_push_switch(stove, -1.0),
    ]


def kitchen_expert(
    scene: Scene, first_obs: Observation, rng: np.random.Generator, style: HumanStyle | None = None
) -> ScriptedExpert:
    """A scripted kitchen expert starting from the first observation's EE orientation."""
    return ScriptedExpert(kitchen_plan(scene), first_obs.eef_pose.as_quat(), rng, style)
