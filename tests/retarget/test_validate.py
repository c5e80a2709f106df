"""The plan validator: it refuses plans that cannot work and lets the recorded ones through."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numpy.typing import ArrayLike, NDArray

from demoforge.core import Observation, Pose, Scene
from demoforge.data.sources import record_expert_demo
from demoforge.envs import make_env
from demoforge.envs.base import PlanShaped
from demoforge.envs.blocks.tasks import StackEnv
from demoforge.envs.checker import check_task
from demoforge.envs.registry import TASKS as TASKS_BY_NAME
from demoforge.envs.registry import simulator_installed, task_names, task_spec
from demoforge.geometry.boxes import Box, PlanGeometry
from demoforge.retarget.validate import ViolationKind, check_plan, dwell_steps

DOWN = [1.0, 0.0, 0.0, 0.0]  # xyzw, the gripper pointing down
BLOCK = np.full(3, 0.02)


def plan(*waypoints: tuple[float, float, float, float], steps: int = 10) -> np.ndarray:
    """Straight moves between ``(x, y, z, gripper)`` waypoints, ``steps`` actions each."""
    rows = []
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        for s in np.linspace(0.0, 1.0, steps, endpoint=False):
            xyz = (1 - s) * np.asarray(a[:3]) + s * np.asarray(b[:3])
            rows.append([*xyz, *DOWN, a[3]])
    rows += [[*waypoints[-1][:3], *DOWN, waypoints[-1][3]]] * steps
    return np.array(rows)


def reach_within(radius: float) -> Callable[[np.ndarray], np.ndarray]:
    """A stand-in for an arm's IK: a ball of ``radius`` around the origin, reached exactly."""
    return lambda poses: np.maximum(np.linalg.norm(poses[:, :3], axis=1) - radius, 0.0)


def blocks(*boxes: Box) -> PlanGeometry:
    return PlanGeometry(0.0, boxes, 0.01, 0.0, reach_within(0.8))


BLUE = Box("blue", Pose.from_position([0.2, 0.0, 0.02]), BLOCK)
GREEN = Box("green", Pose.from_position([0.0, 0.2, 0.02]), BLOCK)
OPEN, CLOSED = -1.0, 1.0
PICK_AND_STACK = plan(
    (0.0, 0.0, 0.2, OPEN), (0.0, 0.2, 0.2, OPEN), (0.0, 0.2, 0.02, OPEN), (0.0, 0.2, 0.02, CLOSED),
    (0.0, 0.2, 0.2, CLOSED), (0.2, 0.0, 0.2, CLOSED), (0.2, 0.0, 0.065, CLOSED),
    (0.2, 0.0, 0.065, OPEN), (0.2, 0.0, 0.2, OPEN),
)  # fmt: skip


def test_a_clean_pick_and_stack_passes() -> None:
    assert check_plan(PICK_AND_STACK, blocks(BLUE, GREEN)) == ()


def test_a_goal_out_of_reach_is_refused_where_the_arm_must_get_to_it() -> None:
    far = plan((0.0, 0.0, 0.2, OPEN), (0.9, 0.0, 0.2, OPEN))
    (violation,) = check_plan(far, blocks())
    assert violation.kind is ViolationKind.UNREACHABLE and violation.step >= 10
    swept = plan((0.0, 0.0, 0.2, OPEN), (0.9, 0.0, 0.2, OPEN), (0.0, 0.0, 0.2, OPEN), steps=3)
    swept = np.concatenate([swept[:3], swept[-10:]])  # passes 0.9 m once, never stands there
    assert 3 not in dwell_steps(swept)


def test_only_goals_where_the_arm_acts_must_be_reached() -> None:
    """A retreat after the last release, or a via point in free air, may lie out of reach."""
    retreat = plan((0.0, 0.0, 0.2, OPEN), (0.7, 0.0, 0.05, OPEN), (0.7, 0.0, 0.05, CLOSED),
                   (0.7, 0.0, 0.05, OPEN), (0.7, 0.0, 0.6, OPEN))  # fmt: skip
    assert check_plan(retreat, blocks()) == ()
    released_out_of_reach = plan((0.0, 0.0, 0.2, OPEN), (0.7, 0.0, 0.6, OPEN),
                                 (0.7, 0.0, 0.6, CLOSED), (0.7, 0.0, 0.6, OPEN))  # fmt: skip
    (violation,) = check_plan(released_out_of_reach, blocks())
    assert violation.kind is ViolationKind.UNREACHABLE
    via_out_of_reach = plan((0.0, 0.0, 0.2, OPEN), (0.0, 0.2, 0.02, OPEN),
                            (0.0, 0.2, 0.02, CLOSED), (0.7, 0.0, 0.6, CLOSED),
                            (0.2, 0.0, 0.1, CLOSED), (0.2, 0.0, 0.1, OPEN))  # fmt: skip
    assert check_plan(via_out_of_reach, blocks(GREEN)) == ()


def test_fingertips_through_the_table_are_refused() -> None:
    low = plan((0.0, 0.0, 0.2, OPEN), (0.0, 0.0, -0.03, OPEN), (0.0, 0.0, 0.2, OPEN))
    (violation,) = check_plan(low, blocks())
    assert violation.kind is ViolationKind.BELOW_TABLE and "30 mm below" in violation.detail


def test_fingers_through_a_block_they_do_not_grasp_are_refused() -> None:
    through = plan((0.3, 0.0, 0.02, OPEN), (0.1, 0.0, 0.02, OPEN), (0.0, 0.2, 0.02, OPEN),
                   (0.0, 0.2, 0.02, CLOSED))  # fmt: skip
    (violation,) = check_plan(through, blocks(BLUE, GREEN))
    assert violation.kind is ViolationKind.COLLISION and "into blue" in violation.detail


