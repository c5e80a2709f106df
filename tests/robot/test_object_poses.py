from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
import pytest
from numpy.typing import NDArray

from demoforge.perception.errors import PerceptionError
from demoforge.perception.frames import RGBDEpisode, RGBDFrame
from demoforge.perception.sim.blocks import RenderedEpisode, RigConfig
from demoforge.perception.track import TrackerConfig
from demoforge.robot.object_poses import PerceivedPoses
from demoforge.robot.protocol import Capture

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="module")
def mug() -> RenderedEpisode:
    pytest.importorskip("mujoco")
    from demoforge.perception.sim.mug import render_mug_episode

    return render_mug_episode(4, rig=RigConfig(width=160, height=120, distance=0.45))


class MasksOfRenders:
    """A STAND-IN masker: the rendered segmentation of whichever render a camera's image is."""

    def __init__(self, episode: RGBDEpisode) -> None:
        self.by_image = {
            id(image.rgb): frame.masks[camera]
            for frame in episode.frames
            for camera, image in frame.images.items()
        }

    def masks(
        self, frame: RGBDFrame, camera: str, objects: Sequence[str]
    ) -> dict[str, NDArray[np.bool_]]:
        found = self.by_image[id(frame.images[camera].rgb)]
        return {name: found[name] for name in objects if name in found}


def test_a_capture_is_posed_against_the_reference_the_demo_used(mug: RenderedEpisode) -> None:
    episode = mug.episode
    reference = RGBDEpisode(episode.cameras, episode.frames[:1], episode.overview)
    source = PerceivedPoses(
        ["mug"], reference, MasksOfRenders(episode), TrackerConfig(), np.random.default_rng(0)
    )
    live = episode.frames[3]
    capture = Capture(episode.cameras, live.images, 1.0)
    pose = source.poses(capture)["mug"]
    # the reference pose is (cloud centre, rotation 0); the truth moved by T from frame 0 to 3
    truth_move = mug.truth["mug"][3] @ mug.truth["mug"][0].inv()
    expected_rotation = truth_move.rotation
    assert np.degrees((pose.rotation.inv() * expected_rotation).magnitude()) < 5.0
    reference_pose = source.poses(Capture(episode.cameras, episode.frames[0].images, 0.0))["mug"]
    expected = truth_move.transform_points(reference_pose.position)
    assert np.linalg.norm(pose.position - expected) < 0.005


def test_an_object_missing_from_the_capture_or_the_reference_is_an_error(
    mug: RenderedEpisode,
) -> None:
    episode = mug.episode
    reference = RGBDEpisode(episode.cameras, episode.frames[:1], episode.overview)
    source = PerceivedPoses(
        ["mug", "lid"],
        reference,
        MasksOfRenders(episode),
        TrackerConfig(),
        np.random.default_rng(0),
    )
    with pytest.raises(PerceptionError, match=r"'lid' was not detected in any camera of frame 1"):
        source.poses(Capture(episode.cameras, episode.frames[2].images, 1.0))
    empty = RGBDEpisode(
        episode.cameras, [RGBDFrame(0, 0.0, episode.frames[0].images, {})], episode.overview
    )
    unseen = PerceivedPoses(
        ["mug"], empty, NoMasksInReference(episode), TrackerConfig(), np.random.default_rng(0)
    )
    with pytest.raises(PerceptionError, match="not visible in any frame of the reference"):
        unseen.poses(Capture(episode.cameras, episode.frames[2].images, 1.0))


class NoMasksInReference(MasksOfRenders):
    """Finds the objects in every image but the reference episode's first frame."""

    def __init__(self, episode: RGBDEpisode) -> None:
        super().__init__(episode)
        self.hidden = {id(image.rgb) for image in episode.frames[0].images.values()}

    def masks(
        self, frame: RGBDFrame, camera: str, objects: Sequence[str]
    ) -> dict[str, NDArray[np.bool_]]:
        if id(frame.images[camera].rgb) in self.hidden:
            return {}
        return super().masks(frame, camera, objects)
