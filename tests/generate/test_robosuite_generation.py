"""Generation on the robosuite tasks: the warp and retargeting with real rotations.

A source demo recorded with the fixture at yaw 0 is retargeted into a scene where it is
turned; the generated trajectory must turn the gripper with it and still succeed. Real
MuJoCo rollouts; skipped where the ``robosuite`` extra is not installed.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

pytest.importorskip("robosuite")

from demoforge.annotate import HeuristicAnnotator, SourceRef  # noqa: E402
from demoforge.annotate.expert_specs import expert_spec  # noqa: E402
from demoforge.annotate.keyframes import FrameReason, gripper_events  # noqa: E402
from demoforge.core import Demo, Pose  # noqa: E402
from demoforge.data.hdf5_layout import iter_demos  # noqa: E402
from demoforge.data.sources import (  # noqa: E402
    record_expert_demo,
    replay_demo,
    write_source_dataset,
)
from demoforge.envs.robosuite_tasks.coffee import Coffee  # noqa: E402
from demoforge.envs.robosuite_tasks.mug_cleanup import (  # noqa: E402
    MUG_HALF_HEIGHT,
    MugCleanup,
    mug_grip_point,
)
from demoforge.envs.rollout import execute_actions  # noqa: E402
from demoforge.generate.config import GenerateConfig  # noqa: E402
from demoforge.generate.loop import generate  # noqa: E402
from demoforge.generate.plan import plan_actions  # noqa: E402
from demoforge.retarget import GeometricRetargeter  # noqa: E402
from demoforge.retarget.mimicgen import plan_mimicgen  # noqa: E402

TURN = np.radians(35.0)
MUG_TURN = np.radians(40.0)


@pytest.fixture(scope="module")
def coffee() -> Iterator[Coffee]:
    env = Coffee(render_on_reset=False)
    yield env
    env.close()


@pytest.fixture(scope="module")
def source(coffee: Coffee) -> Demo:
    demo = record_expert_demo(coffee, 0, images=False)
    assert demo.success
    return demo


def _turned_scene(coffee: Coffee, source: Demo) -> Pose:
    """Reset ``coffee`` to the source scene with the machine turned by TURN and moved."""
    machine = source.scene.object_poses["coffee_machine"]
    turned = Pose(machine.position + [0.02, 0.04, 0.0], Rotation.from_euler("z", TURN))
    pod = source.scene.object_poses["coffee_pod"]
    pod_base = Pose(
        pod.position + [0.03, -0.02, -pod.position[2] + machine.position[2]], pod.rotation
    )
    coffee.reset_to(coffee.make_scene(turned, pod_base))
    return turned


def _yaw_change(demo: Demo, source: Demo, t_new: int, t_src: int) -> float:
    new = Rotation.from_quat(demo.eef_poses[t_new, 3:])
    old = Rotation.from_quat(source.eef_poses[t_src, 3:])
    return float((new * old.inv()).as_rotvec()[2])


def test_a_turned_machine_is_served_by_a_turned_gripper(coffee: Coffee, source: Demo) -> None:
    _turned_scene(coffee, source)
    first = coffee.observe(render=False)
    annotation = HeuristicAnnotator().annotate(
        source, SourceRef("memory", 0), np.random.default_rng(0)
    )
    result = GeometricRetargeter().retarget(annotation, source, first)
    plan = plan_actions(source, annotation, result.key_poses)
    demo = execute_actions(coffee, coffee.scene, plan.actions, first=first)
    assert demo.success, coffee.success_report()
    last = len(source) - 1  # the lid press: the gripper faces the turned machine
    assert abs(_yaw_change(demo, source, last, last) - TURN) < np.radians(3)


def test_mimicgen_moves_whole_segments_with_the_turned_machine(
    coffee: Coffee, source: Demo
) -> None:
    turned = _turned_scene(coffee, source)
    first = coffee.observe(render=False)
    actions = plan_mimicgen(source, expert_spec("coffee"), first, np.random.default_rng(0))
    demo = execute_actions(coffee, coffee.scene, actions, first=first)
    assert demo.success, coffee.success_report()
    lid_goal = (
        Rotation.from_quat(actions[-1, 3:7]) * Rotation.from_quat(source.actions[-1, 3:7]).inv()
    )
    assert abs(lid_goal.as_rotvec()[2] - TURN) < 1e-6
    assert np.allclose(turned.position[:2], first.object_poses["coffee_machine"].position[:2])


def test_generate_makes_coffee_demos_that_replay(source: Demo, tmp_path: Path) -> None:
    path = tmp_path / "coffee.hdf5"
    write_source_dataset(path, "coffee", [source], 0)
    result = generate(GenerateConfig(task="coffee", source=path, out=tmp_path / "run", num_demos=2))
    assert result.complete
    env = Coffee(render_on_reset=False)
    try:
        demos = list(iter_demos(result.store.dataset_path))
        assert len(demos) == 2
        for demo in demos:
            assert replay_demo(env, demo).success
    finally:
        env.close()


@pytest.fixture(scope="module")
def mug_cleanup() -> Iterator[MugCleanup]:
    env = MugCleanup(render_on_reset=False)
    yield env
    env.close()


@pytest.fixture(scope="module")
def mug_source(mug_cleanup: MugCleanup) -> Demo:
    demo = record_expert_demo(mug_cleanup, 0, images=False)
    assert demo.success
    return demo


def _turned_mug_scene(env: MugCleanup, source: Demo) -> Pose:
    """Reset ``env`` to the source scene with the mug moved and turned by MUG_TURN."""
    mug = source.scene.object_poses["mug"]
    turned = Pose(
        mug.position + [0.02, 0.02, 0.0], Rotation.from_euler("z", MUG_TURN) * mug.rotation
    )
    base = turned @ Pose.from_position([0.0, 0.0, -MUG_HALF_HEIGHT])
    env.reset_to(env.make_scene(source.scene.object_poses["cabinet"], base))
    return turned


def _mug_grasp_step(source: Demo) -> int:
    closes = [
        f.timestep
        for f in gripper_events(source.actions[:, 7])
        if f.reason is FrameReason.GRIPPER_CLOSES
    ]
    return closes[1]  # the first close holds the drawer handle, the second the mug's


def test_a_turned_mug_is_grasped_by_its_turned_handle(
    mug_cleanup: MugCleanup, mug_source: Demo
) -> None:
    turned = _turned_mug_scene(mug_cleanup, mug_source)
    first = mug_cleanup.observe(render=False)
    annotation = HeuristicAnnotator().annotate(
        mug_source, SourceRef("memory", 0), np.random.default_rng(0)
    )
    result = GeometricRetargeter().retarget(annotation, mug_source, first)
    plan = plan_actions(mug_source, annotation, result.key_poses)
    demo = execute_actions(mug_cleanup, mug_cleanup.scene, plan.actions, first=first)
    assert demo.success, mug_cleanup.success_report()
    grasp = _mug_grasp_step(mug_source)
    assert abs(_yaw_change(demo, mug_source, grasp, grasp) - MUG_TURN) < np.radians(3)
    handle = (turned @ mug_grip_point()).position
    assert np.linalg.norm(demo.eef_poses[grasp, :3] - handle) < 0.01


def test_mimicgen_grasps_the_turned_mug_by_its_turned_handle(
    mug_cleanup: MugCleanup, mug_source: Demo
) -> None:
    turned = _turned_mug_scene(mug_cleanup, mug_source)
    first = mug_cleanup.observe(render=False)
    spec = expert_spec("mug-cleanup")
    actions = plan_mimicgen(mug_source, spec, first, np.random.default_rng(0))
    demo = execute_actions(mug_cleanup, mug_cleanup.scene, actions, first=first)
    assert demo.success, mug_cleanup.success_report()
    handle = (turned @ mug_grip_point()).position
    at_handle = int(np.argmin(np.linalg.norm(actions[:, :3] - handle, axis=1)))
    assert np.linalg.norm(actions[at_handle, :3] - handle) < 0.01
    grasp = _mug_grasp_step(mug_source)
    turn = (
        Rotation.from_quat(actions[at_handle, 3:7])
        * Rotation.from_quat(mug_source.actions[grasp, 3:7]).inv()
    )
    assert abs(turn.as_rotvec()[2] - MUG_TURN) < np.radians(1)
