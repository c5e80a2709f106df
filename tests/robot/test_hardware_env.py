from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoforge.core import Pose, Scene
from demoforge.envs.base import TaskEnv, TaskSpec, Workspace
from demoforge.envs.rollout import execute_actions
from demoforge.perception.errors import PerceptionError
from demoforge.robot.errors import OperatorAbort, RobotConfigError, RobotError, UnsafeCommandError
from demoforge.robot.hardware_env import HardwareTaskConfig, HardwareTaskEnv
from demoforge.robot.limits import SafetyLimits
from demoforge.robot.operator import ConsoleOperator, ScriptedOperator
from demoforge.robot.protocol import Capture
from demoforge.robot.simulated import SimulatedRobot

WORKSPACE = Workspace((0.2, -0.3, 0.0), (0.7, 0.3, 0.5))
SPEC = TaskSpec(
    name="mug-cleanup-hw",
    description="Put the mug in the drawer.",
    object_names=("mug",),
    step_budget=50,
    workspace=WORKSPACE,
    entry_point="demoforge.robot.hardware_env:HardwareTaskEnv",
    simulator="hardware",
)
DOWN = Rotation.from_euler("x", 180.0, degrees=True)
HOME = Pose(np.array([0.45, 0.0, 0.3]), DOWN)
CONFIG = HardwareTaskConfig(SPEC, SafetyLimits(WORKSPACE), HOME)
MUG = Pose(np.array([0.5, 0.1, 0.05]), Rotation.from_euler("z", 30, degrees=True))


class ScriptedPoses:
    """A STAND-IN pose source: the mug where the test says, or a perception failure."""

    def __init__(self, failures: int = 0) -> None:
        self.failures = failures
        self.calls = 0

    def poses(self, capture: Capture) -> dict[str, Pose]:
        self.calls += 1
        if self.calls <= self.failures:
            raise PerceptionError("'mug' was not detected in any camera of frame 1")
        return {"mug": MUG}


def make(
    verdicts: tuple[bool, ...] = (True,), failures: int = 0
) -> tuple[HardwareTaskEnv, SimulatedRobot, ScriptedOperator]:
    robot = SimulatedRobot(Pose(np.array([0.3, -0.2, 0.2]), DOWN), closed_width=0.06)
    operator = ScriptedOperator(verdicts)
    env = HardwareTaskEnv(robot, operator, ScriptedPoses(failures), CONFIG)
    return env, robot, operator


def action(x: float, z: float, gripper: float) -> np.ndarray:
    return np.array([x, 0.0, z, *DOWN.as_quat(), gripper])


def test_it_is_a_task_env_and_a_rollout_runs_end_to_end() -> None:
    env, robot, operator = make()
    first = env.reset(7)
    assert isinstance(env, TaskEnv)  # (its scene exists once an episode runs)
    assert first.eef_pose.isclose(HOME, atol_m=1e-9, atol_rad=1e-9)  # travelled home
    assert robot.gripper_commands == [-1.0] and len(robot.moves) > 1
    assert first.object_poses["mug"].isclose(MUG) and "overview" in first.images
    assert env.scene.seed == 7 and env.scene.object_poses["mug"].isclose(MUG)
    assert "Put the mug in the drawer." in operator.requests[0]
    sent = len(robot.moves)
    actions = [action(0.45 + 0.005 * k, 0.3 - 0.005 * k, 1.0 if k > 2 else -1.0) for k in range(5)]
    demo = execute_actions(env, env.scene, actions, first=first, images=True, source="hw")
    assert len(robot.moves) == sent + 5
    assert robot.ee_pose().isclose(Pose.from_pos_quat(actions[-1][:7]), atol_m=1e-12)
    assert demo.success is True and len(demo) == 5 and demo.images["overview"].shape[0] == 5
    assert demo.gripper_widths[-1] == pytest.approx(0.06)
    assert env.success_report() == {"operator": True} and operator.judged == 1  # asked once


def test_an_unsafe_action_is_refused_before_the_driver_moves_and_the_robot_stops() -> None:
    env, robot, _ = make()
    env.reset(0)
    env.step(action(0.455, 0.3, -1.0))
    sent, commands = len(robot.moves), len(robot.gripper_commands)
    with pytest.raises(UnsafeCommandError, match="outside the workspace"):
        env.step(action(0.46, -0.02, -1.0))  # below the table
    with pytest.raises(UnsafeCommandError, match="max_step"):
        env.step(action(0.46, 0.45, -1.0))  # a 15 cm jump
    assert len(robot.moves) == sent and len(robot.gripper_commands) == commands
    assert robot.stops == 2


def test_a_plan_with_an_unsafe_step_is_refused_before_anything_moves() -> None:
    env, robot, _ = make()
    env.reset(0)
    sent = len(robot.moves)
    plan = [action(0.45 + 0.005 * k, 0.3, -1.0) for k in range(5)]
    env.check_plan(plan)
    plan[3] = action(0.95, 0.3, -1.0)
    with pytest.raises(UnsafeCommandError, match=r"step 3 of 5 .*outside the workspace"):
        env.check_plan(plan)
    assert len(robot.moves) == sent


def test_the_operator_is_asked_again_while_the_scene_cannot_be_perceived() -> None:
    env, _, operator = make(failures=2)
    env.reset(0)
    assert len(operator.requests) == 3
    assert "could not be perceived: 'mug' was not detected" in operator.requests[1]
    env, _, operator = make(failures=5)
    with pytest.raises(RobotError, match="could not be perceived after 3 resets"):
        env.reset(0)
    with pytest.raises(RobotError, match=r"no episode yet"):
        env.step(action(0.45, 0.3, -1.0))


def test_reset_to_shows_the_operator_where_the_objects_go() -> None:
    env, _, operator = make()
    stored = Scene(SPEC.name, {"mug": MUG}, {"drawer": "left"}, seed=3)
    env.reset_to(stored)
    assert "mug: x 500 mm, y 100 mm, z 50 mm, yaw 30 deg" in operator.requests[0]
    assert env.scene.params["drawer"] == "left" and env.scene.seed == 3
    with pytest.raises(RobotError, match="scene is of task 'stack'"):
        env.reset_to(Scene("stack", {"mug": MUG}))
    with pytest.raises(RobotError, match=r"no camera 'wrist'; the cameras are \['overview'\]"):
        env.render("wrist")


def test_a_home_outside_the_workspace_is_a_config_error() -> None:
    with pytest.raises(RobotConfigError, match=r"HardwareTaskConfig.home: .*outside"):
        HardwareTaskConfig(SPEC, SafetyLimits(WORKSPACE), Pose.from_position([0.0, 0.0, 0.3]))


def test_the_console_operator_reads_answers_and_aborts_on_q() -> None:
    answers = iter(["", "maybe", "Y", "n", "q"])
    prompts: list[str] = []

    def ask(prompt: str) -> str:
        prompts.append(prompt)
        return next(answers)

    operator = ConsoleOperator(ask)
    operator.reset_scene("Place the mug.")
    assert operator.confirm_success("Put the mug away.") is True
    assert "Please answer y or n, got 'maybe'" in prompts[2]
    assert operator.confirm_success("Put the mug away.") is False
    with pytest.raises(OperatorAbort, match="stopped the run"):
        operator.reset_scene("Place the mug.")
