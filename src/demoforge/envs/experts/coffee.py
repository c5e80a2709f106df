"""The coffee expert: grasp the pod, lower it into the pod holder, tip the lid over and shut.

The pod goes in with 0.7 mm to spare around it, so the hand is steered by where the pod is
seen, not where it was grasped: each target puts the observed pod over the observed holder.
The lid starts open past vertical, leaning back over the machine's tower; the closed
fingers come up behind its free edge and push it forward past vertical, it falls shut, and
the fingers press it down. Lid poses are planned in the machine's frame and follow its yaw,
so the same script solves ``d0`` and ``d1``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Observation, Pose, Scene
from demoforge.core.demo import GRIPPER_CLOSED, GRIPPER_OPEN
from demoforge.envs.experts.motion import HumanStyle, ScriptedExpert, Segment, Target
from demoforge.envs.experts.poses import (
    FINGER_BELOW_SITE,
    grasp_rotation,
    pose_target,
    yaw_of,
)
from demoforge.envs.registry import task_spec
from demoforge.envs.robosuite_tasks.coffee import (
    HINGE,
    HOLDER_CENTRE,
    HOLDER_HALF_HEIGHT,
    LID_HALF,
    LID_OPEN,
    POD_HALF_HEIGHT,
)

GRASP_ABOVE_CENTRE = 0.016  # [m] grip site above the pod's centre: the pads hold its top
CARRY = 0.16  # [m] the pod's centre over the holder's centre while carried
RELEASE_ABOVE_RIM = 0.003  # [m] fingertips over the holder's rim when the pod is let go
CLOSE_STEPS = 8  # control steps the gripper needs to close
FINGER_BACK = 0.014  # [m] grip site behind the lid's free edge (finger half-depth + margin)
FINGER_DROP = 0.03  # [m] fingertips below the lid's free edge while pushing it
PUSH_ANGLES = (LID_OPEN, 1.95, 1.8, 1.65, 1.5, 1.35)  # [rad] lid angles pushed through
PUSH_HOLD_STEPS = 6  # control steps held at the last push before going over the lid
PRESS_AT = 0.06  # [m] where along the shut lid the fingers press, from the hinge
PRESS_DEPTH = 0.003  # [m] how far the fingertips press into the shut lid
LID_LENGTH = 2 * LID_HALF[1]
STEER_GAIN = 0.06  # of the pod's horizontal error added to the hand's goal each control step
LINE_UP_SEGMENTS = 10  # steered holds (3 steps each at least) before going down or in
GOING_IN_SEGMENTS = 4  # steered holds at the release height (for the gate to open)
GATE_HEIGHT = HOLDER_HALF_HEIGHT + POD_HALF_HEIGHT + 0.005  # [m] pod centre over the holder's
LIFT = 0.12  # [m] the pod raised straight up off the table, before it is carried
ALIGNED = 0.0004  # [m] the pod's axis off the holder's under which it may go down
STEER_WINDOW = 0.01  # [m] horizontal error under which the steering integrates


def lid_edge(angle: float) -> NDArray[np.float64]:
    """The lid's free edge on its back face (machine frame), the lid at ``angle`` [rad]."""
    along = np.array([0.0, np.cos(angle), np.sin(angle)])  # hinge → free edge
    back = np.array([0.0, -np.sin(angle), np.cos(angle)])  # the face up when shut
    return np.array([0.0, *HINGE]) + LID_LENGTH * along + LID_HALF[2] * back


def push_point(angle: float) -> NDArray[np.float64]:
    """Grip site (machine frame) behind and under the lid's free edge, the lid at ``angle``."""
    return lid_edge(angle) + [0.0, -FINGER_BACK, FINGER_BELOW_SITE - FINGER_DROP]


Gap = Callable[[Observation], NDArray[np.float64]]  # how far the hand must still move [m]


class Steer:
    """Targets that close an observed gap, with an integral for what OSC_POSE leaves over.

    OSC_POSE leaves the hand some millimetres off its goal, more than the pod's clearance;
    each target is where the hand is plus the gap still seen, plus the integral of the
    horizontal gap, summed once per control step while it is under :data:`STEER_WINDOW`
    (so a long move winds nothing up). The hand points down at ``yaw`` [rad].
    """

    def __init__(self, yaw: float) -> None:
        self._offset = np.zeros(3)  # [m] integrated horizontal gap, world frame
        self._step = -1
        self._quat = grasp_rotation(yaw).as_quat()

    def closing(self, gap: Gap) -> Target:
        """Target: the hand moved by ``gap(obs)`` and the integral."""

        def target(obs: Observation) -> NDArray[np.float64]:
            left = gap(obs)
            if obs.step != self._step and np.linalg.norm(left[:2]) < STEER_WINDOW:
                self._offset[:2] += STEER_GAIN * left[:2]
            self._step = obs.step  # once per control step, however often asked
            return np.concatenate([obs.eef_pose.position + left + self._offset, self._quat])

        return target


