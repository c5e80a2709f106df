"""Every block task through one env checker, plus what makes each task itself."""

from __future__ import annotations

import numpy as np
import pytest

from demoforge.core import Pose, Scene
from demoforge.data.sources import record_expert_demo, replay_demo
from demoforge.envs import TASKS, TaskEnv, make_env, task_spec
from demoforge.envs.blocks.tasks import GOAL_TOLERANCE, MIN_BLOCK_SEPARATION, MIN_GOAL_CLEARANCE
from demoforge.errors import SceneError, UnknownTaskError

BLOCK_TASKS = ["pick-place", "stack", "stack-flipped", "stack-walking"]


@pytest.fixture(scope="module", params=BLOCK_TASKS)
def env(request: pytest.FixtureRequest) -> TaskEnv:
    env = make_env(request.param)
    yield env
    env.close()


def test_registry_lists_every_block_task() -> None:
    assert set(BLOCK_TASKS) <= set(TASKS)
    with pytest.raises(UnknownTaskError, match="unknown task 'stak'.*Did you mean 'stack'"):
        task_spec("stak")


def test_env_checker(env: TaskEnv) -> None:
    spec = env.spec
    obs = env.reset(3)
    assert isinstance(env, TaskEnv)
    assert set(obs.object_poses) == set(spec.object_names)
    assert obs.images["overview"].dtype == np.uint8 and obs.images["overview"].shape[2] == 3
    assert spec.workspace.contains(obs.eef_pose.position)
    rng = np.random.default_rng(0)
    for _ in range(10):
        goal = np.concatenate(
            [
                spec.workspace.clip(obs.eef_pose.position + rng.normal(0, 0.05, 3)),
                obs.eef_pose.as_quat(),
                [rng.uniform(-1, 1)],
            ]
        )
        obs = env.step(goal)
        assert np.all(np.isfinite(obs.eef_pose.position))
    assert obs.step == 10
    with pytest.raises(ValueError, match="8 finite values"):
        env.step(np.full(8, np.nan))


def test_resets_are_reproducible_and_never_solved(env: TaskEnv) -> None:
    for seed in range(20):
        obs = env.reset(seed)
        assert not env.is_success(), f"seed {seed} starts solved"
        blocks = [n for n in env.spec.object_names if n.endswith("_block")]
        goal = obs.object_poses["goal_region"].position[:2]
        for i, a in enumerate(blocks):
            xy = obs.object_poses[a].position[:2]
            assert np.linalg.norm(xy - goal) >= MIN_GOAL_CLEARANCE - 1e-9
            for b in blocks[i + 1 :]:
                assert (
                    np.linalg.norm(xy - obs.object_poses[b].position[:2])
                    >= MIN_BLOCK_SEPARATION - 1e-9
                )
    first = env.reset(5).object_poses
    again = env.reset_to(Scene.from_json(env.scene.to_json())).object_poses
    for name in first:
        assert first[name].isclose(again[name], atol_m=1e-9, atol_rad=1e-6)


def test_expert_demo_succeeds_and_replays_exactly(env: TaskEnv) -> None:
    demo = record_expert_demo(env, 1)
    assert demo.success
    assert len(demo) <= env.spec.step_budget
    assert demo.images["overview"].shape[0] == len(demo)
    replayed = replay_demo(env, demo)
    assert replayed.success
    np.testing.assert_array_equal(replayed.eef_poses[:, :3], demo.eef_poses[:, :3])


def test_scene_for_another_task_is_refused(env: TaskEnv) -> None:
    other = "stack" if env.spec.name == "pick-place" else "pick-place"
    scene = Scene(other, {n: Pose.identity() for n in task_spec(other).object_names})
    with pytest.raises(SceneError, match=f"scene is for task '{other}'"):
        env.reset_to(scene)


def _goal_colour_pixels(image: np.ndarray, channel: int) -> int:
    """Pixels where one colour channel clearly dominates (block or its ghost)."""
    others = [c for c in range(3) if c != channel]
    img = image.astype(int)
    return int(
        np.sum(
            (img[..., channel] > img[..., others[0]] + 40)
            & (img[..., channel] > img[..., others[1]] + 40)
        )
    )


def test_goal_region_shows_in_the_overview_image() -> None:
    env = make_env("pick-place")
    try:
        obs = env.reset(0)
        blue = _goal_colour_pixels(obs.images["overview"], 2)
        assert blue > 5, "the blue goal ghost must be visible"
    finally:
        env.close()


