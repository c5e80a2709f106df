"""Generation on the robosuite tasks: the warp and retargeting with real rotations.

A source demo recorded with the fixture at its d0 yaw is retargeted into a scene where it is
turned further; the generated trajectory must turn the gripper with it and still succeed. Real
MuJoCo rollouts; skipped where the ``robosuite`` extra is not installed.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

pytest.importorskip("robosuite")

from demoforge.annotate import HeuristicAnnotator, SourceRef  # noqa: E402
from demoforge.annotate.expert_specs import mimicgen_annotation  # noqa: E402
from demoforge.annotate.keyframes import FrameReason, gripper_events  # noqa: E402
from demoforge.core import Demo, Pose  # noqa: E402
from demoforge.data.hdf5_layout import iter_demos  # noqa: E402
from demoforge.data.sources import (  # noqa: E402
    record_expert_demo,
    replay_demo,
    write_source_dataset,
)
from demoforge.envs.experts.mug_cleanup import MUG_GRIP  # noqa: E402
from demoforge.envs.experts.poses import HANDLE_CLOSE_STEPS  # noqa: E402
from demoforge.envs.robosuite_tasks.coffee import Coffee  # noqa: E402
from demoforge.envs.robosuite_tasks.kitchen import Kitchen  # noqa: E402
from demoforge.envs.robosuite_tasks.mug_cleanup import MUG_BOTTOM, MugCleanup  # noqa: E402
from demoforge.envs.robosuite_tasks.world import SuiteTask  # noqa: E402
from demoforge.envs.rollout import execute_actions, execute_stages  # noqa: E402
from demoforge.generate.config import GenerateConfig  # noqa: E402
from demoforge.generate.loop import generate  # noqa: E402
from demoforge.retarget import GeometricRetargeter  # noqa: E402
from demoforge.retarget.mimicgen import MimicGenConfig, MimicGenPlan  # noqa: E402
from demoforge.retarget.plan import plan_actions  # noqa: E402

TURN = np.radians(35.0)
MUG_TURN = np.radians(40.0)
STOVE_TURN = np.radians(30.0)


@pytest.fixture(scope="module")
def coffee() -> Iterator[Coffee]:
    env = Coffee(render_on_reset=False)
    yield env
    env.close()


@pytest.fixture(scope="module")
def source(coffee: Coffee) -> Demo:
    return _expert_source(coffee)


def _turned_scene(coffee: Coffee, source: Demo) -> Pose:
    """Reset ``coffee`` to the source scene with the machine turned by TURN and moved."""
    machine = source.scene.object_poses["coffee_machine"]
    turn = Rotation.from_euler("z", TURN) * machine.rotation
    turned = Pose(machine.position + [0.02, 0.04, 0.0], turn)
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


def _expert_source(env: SuiteTask) -> Demo:
    demo = record_expert_demo(env, 0, images=False)
    assert demo.success
    return demo


def _heuristic_rollout(env: SuiteTask, source: Demo) -> Demo:
    """Heuristic annotation, geometric retargeting and the warp, run in ``env``'s scene."""
    first = env.observe(render=False)
    annotation = HeuristicAnnotator().annotate(
        source, SourceRef("memory", 0), np.random.default_rng(0)
    )
    result = GeometricRetargeter().retarget(annotation, source, first)
    plan = plan_actions(source, annotation, result.key_poses)
    demo = execute_actions(env, env.scene, plan.actions, first=first)
    assert demo.success, env.success_report()
    return demo


def _mimicgen_plan(source: Demo) -> MimicGenPlan:
    """MimicGen's plan of ``source``, without its action noise: these tests check where its
    segments go, which the noise only blurs."""
    annotation = mimicgen_annotation(source, SourceRef("memory", 0))
    quiet = MimicGenConfig(action_noise=0.0)
    return MimicGenPlan(source, annotation, np.random.default_rng(0), quiet)


