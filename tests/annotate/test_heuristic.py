"""The heuristic annotator on a real recorded stack demo."""

from __future__ import annotations

from datetime import UTC, datetime

import numpy as np
import pytest

from demoforge.annotate import HeuristicAnnotator, HeuristicConfig, SourceRef, heuristic_variants
from demoforge.annotate.heuristic import HELD_ANCHORS
from demoforge.core.annotation import AdaptationKind, validate_against
from demoforge.data.sources import record_expert_demo
from demoforge.envs import make_env

from .factories import drawer_pull_demo

SOURCE = SourceRef("stack_seed0.hdf5", 0)


def fixed_clock() -> datetime:
    return datetime(2025, 1, 1, tzinfo=UTC)


@pytest.fixture(scope="module")
def stack_demo():
    env = make_env("stack")
    try:
        demo = record_expert_demo(env, 0)
    finally:
        env.close()
    assert demo.success
    return demo


def annotate(demo, config=None, seed=0):
    annotator = HeuristicAnnotator(config, now=fixed_clock)
    return annotator.annotate(demo, SOURCE, np.random.default_rng(seed))


def command_changes(demo) -> list[int]:
    closed = demo.actions[:, 7] > 0
    return [int(t) for t in np.flatnonzero(closed[1:] != closed[:-1]) + 1]


def test_finds_the_four_grasp_and_release_events(stack_demo):
    events = command_changes(stack_demo)
    assert len(events) == 4
    annotation = annotate(stack_demo, HeuristicConfig(include_pauses=False))
    assert annotation.timesteps == (0, *events, len(stack_demo) - 1)
    grippers = [k.gripper for k in annotation.key_poses[1:5]]
    assert grippers == [1.0, -1.0, 1.0, -1.0]  # close, open, close, open
    validate_against(annotation, stack_demo)


def test_first_grasp_follows_the_bottom_block_and_releases_the_goal(stack_demo):
    annotation = annotate(stack_demo)
    validate_against(annotation, stack_demo)
    first_grasp = command_changes(stack_demo)[0]
    grasp = next(k for k in annotation.key_poses if k.timestep == first_grasp)
    assert grasp.rule.kind is AdaptationKind.FOLLOW_OBJECT
    assert grasp.rule.object == "blue_block" and grasp.objects == ("blue_block",)
    release = next(k for k in annotation.key_poses if k.timestep == command_changes(stack_demo)[1])
    assert release.rule.object == "goal_region"  # the carried blue block is no anchor
    assert "gripper closes near blue_block; follows blue_block" in annotation.description


def test_key_poses_are_recorded_poses_and_start_is_the_start_pose(stack_demo):
    annotation = annotate(stack_demo)
    for key in annotation.key_poses:
        np.testing.assert_array_equal(key.pose, stack_demo.eef_poses[key.timestep])
        assert key.gripper == stack_demo.actions[key.timestep, 7]
    assert annotation.key_poses[0].rule.kind is AdaptationKind.START_POSE
    assert annotation.provenance.annotator == "heuristic"
    assert annotation.provenance.options["pause_speed"] == 0.05
    assert annotation.provenance.source_file == SOURCE.file
    assert len(annotation.timesteps) > 6  # pauses add key poses above the blocks


def test_same_config_and_seed_give_the_same_annotation(stack_demo):
    config = HeuristicConfig(jitter=2)
    assert annotate(stack_demo, config, seed=4) == annotate(stack_demo, config, seed=4)


def test_variants_and_seeds_give_different_annotations(stack_demo):
    configs = heuristic_variants(np.random.default_rng(0), 6)
    assert len(set(configs)) == 6
    annotations = [annotate(stack_demo, c) for c in configs]
    assert len({a.timesteps for a in annotations}) >= 4
    jittery = HeuristicConfig(jitter=3)
    by_seed = {annotate(stack_demo, jittery, seed=s).timesteps for s in range(4)}
    assert len(by_seed) >= 3
    for annotation in annotations:
        validate_against(annotation, stack_demo)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("pause_speed", 0.0, "pause_speed must be positive, got 0.0"),
        ("pause_speed", float("nan"), "pause_speed must be positive"),
        ("min_pause_steps", 0, "min_pause_steps must be an int >= 1, got 0"),
        ("jitter", -1, "jitter must be an int >= 0"),
        ("merge_within", 1.5, "merge_within must be an int >= 1, got 1.5"),
        ("include_pauses", "yes", "include_pauses must be a bool"),
        ("held_anchor", "cabinet", "held_anchor must be one of hand, grasp_site, got 'cabinet'"),
    ],
)
def test_config_is_validated_at_construction(field, value, message):
    with pytest.raises(ValueError, match=message):
        HeuristicConfig(**{field: value})


def test_the_end_of_a_pull_follows_what_the_hand_grasped_on_a_grasp_site_variant():
    demo = drawer_pull_demo()
    anchors = {
        held: {
            k.timestep: k.rule.object
            for k in annotate(
                demo, HeuristicConfig(include_pauses=False, held_anchor=held)
            ).key_poses
        }
        for held in HELD_ANCHORS
    }
    assert anchors["hand"][4] == anchors["grasp_site"][4] == "drawer_handle"  # not moved yet
    assert anchors["hand"][9] == "mug"
    assert anchors["grasp_site"][9] == "cabinet"  # the handle's own, not the nearer mug
    drawn = {c.held_anchor for c in heuristic_variants(np.random.default_rng(0), 12)}
    assert drawn == set(HELD_ANCHORS)


def test_variants_need_a_non_negative_count():
    assert heuristic_variants(np.random.default_rng(0), 0) == []
    with pytest.raises(ValueError, match="n must be >= 0"):
        heuristic_variants(np.random.default_rng(0), -1)


def test_blocks_that_walk_on_their_own_still_anchor_their_grasps():
    # stack-walking: the blocks drift ~2 cm before they are grasped, far past the 1 cm an
    # object may move and still anchor; their own drift before the first grasp widens that.
    env = make_env("stack-walking")
    try:
        demo = record_expert_demo(env, 0, images=False)
    finally:
        env.close()
    assert demo.success
    closes = command_changes(demo)[0::2]
    start = demo.object_poses["green_block"][0, :3]
    assert np.linalg.norm(demo.object_poses["green_block"][closes[1], :3] - start) > 0.01
    annotation = annotate(demo, HeuristicConfig(include_pauses=False))
    anchors = {k.timestep: k.rule.object for k in annotation.key_poses}
    assert [anchors[t] for t in closes] == ["blue_block", "green_block"]
    releases = command_changes(demo)[1::2]
    assert [anchors[t] for t in releases] == ["goal_region", "goal_region"]  # carried: no anchor