def hand_to_pod(steer: Steer, dz: float) -> Target:
    """Target: the grip site ``dz`` [m] over the pod's centre."""
    return steer.closing(
        lambda obs: obs.object_poses["coffee_pod"].position + [0.0, 0.0, dz] - obs.eef_pose.position
    )


def pod_to_holder(steer: Steer, dz: float) -> Target:
    """Target: the held pod's centre ``dz`` [m] over the holder's centre.

    Below :data:`GATE_HEIGHT` over the holder the pod goes down only while it is lined up
    (within :data:`ALIGNED`): it is held at its height until then.
    """

    def gap(obs: Observation) -> NDArray[np.float64]:
        pod = obs.object_poses["coffee_pod"].position
        holder = obs.object_poses["pod_holder"].position
        left = holder + [0.0, 0.0, dz] - pod
        if dz < GATE_HEIGHT and np.linalg.norm(left[:2]) > ALIGNED:
            left[2] = max(left[2], 0.0)  # no lower until lined up
        return left

    return steer.closing(gap)


def held(target: Target, segments: int, gripper: float = GRIPPER_OPEN) -> list[Segment]:
    """``segments`` moves to ``target`` (3 steps each at least): a hold that keeps steering."""
    return [Segment(target, gripper=gripper)] * segments


def hand_yaw(machine_yaw: float) -> float:
    """The hand's yaw [rad] that closes the fingers along the lid's hinge, the nearer to 0."""
    return float((machine_yaw + np.pi / 2 + np.pi / 2) % np.pi - np.pi / 2)


def coffee_plan(scene: Scene) -> list[Segment]:
    """The segments that solve ``scene`` of the coffee task."""
    machine = scene.object_poses["coffee_machine"]
    # the fingers close along the hinge, so the hand's length never reaches over the lid
    yaw = hand_yaw(yaw_of(machine))
    facing = grasp_rotation(yaw)

    def on_machine(point: NDArray[np.float64]) -> Target:
        return pose_target(Pose(machine.transform_points(point), facing))

    # the pod's centre when its fingertips are just over the rim
    release = HOLDER_HALF_HEIGHT + RELEASE_ABOVE_RIM + FINGER_BELOW_SITE - GRASP_ABOVE_CENTRE
    assert POD_HALF_HEIGHT > GRASP_ABOVE_CENTRE  # the pads hold the pod's upper half
    picked = Pose(scene.object_poses["coffee_pod"].position + [0.0, 0.0, LIFT], grasp_rotation(0))
    lift = np.array([0.0, *HOLDER_CENTRE]) + [0.0, 0.0, CARRY]
    pushes = [push_point(a) for a in PUSH_ANGLES]
    over = np.array([0.0, HINGE[0] + PRESS_AT, HINGE[1] + LID_LENGTH + 0.03])
    press = np.array([0.0, over[1], HINGE[1] + LID_HALF[2] + FINGER_BELOW_SITE - PRESS_DEPTH])
    going_in = np.linspace(GATE_HEIGHT, release, 4)  # slowly, steered all the way
    grasp, carry, closed = Steer(0.0), Steer(yaw), GRIPPER_CLOSED
    return [
        Segment(hand_to_pod(grasp, 0.08)),
        *held(hand_to_pod(grasp, 0.08), LINE_UP_SEGMENTS),  # line up before going down
        Segment(hand_to_pod(grasp, GRASP_ABOVE_CENTRE)),
        *held(hand_to_pod(grasp, GRASP_ABOVE_CENTRE), 1),
        Segment(None, gripper=closed, hold_steps=CLOSE_STEPS),
        Segment(pose_target(picked), gripper=closed),
        Segment(pod_to_holder(carry, CARRY), gripper=closed),
        *held(pod_to_holder(carry, GATE_HEIGHT), LINE_UP_SEGMENTS, closed),  # then go in
        *[Segment(pod_to_holder(carry, dz), gripper=closed) for dz in going_in],
        *held(pod_to_holder(carry, release), GOING_IN_SEGMENTS, closed),
        Segment(None, gripper=GRIPPER_OPEN, hold_steps=CLOSE_STEPS),
        Segment(on_machine(lift)),  # straight up, the pod left behind
        Segment(on_machine(pushes[0] + [0.0, -0.03, 0.05])),
        Segment(None, gripper=closed, hold_steps=CLOSE_STEPS),
        *[Segment(on_machine(p), gripper=closed) for p in pushes],
        # the hand trails its goal (OSC kp 150): it reaches the last push, past vertical, here
        Segment(None, gripper=closed, hold_steps=PUSH_HOLD_STEPS),
        Segment(on_machine(over), gripper=closed),
        Segment(on_machine(press), gripper=closed),
        Segment(None, gripper=closed),
        Segment(on_machine(press + [0, 0, 0.05]), gripper=closed),
    ]


def coffee_expert(
    scene: Scene, first_obs: Observation, rng: np.random.Generator, style: HumanStyle | None = None
) -> ScriptedExpert:
    """A scripted coffee expert starting from the first observation's EE orientation."""
    period = task_spec(scene.task).control_period
    return ScriptedExpert(coffee_plan(scene), first_obs.eef_pose.as_quat(), rng, style, period)
