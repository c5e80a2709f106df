"""Planning a generated trajectory: pure warp properties, then an end-to-end smoke test."""

from __future__ import annotations

from datetime import UTC, datetime

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoforge.annotate import HeuristicAnnotator, SourceRef
from demoforge.annotate.expert_specs import oneactplay_annotation
from demoforge.core.annotation import Annotation, AnnotationError
from demoforge.core.demo import Demo, Scene
from demoforge.core.pose import Pose
from demoforge.data.sources import record_expert_demo
from demoforge.envs import make_env
from demoforge.envs.rollout import execute_actions
from demoforge.geometry.segment_warp import WarpKind
from demoforge.retarget import GeometricRetargeter, RetargetError, validate_key_poses
from demoforge.retarget.plan import PlannedTrajectory, plan_actions

KEYS = (0, 12, 25, 39)


def clock() -> datetime:
    return datetime(2025, 1, 1, tzinfo=UTC)


def synthetic() -> tuple[Demo, Annotation]:
    """A wavy EE path whose goals lead the EE by 5 mm, keyed at ``KEYS``."""
    n = 40
    t = np.linspace(0.0, 1.0, n)
    positions = np.stack([0.1 * t, 0.05 * np.sin(3 * t), 0.2 - 0.15 * t**2], axis=1)
    quats = Rotation.from_euler("xyz", np.stack([np.pi + 0 * t, 0.1 * t, 0.4 * t], 1)).as_quat()
    eef = np.concatenate([positions, quats], axis=1)
    goals = eef.copy()
    goals[:, 0] += 0.005
    gripper = np.where(np.arange(n) >= 25, 1.0, -1.0)[:, None]
    scene = Scene("stack", {"cube": Pose.from_position([0.1, 0.0, 0.02])})
    cube = np.tile([0.1, 0.0, 0.02, 0, 0, 0, 1.0], (n, 1))
    demo = Demo(
        "stack", scene, eef, np.zeros(n), np.concatenate([goals, gripper], 1), {"cube": cube}
    )
    keys = [
        {
            "timestep": k,
            "pose": eef[k].tolist(),
            "gripper": float(gripper[k, 0]),
            "rule": {"kind": "start_pose" if k == 0 else "fixed_world"},
        }
        for k in KEYS
    ]
    prov = {"annotator": "test", "source_file": "-", "source_demo": 0, "created_at": "2025-01-01"}
    annotation = Annotation.build(task="stack", num_steps=n, key_poses=keys, provenance=prov)
    return demo, annotation


