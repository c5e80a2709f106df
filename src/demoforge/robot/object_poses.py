"""Where a hardware episode's object poses come from: perception on the cameras' capture.

:class:`PerceivedPoses` poses each object in a new capture against the same reference
clouds the source demo's poses were measured against (paper §III-F): the reference episode
(e.g. the first RGB-D frame of the demo) is perceived again followed by the new capture, so
the first frame in which an object is visible defines its reference exactly as it did for
the demo, and the capture's pose is ``T_ref→obs · P_ref``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Protocol

import numpy as np

from demoforge.core import Pose
from demoforge.perception.errors import PerceptionError
from demoforge.perception.frames import RGBDEpisode, RGBDFrame
from demoforge.perception.masks import ObjectMasker
from demoforge.perception.pipeline import perceive_episode
from demoforge.perception.track import PoseFailure, TrackerConfig
from demoforge.robot.protocol import Capture

LIVE = "live/"  # prefix of the capture's cameras beside the reference episode's own


class ObjectPoseSource(Protocol):
    """Object poses (world frame) in a capture; raises ``PerceptionError`` if one is missing."""

    def poses(self, capture: Capture) -> dict[str, Pose]:
        """The pose of every object in ``capture``."""
        ...


class PerceivedPoses:
    """Poses from the perception pipeline, against the references of ``reference``.

    ``objects``: the objects to perceive, as names (each its own detector prompt) or as
    name -> prompt. ``reference`` is an RGB-D episode recorded with the demo (keep it short:
    each of its frames is registered again for every capture); ``masker`` finds the objects
    in an image (the detector and segmenter, on hardware). ``fixed``: poses of objects that
    perception does not look for (a goal marker), returned as they are.
    """

    def __init__(
        self,
        objects: Sequence[str] | Mapping[str, str],
        reference: RGBDEpisode,
        masker: ObjectMasker,
        config: TrackerConfig,
        rng: np.random.Generator,
        fixed: Mapping[str, Pose] | None = None,
    ) -> None:
        if not reference.frames:
            raise PerceptionError("the reference episode has no frames")
        self.prompts = dict(objects) if isinstance(objects, Mapping) else {n: n for n in objects}
        self.objects = tuple(self.prompts)
        self.reference = reference
        self.masker = masker
        # a capture does not continue the reference: the operator may have turned an object
        # any way since, so only tipping it over stays implausible
        self.config = replace(config, max_turn_step=math.pi)
        self.rng = rng
        self.fixed = dict(fixed or {})

    def episode(self, capture: Capture) -> RGBDEpisode:
        """The reference frames then the capture (its cameras renamed ``live/<name>``).

        The renaming keeps both calibrations: the reference frames keep their own cameras.
        """
        cameras = dict(self.reference.cameras)
        for name, camera in capture.cameras.items():
            cameras[LIVE + name] = camera
        last = self.reference.frames[-1]
        live = RGBDFrame(
            last.index + 1,
            capture.time,
            {LIVE + name: image for name, image in capture.images.items()},
            {LIVE + name: masks for name, masks in capture.masks.items()},
        )
        return RGBDEpisode(cameras, [*self.reference.frames, live], self.reference.overview)

    def poses(self, capture: Capture) -> dict[str, Pose]:
        """Every object's pose in ``capture``; one error lists every object not posed."""
        episode = self.episode(capture)
        live = episode.frames[-1].index
        prompts = list(self.prompts.values())
        result = perceive_episode(episode, prompts, self.masker, self.config, self.rng)
        found: dict[str, Pose] = {}
        failures: list[str] = []
        for name, prompt in self.prompts.items():
            last = result.results[prompt][-1]
            if isinstance(last, PoseFailure):
                failures.append(last.message)
            elif last.reference_frame == live:
                failures.append(
                    f"{name!r} is not visible in any frame of the reference episode, so its "
                    f"pose cannot be measured against the demo's reference"
                )
            else:
                found[name] = last.pose
        if failures:
            raise PerceptionError("objects not posed in the capture: " + "; ".join(failures))
        return {**found, **self.fixed}
