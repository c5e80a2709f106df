"""Drawing after the fact: the pixels of drawing live, the physics of panda-gym's own Panda."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from demoforge.core.camera import CameraView
from demoforge.data.hdf5_layout import iter_demos
from demoforge.envs import make_env
from demoforge.envs.base import Redrawable
from demoforge.envs.blocks import world
from demoforge.envs.rollout import draw, execute_actions


def _states(demo: object) -> np.ndarray:
    return np.concatenate(
        [demo.eef_poses, *demo.object_poses.values()],  # type: ignore[attr-defined]
        axis=1,
    )


def test_the_world_as_drawn_moves_exactly_as_panda_gyms(
    source_file: Callable[[str, int], Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    source = next(iter(iter_demos(source_file("stack", 0))))
    env = make_env("stack", render_on_reset=False)
    ours = execute_actions(env, source.scene, source.actions)
    env.close()

    from panda_gym.envs.robots.panda import Panda

    monkeypatch.setattr(world, "_simply_drawn_panda", lambda: Panda)
    monkeypatch.setattr(world.BlockWorld, "_draw_fewer_triangles", lambda self: None)
    env = make_env("stack", render_on_reset=False)
    theirs = execute_actions(env, source.scene, source.actions)
    env.close()
    assert np.array_equal(_states(ours), _states(theirs))
    assert np.array_equal(ours.gripper_widths, theirs.gripper_widths)


def test_frames_drawn_after_the_episode_equal_frames_drawn_live(
    source_file: Callable[[str, int], Path],
) -> None:
    source = next(iter(iter_demos(source_file("stack-walking", 0))))  # blocks move on their own
    actions = source.actions[::3]  # a short episode
    live_env = make_env("stack-walking", render_every_step=True)
    live = execute_actions(live_env, source.scene, actions, images=True)
    later_env = make_env("stack-walking")
    assert isinstance(later_env, Redrawable)
    later = execute_actions(later_env, source.scene, actions, images=True)
    assert np.array_equal(live.images["overview"], later.images["overview"])
    assert np.array_equal(_states(live), _states(later))
    assert len({frame.tobytes() for frame in later.images["overview"]}) > 1
    # the world is left as the episode left it: the next step goes on from there
    assert np.array_equal(
        live_env.step(actions[-1]).eef_pose.as_pos_quat(),
        later_env.step(actions[-1]).eef_pose.as_pos_quat(),
    )


def _frames(env: Redrawable, snapshots: list[object]) -> np.ndarray:
    side = CameraView("side", (0.6, 0.5, 0.5), (-0.1, 0.0, 0.0), 60, 128, 128)
    return np.stack([*draw(env, snapshots, "overview"), *draw(env, snapshots, side)])


def test_frames_drawn_over_the_tables_picture_equal_frames_with_the_table_drawn_in(
    source_file: Callable[[str, int], Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    source = next(iter(iter_demos(source_file("stack-walking", 0))))  # blocks move on their own
    env = make_env("stack-walking", render_on_reset=False)
    assert isinstance(env, Redrawable)
    env.reset_to(source.scene)
    snapshots = []
    for action in source.actions[::2]:  # the blocks walk, are carried, pass the goal ghosts
        snapshots.append(env.pose_snapshot())
        env.step(action)
    over = _frames(env, snapshots)
    monkeypatch.setattr(world, "eye_height", lambda view: -1.0)  # as from below: table drawn in
    drawn_in = _frames(env, snapshots)
    env.close()
    assert len({frame.tobytes() for frame in over}) > len(snapshots)  # two cameras, a moving scene
    # Only where a block's or ghost's bottom face lies on the table's top (z = 0) can they
    # differ: the Tiny renderer breaks that depth tie pixel by pixel, drawn over the table's
    # picture the block always wins. Here 7 pixels of 2 frames in 184 (3 million pixels).
    differ = (over != drawn_in).any(axis=-1)
    assert differ.sum() <= 10 and differ.any(axis=(1, 2)).sum() <= 2


def test_the_eye_height_of_a_view_matrix() -> None:
    import pybullet as p

    assert world.eye_height(p.computeViewMatrix((0.3, -0.2, 0.7), (0, 0, 0), (0, 0, 1))) == (
        pytest.approx(0.7)
    )
    below = p.computeViewMatrixFromYawPitchRoll((0, 0, 0), 0.9, 90.0, 50.0, 0.0, 2)
    assert world.eye_height(below) == pytest.approx(-0.9 * np.sin(np.radians(50.0)))


def test_a_failed_episode_is_drawn_only_when_asked(
    source_file: Callable[[str, int], Path],
) -> None:
    source = next(iter(iter_demos(source_file("stack", 0))))
    env = make_env("stack", render_on_reset=False)
    kept = execute_actions(env, source.scene, source.actions[:5], images=True)
    skipped = execute_actions(
        env, source.scene, source.actions[:5], images=True, images_of_failures=False
    )
    assert not kept.success and kept.images["overview"].shape == (5, 128, 128, 3)
    assert skipped.images == {}


def test_a_camera_view_draws_another_viewpoint_at_its_own_size() -> None:
    env = make_env("stack")
    env.reset(0)
    assert isinstance(env, Redrawable)
    side = env.render_view(CameraView("side", (0.0, -1.0, 0.4), (-0.05, 0.0, 0.0), 50, 96, 64))
    assert side.shape == (64, 96, 3) and side.dtype == np.uint8
    assert side.std() > 10  # a scene, not a blank frame
    assert not np.array_equal(side[:64, :64], env.render()[:64, :64])


@pytest.mark.parametrize(
    ("pose", "message"),
    [
        ("1,2,3", "6 numbers"),
        ("0,0,1,0,0,1", "same point"),
        ("0,0,1,0,0,0", "straight up or down"),
        ("nan,0,1,0,0,0", "finite"),
    ],
)
def test_a_bad_camera_pose_is_refused(pose: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        CameraView.parse("side", pose, fov=60, width=64, height=64)


def test_robosuite_frames_drawn_later_equal_frames_drawn_live() -> None:
    pytest.importorskip("robosuite")
    from demoforge.data.sources import record_expert_demo

    # one env: two robosuite envs in one process share MuJoCo's EGL context badly
    env = make_env("coffee", render_on_reset=False)
    source = record_expert_demo(env, seed=0, images=False)
    actions = source.actions[:40:2]
    env.render_every_step = True  # type: ignore[attr-defined]
    live = execute_actions(env, source.scene, actions, images=True)
    env.render_every_step = False  # type: ignore[attr-defined]
    later = execute_actions(env, source.scene, actions, images=True)
    assert np.array_equal(live.images["overview"], later.images["overview"])
    assert isinstance(env, Redrawable)
    # a task may colour a geom by its state (kitchen's burner): a snapshot keeps the colours
    before, snapshot = env.render(), env.pose_snapshot()
    env.sim.model.geom_rgba[:] = 1.0  # type: ignore[attr-defined]
    env.show_snapshot(snapshot)
    assert np.array_equal(env.render(), before)
    side = env.render_view(CameraView("side", (0.0, -1.2, 1.4), (0.0, 0.0, 0.8), 45, 80, 60))
    assert side.shape == (60, 80, 3) and side.std() > 10
