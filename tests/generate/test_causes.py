"""Which failed rollouts are put down to a scene that moved on its own."""

from __future__ import annotations

import numpy as np

from demoforge.core import Demo, Pose, Scene
from demoforge.generate.causes import moved_before_touched

STEPS = 20
STILL = np.array([0.0, 0.0, 0.0, 1.0])  # xyzw


def path(start: list[float], end: list[float], start_step: int = 0) -> np.ndarray:
    """Positions that stand at ``start``, then move to ``end`` from ``start_step`` on."""
    s = np.clip((np.arange(STEPS) - start_step) / max(STEPS - 1 - start_step, 1), 0.0, 1.0)
    xyz = (1 - s)[:, None] * np.asarray(start) + s[:, None] * np.asarray(end)
    return np.concatenate([xyz, np.tile(STILL, (STEPS, 1))], axis=1)


def demo(tool: np.ndarray, **objects: np.ndarray) -> Demo:
    scene = Scene("stack", {k: Pose.from_pos_quat(v[0]) for k, v in objects.items()})
    actions = np.concatenate([tool, np.zeros((STEPS, 1))], axis=1)
    return Demo("stack", scene, tool, np.zeros(STEPS), actions, objects)


def test_a_block_that_walks_off_before_the_arm_comes_moved_on_its_own() -> None:
    tool = path([0.5, 0.0, 0.2], [0.0, 0.0, 0.05], 10)
    walking = path([0.0, 0.0, 0.02], [0.0, 0.1, 0.02])
    assert moved_before_touched(demo(tool, green=walking), ["green"]) == ("green",)


def test_a_block_knocked_by_the_tool_or_by_the_block_it_carries_was_touched() -> None:
    tool = path([0.1, 0.0, 0.05], [-0.1, 0.0, 0.05])  # the tool sweeps through
    knocked = path([0.0, 0.0, 0.02], [-0.1, 0.0, 0.02], 10)
    assert moved_before_touched(demo(tool, green=knocked), ["green"]) == ()
    carried = path([0.2, 0.0, 0.02], [0.0, 0.0, 0.02])  # dragged along the table
    tool = carried + [0.0, 0.0, 0.03, 0.0, 0.0, 0.0, 0.0]  # holding it 3 cm below
    knocked = path([0.0, 0.0, 0.02], [-0.05, 0.0, 0.02], 15)  # the carried block arrives
    assert np.linalg.norm(tool[15, :3] - knocked[15, :3]) > 0.05  # the tool itself is not near
    assert moved_before_touched(demo(tool, blue=carried, green=knocked), ["blue", "green"]) == ()