def _mimicgen_rollout(env: SuiteTask, source: Demo) -> NDArray[np.float64]:
    """MimicGen's plan run a subtask at a time in ``env``'s scene, checked to succeed."""
    first = env.observe(render=False)
    demo = execute_stages(env, env.scene, _mimicgen_plan(source), first=first)
    assert demo.success, env.success_report()
    return demo.actions


def _assert_generated_demos_replay(env: SuiteTask, source: Demo, tmp_path: Path) -> None:
    task = env.spec.name
    path = tmp_path / f"{task}.hdf5"
    write_source_dataset(path, task, [source], 0)
    result = generate(GenerateConfig(task=task, source=path, out=tmp_path / "run", num_demos=2))
    assert result.complete
    demos = list(iter_demos(result.store.dataset_path))
    assert len(demos) == 2
    for demo in demos:
        assert replay_demo(env, demo).success


def test_a_turned_machine_is_served_by_a_turned_gripper(coffee: Coffee, source: Demo) -> None:
    _turned_scene(coffee, source)
    demo = _heuristic_rollout(coffee, source)
    last = len(source) - 1  # the lid press: the gripper faces the turned machine
    assert abs(_yaw_change(demo, source, last, last) - TURN) < np.radians(3)


def test_mimicgen_moves_whole_segments_with_the_turned_machine(
    coffee: Coffee, source: Demo
) -> None:
    turned = _turned_scene(coffee, source)
    # planned only: MimicGen replays the insertion open loop, and with the pod's 0.7 mm of
    # clearance that misses in some scenes (MimicGen's own coffee generates at 78 %)
    first = coffee.observe(render=False)
    actions = _mimicgen_plan(source).preview(first)
    lid_goal = (
        Rotation.from_quat(actions[-1, 3:7]) * Rotation.from_quat(source.actions[-1, 3:7]).inv()
    )
    assert abs(lid_goal.as_rotvec()[2] - TURN) < 1e-6
    assert np.allclose(turned.position[:2], first.object_poses["coffee_machine"].position[:2])


def test_generate_makes_coffee_demos_that_replay(
    coffee: Coffee, source: Demo, tmp_path: Path
) -> None:
    _assert_generated_demos_replay(coffee, source, tmp_path)


@pytest.fixture(scope="module")
def mug_cleanup() -> Iterator[MugCleanup]:
    env = MugCleanup(render_on_reset=False)
    yield env
    env.close()


@pytest.fixture(scope="module")
def mug_source(mug_cleanup: MugCleanup) -> Demo:
    return _expert_source(mug_cleanup)


def _turned_mug_scene(env: MugCleanup, source: Demo) -> Pose:
    """Reset ``env`` to the source scene with the mug moved and turned by MUG_TURN."""
    mug = source.scene.object_poses["mug"]
    turned = Pose(
        mug.position + [0.02, 0.02, 0.0], Rotation.from_euler("z", MUG_TURN) * mug.rotation
    )
    base = turned @ Pose.from_position([0.0, 0.0, MUG_BOTTOM])
    env.reset_to(env.make_scene(source.scene.object_poses["cabinet"], base))
    return turned


def _event_steps(source: Demo, reason: FrameReason) -> list[int]:
    return [f.timestep for f in gripper_events(source.actions[:, 7]) if f.reason is reason]


def _mug_grasp_step(source: Demo) -> int:
    # The first close holds the drawer handle, the second the mug's.
    return _event_steps(source, FrameReason.GRIPPER_CLOSES)[1]


def test_a_turned_mug_is_grasped_by_its_turned_handle(
    mug_cleanup: MugCleanup, mug_source: Demo
) -> None:
    turned = _turned_mug_scene(mug_cleanup, mug_source)
    demo = _heuristic_rollout(mug_cleanup, mug_source)
    grasp = _mug_grasp_step(mug_source)
    assert abs(_yaw_change(demo, mug_source, grasp, grasp) - MUG_TURN) < np.radians(3)
    handle = turned.transform_points(MUG_GRIP)
    assert np.linalg.norm(demo.actions[grasp, :3] - handle) < 0.01, "it closes there"
    # the hand arrives while the fingers close (the warped approach is quicker than the source's)
    shut = grasp + HANDLE_CLOSE_STEPS // 2
    assert np.linalg.norm(demo.eef_poses[shut, :3] - handle) < 0.01


