"""RGB-D episode → object poses per frame (paper §III-F), with a reason for every gap.

For each frame and object: masks from the :class:`~demoforge.perception.masks.ObjectMasker`
in every camera, masked depth → one world-frame cloud over all cameras, then the object's
:class:`~demoforge.perception.track.ObjectTracker` poses it against its reference cloud. An
object that cannot be posed in a frame gets a :class:`~demoforge.perception.track.PoseFailure`
there; the others are unaffected.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Pose
from demoforge.perception.cameras import masked_world_cloud
from demoforge.perception.errors import PerceptionError
from demoforge.perception.frames import RGBDEpisode, RGBDFrame
from demoforge.perception.masks import ObjectMasker
from demoforge.perception.track import (
    FailureReason,
    ObjectTracker,
    PoseEstimate,
    PoseFailure,
    PoseResult,
    TrackerConfig,
)


@dataclass(frozen=True, eq=False)
class EpisodePoses:
    """Per object, one :data:`PoseResult` per frame (frame indices in ``frames``)."""

    objects: tuple[str, ...]
    frames: tuple[int, ...]
    results: Mapping[str, tuple[PoseResult, ...]]

    def __post_init__(self) -> None:
        object.__setattr__(self, "results", MappingProxyType(dict(self.results)))

    def failures(self) -> list[PoseFailure]:
        """Every frame an object has no pose in, object by object."""
        return [
            r for name in self.objects for r in self.results[name] if isinstance(r, PoseFailure)
        ]

    def never_posed(self) -> dict[str, str]:
        """Objects without a pose in any frame -> a message counting the reasons."""
        missing = {}
        for name in self.objects:
            reasons = Counter(
                r.reason.value for r in self.results[name] if isinstance(r, PoseFailure)
            )
            if sum(reasons.values()) == len(self.frames):
                summary = ", ".join(f"{reason} in {n}" for reason, n in reasons.most_common())
                missing[name] = f"{name!r} was never posed in {len(self.frames)} frames ({summary})"
        return missing

    def held_poses(self, name: str) -> NDArray[np.float64]:
        """``(T, 7)`` poses of ``name``; a frame without a pose repeats the last (or next) pose.

        Raises :class:`PerceptionError` when the object was never posed.
        """
        found = [
            (i, r.pose) for i, r in enumerate(self.results[name]) if isinstance(r, PoseEstimate)
        ]
        if not found:
            raise PerceptionError(self.never_posed()[name])
        rows: list[Pose] = []
        k = 0
        for i in range(len(self.frames)):
            while k + 1 < len(found) and found[k + 1][0] <= i:
                k += 1
            rows.append(found[k][1])
        return np.stack([p.as_pos_quat() for p in rows])


def _object_cloud(
    frame: RGBDFrame,
    episode: RGBDEpisode,
    per_camera: Mapping[str, Mapping[str, NDArray]],
    name: str,
) -> tuple[NDArray[np.float64], PoseFailure | None]:
    """The world cloud of ``name`` in ``frame``, or the failure that explains why there is none."""
    masks = {camera: found[name] for camera, found in per_camera.items() if name in found}
    if not masks:
        return np.zeros((0, 3)), PoseFailure(
            name,
            frame.index,
            FailureReason.NOT_DETECTED,
            f"{name!r} was not detected in any camera of frame {frame.index}",
        )
    pixels = sum(int(np.count_nonzero(m)) for m in masks.values())
    if pixels == 0:
        return np.zeros((0, 3)), PoseFailure(
            name,
            frame.index,
            FailureReason.EMPTY_MASK,
            f"{name!r} was detected in frame {frame.index} ({', '.join(sorted(masks))}) but its "
            f"masks cover no pixel",
        )
    cloud = masked_world_cloud(frame.images, masks, episode.cameras)
    if len(cloud) == 0:
        return cloud, PoseFailure(
            name,
            frame.index,
            FailureReason.NO_DEPTH,
            f"{name!r} covers {pixels} pixels in frame {frame.index} but none has a valid depth "
            f"(0, NaN or missing depth image)",
        )
    return cloud, None


def perceive_episode(
    episode: RGBDEpisode,
    objects: Sequence[str],
    masker: ObjectMasker,
    config: TrackerConfig,
    rng: np.random.Generator,
    *,
    on_frame: Callable[[int], None] | None = None,
) -> EpisodePoses:
    """Pose every object in every frame of ``episode`` (see the module docstring)."""
    if not objects:
        raise PerceptionError("perception needs at least one object name")
    if len(set(objects)) != len(objects):
        raise PerceptionError(f"object names must be unique, got {list(objects)}")
    trackers = {name: ObjectTracker(name, config, rng) for name in objects}
    results: dict[str, list[PoseResult]] = {name: [] for name in objects}
    for frame in episode.frames:
        per_camera = {camera: masker.masks(frame, camera, objects) for camera in frame.images}
        for name in objects:
            cloud, failure = _object_cloud(frame, episode, per_camera, name)
            results[name].append(failure or trackers[name].update(frame.index, cloud))
        if on_frame is not None:
            on_frame(frame.index)
    return EpisodePoses(
        tuple(objects),
        tuple(f.index for f in episode.frames),
        {name: tuple(rows) for name, rows in results.items()},
    )