def test_pick_place_success_threshold_is_tight() -> None:
    env = make_env("pick-place")
    try:
        env.reset(0)
        goal = env.scene.object_poses["goal_region"]
        scene = Scene(
            "pick-place",
            {
                "goal_region": Pose.from_position([0.0, 0.0, 0.02]),
                "green_block": Pose.from_position([0.0, GOAL_TOLERANCE * 1.5, 0.02]),
            },
        )
        env.reset_to(scene)
        assert not env.is_success()
        near = Scene(
            "pick-place",
            {
                "goal_region": Pose.from_position([0.0, 0.0, 0.02]),
                "green_block": Pose.from_position([0.0, GOAL_TOLERANCE * 0.5, 0.02]),
            },
        )
        env.reset_to(near)
        assert env.is_success()
        assert goal.position.shape == (3,)
    finally:
        env.close()


def test_stack_with_both_blocks_on_the_table_is_not_success() -> None:
    """panda-gym's own Stack test would pass here (both within 10 cm); ours must not."""
    env = make_env("stack")
    try:
        scene = Scene(
            "stack",
            {
                "goal_region": Pose.from_position([0.0, 0.0, 0.02]),
                "blue_block": Pose.from_position([0.0, 0.0, 0.02]),
                "green_block": Pose.from_position([0.05, 0.0, 0.02]),
            },
            params={"flipped": False},
        )
        env.reset_to(scene)
        for _ in range(5):
            env.step(np.concatenate([env.reset_to(scene).eef_pose.as_pos_quat(), [-1.0]]))
        report = env.success_report()
        assert report["blue_block_at_goal"] and not report["green_block_at_goal"]
        assert not env.is_success()
        stacked = Scene(
            "stack",
            {
                "goal_region": Pose.from_position([0.0, 0.0, 0.02]),
                "blue_block": Pose.from_position([0.0, 0.0, 0.02]),
                "green_block": Pose.from_position([0.0, 0.0, 0.0601]),
            },
            params={"flipped": False},
        )
        home = env.reset_to(stacked).eef_pose.as_pos_quat()
        for _ in range(10):
            env.step(np.concatenate([home, [-1.0]]))
        assert env.is_success()
    finally:
        env.close()


def test_flip_is_visual_only() -> None:
    env = make_env("stack-flipped")
    try:
        flips = [bool(env.reset(seed) and env.scene.params["flipped"]) for seed in range(40)]
        assert 10 < sum(flips) < 30
        flipped_seed = flips.index(True)
        obs = env.reset(flipped_seed)
        scene = env.scene
        unflipped = Scene(scene.task, scene.object_poses, params={"flipped": False}, seed=None)
        obs_plain = env.reset_to(unflipped)
        for name in obs.object_poses:  # the low-dim state is identical ...
            assert obs.object_poses[name].isclose(
                obs_plain.object_poses[name], atol_m=1e-9, atol_rad=1e-6
            )
        # ... only the picture differs.
        assert not np.array_equal(obs.images["overview"], obs_plain.images["overview"])
    finally:
        env.close()


def test_walking_blocks_move_until_picked_up() -> None:
    env = make_env("stack-walking")
    try:
        obs = env.reset(0)
        home = np.concatenate([obs.eef_pose.as_pos_quat(), [-1.0]])
        steps = []
        for _ in range(50):
            before = {n: obs.object_poses[n].position for n in ("blue_block", "green_block")}
            obs = env.step(home)
            for name, p0 in before.items():
                steps.append(np.linalg.norm(obs.object_poses[name].position[:2] - p0[:2]))
        # 20 physics steps of 0.4 mm in random directions per control step: at most 8 mm,
        # sqrt(20) x 0.4 mm = 1.8 mm RMS.
        assert 0.0 < min(steps) and max(steps) <= 20 * 0.0004 + 1e-9
        assert np.sqrt(np.mean(np.square(steps))) == pytest.approx(np.sqrt(20) * 0.0004, rel=0.3)
        # Once the expert has picked and placed both blocks they walk no more.
        demo = record_expert_demo(env, 2)
        assert demo.success
        placed = {
            n: env.observe(render=False).object_poses[n].position
            for n in ("blue_block", "green_block")
        }
        for _ in range(20):
            obs = env.step(np.concatenate([demo.actions[-1]]))
        for name, p0 in placed.items():
            assert np.linalg.norm(obs.object_poses[name].position - p0) < 1e-4
    finally:
        env.close()


def test_an_env_draws_the_cameras_it_is_asked_for() -> None:
    env = make_env("stack", cameras=("workspace", "overview"), image_size=(48, 40))
    try:
        obs = env.reset(3)
        assert sorted(obs.images) == ["overview", "workspace"]
        assert obs.images["workspace"].shape == (40, 48, 3)
        assert not np.array_equal(obs.images["workspace"], obs.images["overview"])
        np.testing.assert_array_equal(env.render("workspace"), obs.images["workspace"])
        with pytest.raises(ValueError, match="block tasks have overview, workspace"):
            env.render("wrist")
    finally:
        env.close()
    with pytest.raises(ValueError, match="unknown cameras \\['wrist'\\]"):
        make_env("stack", cameras=("wrist",))
    assert task_spec("stack-flipped").cameras == ("overview", "workspace")