def test_unchanged_key_poses_reproduce_the_demo():
    demo, annotation = synthetic()
    plan = plan_actions(demo, annotation, demo.eef_poses[list(KEYS)])
    assert isinstance(plan, PlannedTrajectory) and plan.actions.shape == (40, 8)
    np.testing.assert_allclose(plan.actions[:, :3], demo.actions[:, :3], atol=1e-9)
    dots = np.abs(np.sum(plan.actions[:, 3:7] * demo.actions[:, 3:7], axis=1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-9)
    assert plan.warp_kinds == (WarpKind.RIGID,) * 3
    assert not plan.actions.flags.writeable


def test_a_shifted_scene_shifts_every_goal_and_keeps_the_gripper():
    demo, annotation = synthetic()
    shift = np.array([0.03, -0.02, 0.01])
    new = demo.eef_poses[list(KEYS)].copy()
    new[:, :3] += shift
    plan = plan_actions(demo, annotation, new)
    np.testing.assert_allclose(plan.actions[:, :3], demo.actions[:, :3] + shift, atol=1e-9)
    np.testing.assert_array_equal(plan.actions[:, 7], demo.actions[:, 7])


def test_key_goals_keep_the_goal_offset_in_the_key_frame():
    demo, annotation = synthetic()
    turn = Rotation.from_euler("z", 0.7)
    new = demo.eef_poses[list(KEYS)].copy()
    new[2, :3] += [0.02, 0.04, 0.0]
    new[2, 3:] = (turn * Rotation.from_quat(new[2, 3:])).as_quat()
    plan = plan_actions(demo, annotation, new)
    k = KEYS[2]
    old_rel = (
        np.linalg.inv(Pose.from_pos_quat(demo.eef_poses[k]).as_matrix())
        @ Pose.from_pos_quat(demo.actions[k, :7]).as_matrix()
    )
    new_rel = (
        np.linalg.inv(Pose.from_pos_quat(new[2]).as_matrix())
        @ Pose.from_pos_quat(plan.actions[k, :7]).as_matrix()
    )
    np.testing.assert_allclose(new_rel, old_rel, atol=1e-9)
    np.testing.assert_allclose(plan.key_goals[2], plan.actions[k, :7], atol=1e-9)
    assert plan.timesteps.tolist() == list(KEYS)
    assert WarpKind.SCALED in plan.warp_kinds


def test_bad_inputs_raise_typed_errors():
    demo, annotation = synthetic()
    with pytest.raises(RetargetError, match=r"shape \(4, 7\).*got \(3, 7\)"):
        plan_actions(demo, annotation, demo.eef_poses[:3])
    bad = demo.eef_poses[list(KEYS)].copy()
    bad[1, 0] = np.inf
    with pytest.raises(RetargetError, match="new key pose 1 is not finite"):
        plan_actions(demo, annotation, bad)
    short = Demo(
        "stack",
        demo.scene,
        demo.eef_poses[:30],
        demo.gripper_widths[:30],
        demo.actions[:30],
        {"cube": demo.object_poses["cube"][:30]},
    )
    with pytest.raises(AnnotationError, match="outside the demo"):
        plan_actions(short, annotation, demo.eef_poses[list(KEYS)])


# -- end to end ---------------------------------------------------------------------------


def generate(task: str, seeds: range) -> tuple[int, list[tuple[str, ...]]]:
    """Record seed 0, annotate, then retarget + plan + execute in each new scene."""
    env = make_env(task)
    try:
        demo = record_expert_demo(env, 0)
        annotation = HeuristicAnnotator(now=clock).annotate(
            demo, SourceRef(f"{task}.hdf5"), np.random.default_rng(0)
        )
        successes, kinds = 0, []
        for seed in seeds:
            first = env.reset(seed)
            result = GeometricRetargeter().retarget(annotation, demo, first)
            validate_key_poses(result.key_poses, annotation, env.spec.workspace)
            plan = plan_actions(demo, annotation, result.key_poses)
            rollout = execute_actions(env, env.scene, plan.actions, until_success=True)
            successes += bool(rollout.success)
            kinds.append(tuple(k.value for k in plan.warp_kinds))
    finally:
        env.close()
    return successes, kinds


@pytest.mark.parametrize(("task", "minimum"), [("stack", 3), ("pick-place", 4)])
def test_end_to_end_generation(task, minimum):
    seeds = range(100, 105)
    successes, kinds = generate(task, seeds)
    print(f"{task}: {successes}/{len(seeds)} generated demos succeeded")
    assert successes >= minimum
    assert all(len(k) == len(kinds[0]) for k in kinds)


def test_a_generated_rollout_ends_when_the_task_is_solved():
    """The table-goal source warped to a goal in the air: the carried block passes through
    the goal, then the source's release drops it. Generation ends the episode at the solved
    step, as an evaluation episode does, so the scene is not lost to the fall."""
    env = make_env("pick-place")
    try:
        demo = record_expert_demo(env, 0)
        annotation = HeuristicAnnotator(now=clock).annotate(
            demo, SourceRef("pick-place.hdf5"), np.random.default_rng(0)
        )
        first = env.reset(101)
        assert first.object_poses["goal_region"].position[2] > 0.1  # a goal in the air
        key_poses = GeometricRetargeter().retarget(annotation, demo, first).key_poses
        actions = plan_actions(demo, annotation, key_poses).actions
        whole = execute_actions(env, env.scene, actions)
        solved = execute_actions(env, env.scene, actions, until_success=True)
        one_step_short = execute_actions(env, env.scene, solved.actions[:-1])
    finally:
        env.close()
    assert not whole.success  # released in the air, the block fell
    assert solved.success
    assert len(solved.actions) < len(whole.actions)
    np.testing.assert_array_equal(solved.actions, whole.actions[: len(solved.actions)])
    assert not one_step_short.success  # it ends at the first solved step, not later
    assert solved.gripper_widths[-1] > 0.03  # still holding the block at the goal


def test_one_act_play_anchors_the_pick_place_release_to_the_goal():
    """A hand labeller marks the grasp and the release. Without a release anchor the warp
    reaches an air goal only at the demo's last step, after the block was let go (these
    three scenes all failed so)."""
    env = make_env("pick-place")
    try:
        demo = record_expert_demo(env, 0)  # goal on the table
        annotation = oneactplay_annotation(demo, SourceRef("pick-place.hdf5"))
        release = next(k for k in annotation.key_poses if k.timestep > 0 and k.gripper < 0)
        assert release.rule.object == "goal_region" and release.timestep < len(demo) - 1
        for seed in (101, 102, 104):
            first = env.reset(seed)
            assert first.object_poses["goal_region"].position[2] > 0.1  # a goal in the air
            key_poses = GeometricRetargeter().retarget(annotation, demo, first).key_poses
            actions = plan_actions(demo, annotation, key_poses).actions
            assert execute_actions(env, env.scene, actions, until_success=True).success, seed
        held = record_expert_demo(env, 1)  # goal in the air: the expert never lets go
        anchored = oneactplay_annotation(held, SourceRef("pick-place-1.hdf5")).key_poses
        assert [k.rule.object for k in anchored] == [None, "green_block", "goal_region"]
        assert anchored[-1].timestep == len(held) - 1
    finally:
        env.close()
