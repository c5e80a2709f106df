"""The MimicGen baseline's plan, against MimicGen's ``DataGenerator.generate`` and waypoints.

A synthetic pick-place source (no simulator) for the plan's rules; one real rollout of a
staged plan on the pick-place block task.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoforge.annotate import SourceRef
from demoforge.annotate.expert_specs import OFFSETS, mimicgen_annotation
from demoforge.core.annotation import Annotation
from demoforge.core.demo import Demo, Observation, Scene
from demoforge.core.pose import Pose
from demoforge.data.sources import record_expert_demo
from demoforge.envs import make_env, task_spec
from demoforge.envs.rollout import execute_stages
from demoforge.retarget import RetargetError
from demoforge.retarget.mimicgen import (
    POSITION_SCALE,
    ROTATION_SCALE,
    MimicGenConfig,
    MimicGenPlan,
    plan_mimicgen,
)

N, CLOSE, LEAD = 60, 20, 0.005  # steps, the grasp's step, goals ahead of the hand [m]
STEPS = MimicGenConfig().interpolation_steps
QUIET = MimicGenConfig(action_noise=0.0)
BLOCK = Pose(np.array([0.10, 0.0, 0.02]), Rotation.identity())
GOAL = Pose(np.array([0.0, 0.15, 0.0]), Rotation.identity())


def _source() -> Demo:
    """The hand goes to the block, grasps it at CLOSE, carries it to the goal; goals lead it."""
    t = np.linspace(0.0, 1.0, N)
    positions = np.stack([0.1 - 0.1 * t, 0.15 * t, 0.2 - 0.1 * np.sin(np.pi * t)], axis=1)
    rotations = Rotation.from_euler("xz", np.stack([np.pi + 0 * t, 0.6 * t], axis=1))
    eef = np.hstack([positions, rotations.as_quat()])
    goals = eef.copy()
    goals[:, 0] += LEAD
    gripper = np.where(np.arange(N) >= CLOSE, 1.0, -1.0)[:, None]
    block = np.tile(BLOCK.as_pos_quat(), (N, 1))
    block[CLOSE:, :3] = eef[CLOSE:, :3] - [0.0, 0.0, 0.01]  # carried
    return Demo(
        task="pick-place",
        scene=Scene("pick-place", {"green_block": BLOCK, "goal_region": GOAL}),
        eef_poses=eef,
        gripper_widths=np.where(gripper[:, 0] > 0, 0.04, 0.08),
        actions=np.hstack([goals, gripper]),
        object_poses={"green_block": block, "goal_region": np.tile(GOAL.as_pos_quat(), (N, 1))},
        success=True,
    )


def _annotation(demo: Demo, offsets: list[object] | None = None) -> Annotation:
    annotation = mimicgen_annotation(demo, SourceRef("memory", 0))
    if offsets is None:
        return annotation
    options = {**annotation.provenance.options, OFFSETS: offsets}
    provenance = annotation.provenance.model_copy(update={"options": options})
    return annotation.model_copy(update={"provenance": provenance})


def _observation(demo: Demo, t: int = 0, **moved: Pose) -> Observation:
    obs = demo.observation(t)
    return Observation(t, obs.eef_pose, obs.gripper_width, {**obs.object_poses, **moved})


def _moved(pose: Pose, dx: float, dy: float, yaw: float) -> Pose:
    return Pose(pose.position + [dx, dy, 0.0], Rotation.from_euler("z", yaw) * pose.rotation)


def _changed(rows: np.ndarray, old: Pose, new: Pose) -> np.ndarray:
    """``rows`` (n, 7+) moved rigidly as ``old`` moved to ``new``."""
    change = new.as_matrix() @ np.linalg.inv(old.as_matrix())
    out = rows[:, :7].copy()
    out[:, :3] = rows[:, :3] @ change[:3, :3].T + change[:3, 3]
    turn = Rotation.from_matrix(change[:3, :3])
    out[:, 3:] = (turn * Rotation.from_quat(rows[:, 3:7])).as_quat()
    return out


def _same_poses(a: np.ndarray, b: np.ndarray, atol: float = 1e-9) -> bool:
    dots = np.abs(np.sum(a[:, 3:7] * b[:, 3:7], axis=1))
    return bool(np.allclose(a[:, :3], b[:, :3], atol=atol) and np.all(dots > 1 - atol))


def test_the_first_segment_starts_at_the_sources_hand_moved_with_its_object() -> None:
    demo = _source()
    block = _moved(BLOCK, 0.03, -0.02, 0.4)
    plan = MimicGenPlan(demo, _annotation(demo), np.random.default_rng(0), QUIET)
    rows = plan.stage(0, _observation(demo, green_block=block))
    end = plan.subtasks[0].end
    assert len(rows) == STEPS + 1 + end + 1  # the bridge, the hand's pose, the goals 0..end
    assert _same_poses(rows[STEPS : STEPS + 1], _changed(demo.eef_poses[:1], BLOCK, block))
    expected = _changed(demo.actions[: end + 1], BLOCK, block)
    assert _same_poses(rows[STEPS + 1 :], expected)


def test_each_subtask_follows_its_object_where_it_is_when_the_subtask_starts() -> None:
    demo = _source()
    plan = MimicGenPlan(demo, _annotation(demo), np.random.default_rng(0), QUIET)
    first = _observation(demo)
    plan.stage(0, first)
    goal = _moved(GOAL, -0.05, 0.02, -0.3)  # moved after the first observation
    rows = plan.stage(1, _observation(demo, 30, goal_region=goal))
    start = plan.subtasks[1].start
    assert _same_poses(rows[STEPS:], _changed(demo.actions[start:], GOAL, goal))
    still = MimicGenPlan(demo, _annotation(demo), np.random.default_rng(0), QUIET)
    still.stage(0, first)
    assert not _same_poses(still.stage(1, first)[STEPS:], rows[STEPS:])  # not from the first


def test_a_bridge_is_noise_free_and_carries_the_next_segments_gripper() -> None:
    demo = _source()
    annotation = _annotation(demo, [[-1, -1], None])  # the first ends the step before the close
    first = _observation(demo)
    noisy = plan_mimicgen(demo, annotation, first, np.random.default_rng(3))
    quiet = plan_mimicgen(demo, annotation, first, np.random.default_rng(3), QUIET)
    second = STEPS + 1 + CLOSE  # where the second bridge starts: after bridge, hand, 0..CLOSE-1
    for bridge in (slice(0, STEPS), slice(second, second + STEPS)):
        assert np.array_equal(noisy[bridge], quiet[bridge])
    assert np.all(noisy[second - 1 : second, 7] == -1.0)  # the first segment ends open
    assert np.all(noisy[second : second + STEPS + 1, 7] == 1.0)  # its bridge: the next one's


def test_the_noise_moves_and_turns_every_segment_pose_by_mimicgens_scales() -> None:
    demo = _source()
    annotation, first = _annotation(demo), _observation(demo)
    moves, turns = [], []
    for seed in range(12):
        noisy = MimicGenPlan(demo, annotation, np.random.default_rng(seed))
        quiet = MimicGenPlan(demo, annotation, np.random.default_rng(seed), QUIET)
        for i in range(noisy.stages):
            a, b = noisy.stage(i, first)[STEPS:], quiet.stage(i, first)[STEPS:]
            moves.append(a[:, :3] - b[:, :3])
            turn = Rotation.from_quat(a[:, 3:7]) * Rotation.from_quat(b[:, 3:7]).inv()
            turns.append(turn.as_rotvec())
    noise = MimicGenConfig().action_noise
    assert np.std(np.vstack(moves), axis=0) == pytest.approx(3 * [noise * POSITION_SCALE], rel=0.1)
    assert np.std(np.vstack(turns), axis=0) == pytest.approx(3 * [noise * ROTATION_SCALE], rel=0.1)


def test_stages_are_made_in_order_and_a_preview_leaves_the_plan_as_it_was() -> None:
    demo = _source()
    plan = MimicGenPlan(demo, _annotation(demo), np.random.default_rng(5))
    first = _observation(demo)
    with pytest.raises(ValueError, match="expected stage 0, got 1"):
        plan.stage(1, first)
    preview = plan.preview(first)
    staged = np.vstack([plan.stage(i, first) for i in range(plan.stages)])
    assert np.array_equal(preview, staged)


def test_a_subtask_object_the_scene_lacks_is_a_retarget_error() -> None:
    demo = _source()
    plan = MimicGenPlan(demo, _annotation(demo), np.random.default_rng(0))
    obs = demo.observation(0)
    lacking = Observation(0, obs.eef_pose, obs.gripper_width, {"goal_region": GOAL})
    with pytest.raises(RetargetError, match="'green_block' is not in the new scene"):
        plan.stage(0, lacking)


def test_kitchen_subtasks_follow_mimicgens_objects() -> None:
    # mimicgen/exps/templates/robosuite/kitchen.json, each subtask's object_ref
    spec = task_spec("kitchen").hand_spec
    assert spec is not None
    objects = tuple(mark.object for mark in spec.subtask_ends)
    assert objects == ("button", "pot", "stove", "bread", "pot", "serving_region", "button")


def test_a_staged_plan_runs_a_subtask_at_a_time_in_a_task_env() -> None:
    env = make_env("pick-place")
    try:
        source = record_expert_demo(env, 0, images=False)
        first = env.reset(7)
        plan = MimicGenPlan(source, _annotation(source), np.random.default_rng(0), QUIET)
        made: list[np.ndarray] = []

        class Recording:
            stages = plan.stages

            def stage(self, index: int, obs: Observation) -> np.ndarray:
                made.append(plan.stage(index, obs))
                return made[-1]

            def preview(self, first: Observation) -> np.ndarray:
                return plan.preview(first)

        # a pick-place goal may float: solved while the block is held there, as generation ends it
        demo = execute_stages(env, env.scene, Recording(), first=first, until_success=True)
    finally:
        env.close()
    assert demo.success
    assert len(made) == plan.stages  # the second stage made from the grasped block's scene
    assert np.array_equal(demo.actions, np.vstack(made)[: len(demo)])


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("interpolation_steps", -1, "interpolation_steps must be >= 0"),
        ("action_noise", -0.1, "action_noise must be >= 0"),
        ("noise_units", (0.05, -0.5), "noise_units must be two values >= 0"),
    ],
)
def test_the_config_names_a_bad_field(field: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        MimicGenConfig(**{field: value})  # type: ignore[arg-type]
