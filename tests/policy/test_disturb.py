"""Disturbances for evaluation: drawn from the scene alone, applied only to untouched blocks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from clitools import assert_one_error_line, run_cli
from demoforge.core import Observation
from demoforge.envs import make_env
from demoforge.envs.base import Displaceable
from demoforge.policy.agent import Agent
from demoforge.policy.disturb import (
    TURNS,
    Disturbance,
    DisturbConfig,
    apply_disturbance,
    draw_disturbance,
)
from demoforge.policy.evaluate import run_episode

OBJECTS = ("blue_block", "green_block")


def test_a_scenes_disturbance_depends_on_its_seed_alone() -> None:
    config = DisturbConfig(0.05, (5, 20))
    draws = [draw_disturbance(config, seed, OBJECTS) for seed in range(200)]
    assert draws[7] == draw_disturbance(config, 7, OBJECTS)
    assert {d.name for d in draws} == set(OBJECTS)
    assert {d.step for d in draws} == set(range(5, 21))
    assert all(np.linalg.norm(d.offset()) == pytest.approx(0.05) for d in draws)
    assert len({round(d.angle, 6) for d in draws}) == len(draws)


def test_disturb_config_is_validated() -> None:
    with pytest.raises(ValueError, match="distance must be positive"):
        DisturbConfig(0.0)
    with pytest.raises(ValueError, match="0 <= first <= last"):
        DisturbConfig(0.05, (20, 5))


@pytest.fixture
def stack_env() -> Displaceable:
    env = make_env("stack")
    assert isinstance(env, Displaceable)
    yield env
    env.close()


def test_a_block_slides_by_the_offset_and_nothing_else_moves(stack_env: Displaceable) -> None:
    first = stack_env.reset(3)  # type: ignore[attr-defined]
    assert set(stack_env.displaceable_objects()) == set(OBJECTS)
    before = {k: p.position for k, p in first.object_poses.items()}
    offset = np.array([0.0, 0.0])
    for turn in range(TURNS):  # the first direction whose spot is free
        offset = Disturbance(0, "green_block", 0.0, 0.05).offset(turn)
        if (moved := stack_env.displace("green_block", offset)) is not None:
            break
    assert moved is not None
    after = {k: p.position for k, p in moved.object_poses.items()}
    assert np.allclose(after["green_block"][:2], before["green_block"][:2] + offset)
    assert np.allclose(after["blue_block"], before["blue_block"])


def test_a_spot_taken_or_off_the_table_moves_nothing(stack_env: Displaceable) -> None:
    first = stack_env.reset(3)  # type: ignore[attr-defined]
    blue, green = (first.object_poses[n].position for n in OBJECTS)
    onto_blue = (blue - green)[:2]
    assert stack_env.displace("green_block", onto_blue) is None
    assert stack_env.displace("green_block", [2.0, 0.0]) is None
    with pytest.raises(ValueError, match="not a block of stack"):
        stack_env.displace("goal_region", [0.05, 0.0])
    step = stack_env.step(np.concatenate([first.eef_pose.as_pos_quat(), [-1.0]]))  # type: ignore[attr-defined]
    assert np.allclose(step.object_poses["green_block"].position[:2], green[:2], atol=1e-3)


def test_a_block_the_robot_has_touched_is_left_alone(stack_env: Displaceable) -> None:
    first = stack_env.reset(3)  # type: ignore[attr-defined]
    green = first.object_poses["green_block"].position
    down = np.concatenate([green, first.eef_pose.as_quat(), [-1.0]])
    up = np.concatenate([green + [0.0, 0.0, 0.25], first.eef_pose.as_quat(), [-1.0]])
    for goal in [down] * 40 + [up] * 40:  # the open fingers onto the block, then high above
        obs = stack_env.step(goal)  # type: ignore[attr-defined]
    assert obs.eef_pose.position[2] > 0.15  # the fingers are out of the way again
    record = apply_disturbance(stack_env, Disturbance(0, "green_block", 0.0, 0.05))
    assert record == (None, {"step": 0, "object": "green_block", "angle": 0.0, "applied": False})
    moved, untouched = apply_disturbance(stack_env, Disturbance(0, "blue_block", 0.0, 0.05))
    assert moved is not None and untouched["applied"]


def test_evaluate_disturb_records_the_same_disturbance_for_every_agent(
    stack_run: Path, tmp_path: Path
) -> None:
    reports = []
    for _ in range(2):
        result = run_cli(
            "evaluate", "--task", "stack", "--agent", "ff", "--annotations", stack_run,
            "--episodes", "2", "--disturb", "0.05", "--disturb-steps", "3,8", "--json",
        )  # fmt: skip
        assert result.returncode == 0, result.stderr
        reports.append(json.loads(result.stdout))
    logs = [[e["log"]["disturbance"] for e in r["episodes"]] for r in reports]
    assert logs[0] == logs[1]
    assert all(d["applied"] and 3 <= d["step"] <= 8 for d in logs[0])
    assert_one_error_line(
        run_cli("evaluate", "--task", "stack", "--agent", "ff", "--annotations", stack_run,
                "--episodes", "1", "--disturb", "0.05", "--disturb-steps", "8"),
        "--disturb-steps takes two steps FIRST,LAST",
    )  # fmt: skip


def test_two_agents_meet_the_same_disturbance_on_a_scene(stack_env: Displaceable) -> None:
    class Still(Agent):
        """Holds the first pose: the robot never comes near the blocks."""

        name = "still"

        def reset(self, first: Observation) -> None:
            self.goal = np.concatenate([first.eef_pose.as_pos_quat(), [-1.0]])

        def act(self, obs: Observation) -> np.ndarray:
            return self.goal

    class Up(Still):
        """Rises 1 cm a step instead."""

        name = "up"

        def act(self, obs: Observation) -> np.ndarray:
            self.goal = self.goal + [0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0]
            return self.goal

    config = DisturbConfig(0.05, (3, 8))
    logs = [run_episode(stack_env, agent, 11, 10, config)[2]["disturbance"]  # type: ignore[arg-type]
            for agent in (Still(), Up())]  # fmt: skip
    assert logs[0] == logs[1] and logs[0]["applied"]
    assert logs[0]["step"] == draw_disturbance(config, 11, OBJECTS).step
