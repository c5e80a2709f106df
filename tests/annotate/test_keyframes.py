"""Key-frame detection: gripper events, pauses, jitter, merging, anchors."""

from __future__ import annotations

import numpy as np
import pytest

from demoforge.annotate.keyframes import (
    FrameReason,
    KeyFrame,
    ee_speeds,
    gripper_events,
    jitter_frames,
    last_grasp,
    merge_key_frames,
    moved_object_at_hand,
    nearest_anchor,
    pause_frames,
)
from demoforge.core.demo import Demo

from .factories import QUAT, drawer_pull_demo


def test_gripper_events_are_the_first_steps_of_a_new_command():
    commands = [-1, -1, 1, 1, 1, -1, -1, 0.5]
    events = gripper_events(commands)
    assert [(e.timestep, e.reason) for e in events] == [
        (2, FrameReason.GRIPPER_CLOSES),
        (5, FrameReason.GRIPPER_OPENS),
        (7, FrameReason.GRIPPER_CLOSES),
    ]
    assert gripper_events([-1.0] * 5) == []


def test_speeds_from_positions():
    positions = np.array([[0, 0, 0], [0.004, 0, 0], [0.004, 0.003, 0]], dtype=float)
    np.testing.assert_allclose(ee_speeds(positions, 0.04), [0.1, 0.075, 0.075])
    assert ee_speeds(positions[:1], 0.04).tolist() == [0.0]


def test_pauses_take_the_slowest_step_of_each_long_enough_run():
    speed = np.array([0.3, 0.04, 0.01, 0.03, 0.3, 0.02, 0.3, 0.04, 0.0, 0.01])
    frames = pause_frames(speed, threshold=0.05, min_steps=2)
    assert [f.timestep for f in frames] == [2, 8]  # the one-step dip at 5 is no pause
    assert all(f.reason is FrameReason.PAUSE for f in frames)
    assert [f.timestep for f in pause_frames(speed, 0.05, 1)] == [2, 5, 8]
    assert pause_frames(speed, 0.05, 4) == []


def test_merge_keeps_endpoints_then_events_then_pauses():
    frames = [
        KeyFrame(1, FrameReason.PAUSE),  # too close to the start
        KeyFrame(10, FrameReason.PAUSE),
        KeyFrame(11, FrameReason.GRIPPER_CLOSES),  # wins over the pause at 10
        KeyFrame(20, FrameReason.PAUSE),
        KeyFrame(25, FrameReason.PAUSE),
        KeyFrame(29, FrameReason.GRIPPER_OPENS),  # too close to the end
    ]
    merged = merge_key_frames(frames, n_steps=31, merge_within=3)
    assert [(f.timestep, f.reason.value) for f in merged] == [
        (0, "start"),
        (11, "gripper closes"),
        (20, "pause"),
        (25, "pause"),
        (30, "end"),
    ]
    assert [f.timestep for f in merge_key_frames(frames, 31, merge_within=6)] == [0, 11, 20, 30]


def test_merge_of_tiny_demos():
    assert [f.timestep for f in merge_key_frames([], 1, 3)] == [0]
    assert [f.timestep for f in merge_key_frames([KeyFrame(1, FrameReason.PAUSE)], 2, 3)] == [0, 1]


@pytest.mark.parametrize("jitter", [0, 1, 4])
def test_jitter_stays_bounded_and_inside(jitter):
    frames = [KeyFrame(t, FrameReason.PAUSE) for t in (1, 5, 9, 18)]
    moved = jitter_frames(frames, n_steps=20, jitter=jitter, rng=np.random.default_rng(3))
    for before, after in zip(frames, moved, strict=True):
        assert abs(after.timestep - before.timestep) <= jitter
        assert 1 <= after.timestep <= 18
        assert after.shift == after.timestep - before.timestep
    if jitter == 0:
        assert moved == frames


def test_a_pulled_handle_is_a_moved_object_alone_at_the_hand():
    demo = drawer_pull_demo()
    assert moved_object_at_hand(demo, 4, 0.01) is None  # not moved yet
    assert moved_object_at_hand(demo, 9, 0.01) == "drawer_handle"
    assert last_grasp(demo.actions[:, 7], 9) == 4
    assert last_grasp(demo.actions[:, 7], 3) is None
    assert nearest_anchor(demo, 9, 0.01) == "mug"  # by the hand
    assert nearest_anchor(demo, 9, 0.01, demo.eef_poses[4, :3]) == "cabinet"  # by the grasp


def test_a_block_set_down_on_another_is_not_alone():
    demo = drawer_pull_demo()
    poses = dict(demo.object_poses)
    poses["mug"] = np.tile([0.0, 0.0, 0.87, *QUAT], (14, 1))  # 5 cm under the released handle
    beside = Demo(demo.task, demo.scene, demo.eef_poses, demo.gripper_widths, demo.actions, poses)
    assert moved_object_at_hand(beside, 9, 0.01) is None
