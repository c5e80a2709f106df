from __future__ import annotations

import numpy as np
import pytest

from demoforge.perception.cameras import RGBDImage
from demoforge.perception.evaluate import NO_SYMMETRY, episode_errors, flips
from demoforge.perception.frames import RGBDEpisode, RGBDFrame
from demoforge.perception.masks import RecordedMasks
from demoforge.perception.pipeline import perceive_episode
from demoforge.perception.sim.blocks import RenderedEpisode
from demoforge.perception.track import FailureReason, PoseEstimate, PoseFailure, TrackerConfig


def test_the_mug_is_tracked_within_5_mm_and_5_degrees(mug_episode: RenderedEpisode) -> None:
    result = perceive_episode(
        mug_episode.episode, ["mug"], RecordedMasks(), TrackerConfig(), np.random.default_rng(0)
    )
    rows = result.results["mug"]
    assert all(isinstance(r, PoseEstimate) for r in rows)
    assert rows[0].transform.isclose(rows[0].transform.identity())  # the reference frame
    errors = episode_errors(rows, mug_episode.truth["mug"], NO_SYMMETRY)
    assert len(errors) == 5
    assert max(e.position for e in errors) < 0.005
    assert np.degrees(max(e.rotation for e in errors)) < 5.0
    assert flips(rows, mug_episode.truth["mug"], np.radians(30)) == 0


def _damaged(rendered: RenderedEpisode) -> RGBDEpisode:
    """The mug episode with three more 'objects': one never visible, one whose mask is empty,
    one whose pixels have no depth in any camera (its mask is the mug's, depth zeroed there)."""
    frames = []
    for frame in rendered.episode.frames:
        images, masks = {}, {}
        for camera, image in frame.images.items():
            mug = frame.masks[camera]["mug"]
            shifted = np.roll(mug, -30, axis=1) & ~mug  # pixels beside the mug...
            depth = np.array(image.depth, copy=True)
            depth[shifted] = 0.0  # ...whose depth is missing
            images[camera] = RGBDImage(image.rgb, depth)
            masks[camera] = {"mug": mug, "empty": np.zeros_like(mug), "holed": shifted}
        frames.append(RGBDFrame(frame.index, frame.time, images, masks))
    return RGBDEpisode(rendered.episode.cameras, frames, rendered.episode.overview)


def test_each_object_fails_on_its_own_with_a_reason(mug_episode: RenderedEpisode) -> None:
    episode = _damaged(mug_episode)
    objects = ["never_seen", "empty", "holed", "mug"]
    result = perceive_episode(
        episode, objects, RecordedMasks(), TrackerConfig(), np.random.default_rng(0)
    )
    assert all(isinstance(r, PoseEstimate) for r in result.results["mug"])
    expected = {
        "never_seen": FailureReason.NOT_DETECTED,
        "empty": FailureReason.EMPTY_MASK,
        "holed": FailureReason.NO_DEPTH,
    }
    for name, reason in expected.items():
        rows = result.results[name]
        assert all(isinstance(r, PoseFailure) and r.reason is reason for r in rows), name
    never = result.never_posed()
    assert set(never) == set(expected)
    assert never["never_seen"] == "'never_seen' was never posed in 6 frames (not_detected in 6)"
    assert "none has a valid depth" in result.results["holed"][0].message
    with pytest.raises(Exception, match="'empty' was never posed"):
        result.held_poses("empty")
    assert result.held_poses("mug").shape == (6, 7)


def test_an_object_occluded_for_a_while_keeps_its_last_pose(mug_episode: RenderedEpisode) -> None:
    frames = []
    for frame in mug_episode.episode.frames:
        hidden = frame.index in (2, 3)
        masks = {c: ({} if hidden else m) for c, m in frame.masks.items()}
        frames.append(RGBDFrame(frame.index, frame.time, frame.images, masks))
    episode = RGBDEpisode(mug_episode.episode.cameras, frames, "cam0")
    result = perceive_episode(
        episode, ["mug"], RecordedMasks(), TrackerConfig(), np.random.default_rng(0)
    )
    kinds = [type(r).__name__ for r in result.results["mug"]]
    assert (
        kinds
        == ["PoseEstimate", "PoseEstimate", "PoseFailure", "PoseFailure"] + ["PoseEstimate"] * 2
    )
    held = result.held_poses("mug")
    np.testing.assert_allclose(held[2], held[1])
    np.testing.assert_allclose(held[3], held[1])
    errors = episode_errors(result.results["mug"], mug_episode.truth["mug"])
    assert np.degrees(max(e.rotation for e in errors)) < 5.0  # re-acquired after the gap
