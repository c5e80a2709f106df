from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoforge.core import Pose
from demoforge.envs.base import Workspace
from demoforge.robot.errors import RobotConfigError, UnsafeCommandError
from demoforge.robot.guard import GuardedRobot
from demoforge.robot.limits import (
    SafetyLimits,
    check_move,
    check_trajectory,
    plan_travel,
)
from demoforge.robot.simulated import SimulatedRobot

LIMITS = SafetyLimits(Workspace((0.2, -0.3, 0.0), (0.7, 0.3, 0.5)))
DOWN = Rotation.from_euler("x", 180.0, degrees=True)
HOME = Pose(np.array([0.45, 0.0, 0.3]), DOWN)


def at(x: float, y: float, z: float) -> Pose:
    return Pose(np.array([x, y, z]), DOWN)


def guarded() -> tuple[GuardedRobot, SimulatedRobot]:
    robot = SimulatedRobot(HOME)
    return GuardedRobot(robot, LIMITS), robot


def test_a_goal_outside_the_workspace_is_refused_before_the_driver_sees_anything() -> None:
    guard, robot = guarded()
    with pytest.raises(UnsafeCommandError, match=r"outside the workspace.*z = -0.010 m"):
        guard.send(at(0.45, 0.0, -0.01), -1.0, 0.1)
    assert robot.moves == [] and robot.gripper_commands == []


def test_a_jump_and_a_too_fast_move_are_refused_and_nothing_is_sent() -> None:
    guard, robot = guarded()
    with pytest.raises(UnsafeCommandError, match=r"0.100 m from the previous goal.*max_step"):
        guard.move_to(at(0.55, 0.0, 0.3), 10.0)
    with pytest.raises(UnsafeCommandError, match=r"0.020 m in 0.040 s is 0.500 m/s.*0.250"):
        guard.move_to(at(0.47, 0.0, 0.3), 0.04)
    turned = Pose(HOME.position, Rotation.from_euler("z", 30, degrees=True) * DOWN)
    with pytest.raises(UnsafeCommandError, match=r"turns 30.0 deg.*max_rotation_step"):
        guard.move_to(turned, 10.0)
    with pytest.raises(UnsafeCommandError, match=r"gripper command must lie in \[-1, 1\]"):
        guard.send(at(0.46, 0.0, 0.3), 2.0, 0.1)
    assert robot.moves == [] and robot.gripper_commands == []


def test_goals_are_checked_against_the_last_goal_sent() -> None:
    guard, robot = guarded()
    for k in range(1, 6):  # 5 steps of 2 cm, 10 cm in all: each is within max_step
        guard.send(at(0.45 + 0.02 * k, 0.0, 0.3), 1.0, 0.1)
    assert len(robot.moves) == 5 and robot.gripper_commands == [1.0] * 5
    assert np.allclose(robot.ee_pose().position, [0.55, 0.0, 0.3])
    guard.stop()  # after a stop the measured pose is the reference again
    with pytest.raises(UnsafeCommandError, match="max_step"):
        guard.move_to(at(0.45, 0.0, 0.3), 10.0)


def test_travel_splits_a_long_move_into_steps_within_the_limits() -> None:
    start, goal = at(0.25, -0.25, 0.05), Pose(np.array([0.65, 0.25, 0.45]), Rotation.identity())
    travel = plan_travel(start, goal, LIMITS)
    assert travel.goals[-1].isclose(goal, atol_m=1e-12, atol_rad=1e-9)
    previous = start
    for step in travel.goals:
        check_move(previous, step, travel.duration, LIMITS)  # raises if any step breaks a limit
        previous = step
    guard, robot = guarded()
    guard.travel_to(goal)
    assert robot.ee_pose().isclose(goal, atol_m=1e-12, atol_rad=1e-9)
    assert len(robot.moves) == len(plan_travel(HOME, goal, LIMITS).goals) > 1


def test_travel_out_of_the_workspace_or_from_outside_it_moves_nothing() -> None:
    guard, robot = guarded()
    with pytest.raises(UnsafeCommandError, match="outside the workspace"):
        guard.travel_to(at(0.9, 0.0, 0.3))
    outside = SimulatedRobot(at(0.45, 0.0, 0.6))  # the arm starts above the box
    with pytest.raises(UnsafeCommandError, match=r"step 0 of .*outside the workspace"):
        GuardedRobot(outside, LIMITS).travel_to(HOME)
    assert robot.moves == [] and outside.moves == []


def test_a_plan_is_refused_at_its_first_unsafe_step() -> None:
    actions = [[0.45 + 0.005 * k, 0.0, 0.3, *DOWN.as_quat(), -1.0] for k in range(1, 5)]
    check_trajectory(HOME, actions, 0.04, LIMITS)
    actions[2] = [0.45, 0.0, 0.4, *DOWN.as_quat(), -1.0]
    with pytest.raises(UnsafeCommandError, match=r"step 2 of 4 .*max_step"):
        check_trajectory(HOME, actions, 0.04, LIMITS)
    with pytest.raises(UnsafeCommandError, match=r"step 1: an action is 8 finite values"):
        check_trajectory(HOME, [actions[0], [np.nan] * 8], 0.04, LIMITS)


@pytest.mark.parametrize("field", ["max_linear_speed", "max_step"])
def test_limits_are_validated_naming_the_field(field: str) -> None:
    with pytest.raises(RobotConfigError, match=rf"SafetyLimits.{field} must be positive, got -1"):
        SafetyLimits(LIMITS.workspace, **{field: -1.0})
