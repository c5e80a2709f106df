"""The kitchen expert: switch on, pot onto the stove, bread in, pot served, switch off.

The switch is a lever pushed sideways with a fist: the closed fingers come down beside its
pad and push it over to the far end of its travel (on toward world +y, off back), slowly: a
lever flung at its end stop bounces back. The pot is carried by the handle on its +y side
and set on the stove turned a quarter turn from it, that handle toward the robot (turned
where it was lifted, then carried); it keeps that yaw to the serving region, where it is set
down short of the region's centre on the robot's side (within MimicGen's ±5 cm: the centre
lies at the arm's reach). The bread is held across whichever of its sides the hand turns
least to from the pot on the stove, and dropped into the pot; the bread drop and the second
pot grasp read the pot's live pose, as a person looks where the pot actually landed. Stove
and button poses come from the scene, so the same script solves ``d0`` and ``d1``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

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
from demoforge.envs.registry import task_spec
from demoforge.envs.robosuite_tasks.kitchen import (
    BREAD_HALF,
    HINGE_Z,
    PAD_HALF,
    PAD_RADIUS,
    PAD_Z,
    POT_BOTTOM,
    POT_RIM,
    SWITCH_RANGE,
    burner_top,
    pot_grip_point,
)

LIFT = 0.25  # [m] carrying height of the grip site above the table
SET_DOWN = 0.003  # [m] the pot's underside over its support at release
GRASP_ABOVE_CENTRE = 0.005  # [m] grip site above the bread's centre
RIM_CLEARANCE = 0.01  # [m] the bread's underside over the pot's rim when it is let go
SERVE_SHORT = 0.03  # [m] the pot set down this much short of the serving region's centre
FIST_HALF = 0.012  # [m] the closed fingers' half-thickness along the push
FIST_Z = 0.059  # [m] grip site over the hinge while pushing: the hand's underside (3 cm over
# the site) clears the pad's top
PUSH_CLEARANCE = 0.02  # [m] beside the pad's farthest point before the push
PUSH_TO = 0.45  # [rad] the fist's aim past the middle (OSC_POSE lags behind it under load)
PUSH_SEGMENTS = 8  # a slow push, in steps: a lever flung at its end stop bounces back


def _fist_at(angle: float, side: float) -> NDArray[np.float64]:
    """Grip site (button frame) with the fist against the pad's ``side`` face, lever at ``angle``.

    ``side`` +1 is the face toward the button's +y, pushed to turn the stove on. The fist
    keeps one height, its hand just over the pad's top; it touches the face where the face
    reaches farthest toward it, at the fingertips or at the pad's top edge.
    """
    cos, sin = np.cos(angle), np.sin(angle)
    tip = FIST_Z - FINGER_BELOW_SITE  # fingertips over the hinge
    along = [(tip - side * PAD_HALF * sin) / cos, PAD_Z - HINGE_Z + PAD_RADIUS]  # on the lever
    reach = max(PAD_HALF * cos - side * length * sin for length in along)
    return np.array([0.0, side * (reach + FIST_HALF), HINGE_Z + FIST_Z])


def _push_switch(button: Pose, side: float) -> list[Segment]:
    """Push the lever from its ``side`` (+1: the stove on, −1: off) over to its far end stop."""
    start = -side * SWITCH_RANGE  # the lever leans toward the pushing side
    # the fingers close along the push, at the yaw nearer 0 (no turn of the wrist from home)
    facing = grasp_rotation(_nearest_grasp_yaw(yaw_of(button), 0.0))

    def at(point: NDArray[np.float64]) -> Pose:
        return Pose(button.transform_points(point), facing)

    # beside the pad's farthest point: its top edge, leaning toward the push side
    clear = _fist_at(start, side) + [0.0, side * PUSH_CLEARANCE, 0.0]
    path = [_fist_at(a, side) for a in np.linspace(start, side * PUSH_TO, PUSH_SEGMENTS + 1)]
    return [
        Segment(pose_target(raised(at(clear), APPROACH_ABOVE))),
        Segment(None, gripper=GRIPPER_CLOSED, hold_steps=HANDLE_CLOSE_STEPS),
        closed_to(at(clear)),
        *[closed_to(at(point)) for point in path],
        Segment(None, gripper=GRIPPER_CLOSED),
        closed_to(at(clear)),
        closed_to(raised(at(clear), APPROACH_ABOVE)),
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
    poses = scene.object_poses
    stove, pot, bread = poses["stove"], poses["pot"], poses["bread"]
    button, serving = poses["button"], poses["serving_region"]
    table = bread.position[2] - BREAD_HALF[2]
    down = Pose.from_position([0.0, 0.0, SET_DOWN - POT_BOTTOM])  # support → pot origin
    # the pot stands turned so that its handle faces the robot: the serving region lies at
    # the arm's reach, and a handle on the far side would stretch the arm straight
    grip = pot_grip_point()
    turned = yaw_of(stove) + np.pi / 2  # the pot's yaw on the stove
    facing = Pose(np.zeros(3), Rotation.from_euler("z", turned))
    on_stove = burner_top(stove) @ facing @ down @ grip
    placed = Pose(on_stove.position, grasp_rotation(turned))
    table_spot = Pose(serving.position * [1, 1, 0] + [-SERVE_SHORT, 0.0, table], facing.rotation)
    served = Pose((table_spot @ down @ grip).position, placed.rotation)
    pot_grasp = Pose((pot @ grip).position, grasp_rotation(yaw_of(pot)))
    # the fingers close across the bread's narrow side (its x) or its wide one (its y),
    # whichever the hand, where it left the pot, turns less to: a large turn of the wrist
    # with the hand low near the robot flips the arm's wrist into its joint limits (and a
    # copy warped to a turned stove turns more)
    bread_yaw = min(
        (_nearest_grasp_yaw(yaw_of(bread) + turn, turned) for turn in (0.0, -np.pi / 2)),
        key=lambda yaw: abs(yaw - turned),
    )
    bread_grasp = Pose(bread.position + [0.0, 0.0, GRASP_ABOVE_CENTRE], grasp_rotation(bread_yaw))
    drop_dz = POT_RIM + RIM_CLEARANCE + BREAD_HALF[2] + GRASP_ABOVE_CENTRE
    assert BREAD_HALF[2] > GRASP_ABOVE_CENTRE  # the pads hold the bread's upper half

    def at_lift(pose: Pose) -> Pose:
        return Pose(np.append(pose.position[:2], table + LIFT), pose.rotation)

    def bread_over_pot(dz: float) -> Target:
        # The bread keeps its grasp yaw; only the position follows the pot.
        quat = bread_grasp.as_quat()
        return lambda obs: np.concatenate([_live_pot_target(Pose.identity(), dz)(obs)[:3], quat])

    return [
        *_push_switch(button, +1.0),
        *grasp_from_above(
            pot_grasp,
            then=[
                closed_to(at_lift(pot_grasp)),
                # turned where it was lifted, then carried: turning on the way, near the
                # robot, swings the wrist through its singularity (up to 120° in d1)
                closed_to(Pose(at_lift(pot_grasp).position, placed.rotation)),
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
        Segment(_live_pot_target(Pose.identity(), LIFT)),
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
        *_push_switch(button, -1.0),
    ]


def kitchen_expert(
    scene: Scene, first_obs: Observation, rng: np.random.Generator, style: HumanStyle | None = None
) -> ScriptedExpert:
    """A scripted kitchen expert starting from the first observation's EE orientation."""
    period = task_spec(scene.task).control_period
    return ScriptedExpert(kitchen_plan(scene), first_obs.eef_pose.as_quat(), rng, style, period)