def test_mimicgen_grasps_the_turned_mug_by_its_turned_handle(
    mug_cleanup: MugCleanup, mug_source: Demo
) -> None:
    turned = _turned_mug_scene(mug_cleanup, mug_source)
    actions = _mimicgen_rollout(mug_cleanup, mug_source)
    handle = turned.transform_points(MUG_GRIP)
    at_handle = int(np.argmin(np.linalg.norm(actions[:, :3] - handle, axis=1)))
    assert np.linalg.norm(actions[at_handle, :3] - handle) < 0.01
    grasp = _mug_grasp_step(mug_source)
    turn = (
        Rotation.from_quat(actions[at_handle, 3:7])
        * Rotation.from_quat(mug_source.actions[grasp, 3:7]).inv()
    )
    assert abs(turn.as_rotvec()[2] - MUG_TURN) < np.radians(1)


@pytest.fixture(scope="module")
def kitchen() -> Iterator[Kitchen]:
    env = Kitchen(render_on_reset=False)
    yield env
    env.close()


@pytest.fixture(scope="module")
def kitchen_source(kitchen: Kitchen) -> Demo:
    return _expert_source(kitchen)


def _turned_stove_scene(env: Kitchen, source: Demo) -> Pose:
    """Reset ``env`` to the source scene with the stove moved and turned by STOVE_TURN."""
    poses = source.scene.object_poses
    stove = poses["stove"]
    turned = Pose(stove.position + [-0.02, 0.02, 0.0], Rotation.from_euler("z", STOVE_TURN))
    env.reset_to(env.make_scene({**poses, "stove": turned}))
    return turned


def _pot_on_burner_step(source: Demo) -> int:
    # Opens: the fist before the pot, the pot on the burner, the bread, the pot served.
    return _event_steps(source, FrameReason.GRIPPER_OPENS)[1]


def _moved_with_the_stove(source: Demo, turned: Pose, t: int) -> Pose:
    """The source's hand at step ``t``, moved as the stove was."""
    change = turned @ source.scene.object_poses["stove"].inv()
    return change @ Pose.from_pos_quat(source.eef_poses[t])


def test_a_turned_stove_gets_the_pot_turned_with_it(kitchen: Kitchen, kitchen_source: Demo) -> None:
    turned = _turned_stove_scene(kitchen, kitchen_source)
    demo = _heuristic_rollout(kitchen, kitchen_source)
    placed = _pot_on_burner_step(kitchen_source)
    assert abs(_yaw_change(demo, kitchen_source, placed, placed) - STOVE_TURN) < np.radians(3)
    hand = _moved_with_the_stove(kitchen_source, turned, placed).position
    assert np.linalg.norm(demo.eef_poses[placed, :2] - hand[:2]) < 0.01
    last = len(kitchen_source) - 1  # the switch pushed off: the button did not turn
    assert abs(_yaw_change(demo, kitchen_source, last, last)) < np.radians(3)


def test_mimicgen_sets_the_pot_on_a_turned_stove(kitchen: Kitchen, kitchen_source: Demo) -> None:
    turned = _turned_stove_scene(kitchen, kitchen_source)
    actions = _mimicgen_rollout(kitchen, kitchen_source)
    hand = _moved_with_the_stove(kitchen_source, turned, _pot_on_burner_step(kitchen_source))
    nearest = int(np.argmin(np.linalg.norm(actions[:, :3] - hand.position, axis=1)))
    assert np.linalg.norm(actions[nearest, :3] - hand.position) < 0.01
    turn = Rotation.from_quat(actions[nearest, 3:7]) * hand.rotation.inv()
    assert turn.magnitude() < np.radians(1)


@pytest.mark.slow
def test_generate_makes_kitchen_demos_that_replay(
    kitchen: Kitchen, kitchen_source: Demo, tmp_path: Path
) -> None:
    _assert_generated_demos_replay(kitchen, kitchen_source, tmp_path)