def test_a_carried_block_dragged_into_another_is_refused() -> None:
    """MimicGen's straight bridge on stack: the carried block swept low into the placed one."""
    dragged = PICK_AND_STACK.copy()
    carrying = (dragged[:, 7] > 0) & (dragged[:, 0] > 0.05)
    dragged[carrying, 2] = 0.03  # carried at the table instead of over the blue block
    (violation,) = check_plan(dragged, blocks(BLUE, GREEN))
    assert violation.kind is ViolationKind.COLLISION
    assert "the carried green sinks" in violation.detail and "into blue" in violation.detail


def test_open_fingers_sliding_off_a_put_down_block_along_their_opening_push_it() -> None:
    """MimicGen's bridge off the placed block at table height, toward the next one."""
    put_down = plan((0.0, 0.2, 0.02, OPEN), (0.0, 0.2, 0.02, CLOSED), (0.0, 0.2, 0.1, CLOSED),
                    (0.2, 0.0, 0.02, CLOSED), (0.2, 0.0, 0.02, OPEN))  # fmt: skip

    def leave(x: float, y: float, z: float) -> np.ndarray:
        return np.concatenate([put_down, plan((0.2, 0.0, 0.02, OPEN), (x, y, z, OPEN))])

    (violation,) = check_plan(leave(0.2, -0.1, 0.02), blocks(GREEN))  # along the tool's y
    assert violation.kind is ViolationKind.COLLISION and "push it" in violation.detail
    assert check_plan(leave(0.3, 0.0, 0.02), blocks(GREEN)) == ()  # along the fingers' plane
    assert check_plan(leave(0.2, 0.0, 0.15), blocks(GREEN)) == ()  # lifted off


def test_a_carried_block_set_down_onto_another_from_above_is_not_a_collision() -> None:
    pressed = PICK_AND_STACK.copy()
    pressed[(pressed[:, 0] > 0.15) & (pressed[:, 2] < 0.07), 2] = 0.05  # 15 mm into blue
    assert check_plan(pressed, blocks(BLUE, GREEN)) == ()


# the d1 variants differ from d0 only in how scenes are drawn
TASKS = [pytest.param(t, marks=pytest.mark.slow) if t.endswith("-d1") else t for t in task_names()]


@pytest.mark.parametrize("task", TASKS)
def test_every_tasks_recorded_source_demo_passes_and_a_bad_plan_does_not(task: str) -> None:
    _check_recorded_source_demo_and_bad_plans(task)


def _check_recorded_source_demo_and_bad_plans(task: str) -> None:
    spec = task_spec(task)
    if not simulator_installed(spec):
        pytest.skip(f"{spec.simulator} is not installed")
    env = make_env(task, render_on_reset=False)
    try:
        if not isinstance(env, PlanShaped):  # optional: such a task goes unchecked
            pytest.skip(f"{task} has no shapes for the plan validator")
        # the expert's demo as `record` makes it, without the images it does not look at
        # (drawing them took most of the time: 17 of 20 s on kitchen)
        demo = record_expert_demo(env, 0, images=False)
        env.reset_to(demo.scene)
        geometry = env.plan_geometry()
        assert check_plan(demo.actions, geometry) == ()
        far, low = demo.actions.copy(), demo.actions.copy()
        released = np.flatnonzero(np.diff(np.sign(far[:, 7])) != 0)[-1] + 1
        far[released, 0] += 1.5  # the goal of the last gripper change 1.5 m further out
        low[5:8, 2] = geometry.table_z - 0.05
        assert {v.kind for v in check_plan(far, geometry)} == {ViolationKind.UNREACHABLE}
        assert ViolationKind.BELOW_TABLE in {v.kind for v in check_plan(low, geometry)}
    finally:
        env.close()


class WithoutShapes:
    """A minimal plugin task: the stack world behind the TaskEnv methods alone, no shapes."""

    def __init__(self, **kwargs: Any) -> None:
        self._env = StackEnv(**kwargs)
        self._env.spec = self.spec = WITHOUT_SHAPES  # its scenes are of this task

    @property
    def scene(self) -> Scene:
        return self._env.scene

    def reset(self, seed: int | None = None) -> Observation:
        return self._env.reset(seed)

    def reset_to(self, scene: Scene) -> Observation:
        return self._env.reset_to(scene)

    def step(self, action: ArrayLike) -> Observation:
        return self._env.step(action)

    def is_success(self) -> bool:
        return self._env.is_success()

    def success_report(self) -> dict[str, bool]:
        return self._env.success_report()

    def render(self, camera: str = "overview") -> NDArray[np.uint8]:
        return self._env.render(camera)

    def close(self) -> None:
        self._env.close()


WITHOUT_SHAPES = dataclasses.replace(
    task_spec("stack"), name="without-shapes", entry_point=f"{__name__}:WithoutShapes"
)


def test_a_task_without_the_validators_shapes_is_skipped_not_failed(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """plan_geometry is optional (the CLI says so and checks nothing), as a plugin may lack it."""
    monkeypatch.setitem(TASKS_BY_NAME, WITHOUT_SHAPES.name, WITHOUT_SHAPES)
    assert check_task(WITHOUT_SHAPES.name) == WITHOUT_SHAPES  # a task in every other respect
    with pytest.raises(pytest.skip.Exception, match="no shapes for the plan validator"):
        _check_recorded_source_demo_and_bad_plans(WITHOUT_SHAPES.name)
