"""``demoforge perceive``: an RGB-D episode folder → object poses per frame.

:class:`PerceiveConfig` says where the frames are, which objects to look for (or that the
LLM names them from the overview image) and where masks come from: Grounding DINO + SAM
(the default) or the masks recorded in the folder (a stand-in). :func:`perceive_folder`
runs it; :func:`poses_json` is the machine-readable result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np

from demoforge.llm.config import LLMConfig
from demoforge.perception.errors import PerceptionError
from demoforge.perception.frames import RGBDEpisode
from demoforge.perception.masks import DetectAndSegment, ObjectMasker, RecordedMasks
from demoforge.perception.models.grounding_dino import DEFAULT_DETECTOR
from demoforge.perception.models.sam import DEFAULT_SEGMENTER
from demoforge.perception.pipeline import EpisodePoses, perceive_episode
from demoforge.perception.rgbd_folder import read_rgbd_folder
from demoforge.perception.track import PoseEstimate, TrackerConfig


class MaskSource(StrEnum):
    """Where object masks come from: the models, or the folder's recorded masks (a stand-in)."""

    MODELS = "models"
    RECORDED = "recorded"


def parse_objects(text: str) -> tuple[str, ...]:
    """``"green block, blue block"`` → ``("green block", "blue block")`` (blanks dropped)."""
    return tuple(part.strip() for part in text.split(",") if part.strip())


@dataclass(frozen=True)
class PerceiveConfig:
    """One perception run.

    ``objects``: detector prompts; empty: the LLM (``llm``) names them from the overview
    image, given the task ``description``. ``detector`` / ``segmenter``: Hugging Face model
    names or local folders; ``box_threshold`` in [0, 1]; ``seed`` draws registration's
    random choices.
    """

    rgbd: Path
    objects: tuple[str, ...] = ()
    masks: MaskSource = MaskSource.MODELS
    detector: str = DEFAULT_DETECTOR
    segmenter: str = DEFAULT_SEGMENTER
    box_threshold: float = 0.35
    device: str = "cpu"
    seed: int = 0
    llm: LLMConfig | None = None
    description: str | None = None
    prompt_dir: Path | None = None
    tracker: TrackerConfig = field(default_factory=TrackerConfig)

    def __post_init__(self) -> None:
        if self.masks not in set(MaskSource):
            choices = ", ".join(MaskSource)
            raise PerceptionError(f"masks must be one of {choices}, got {self.masks!r}")
        object.__setattr__(self, "masks", MaskSource(self.masks))
        if not self.objects and self.llm is None:
            raise PerceptionError(
                'name the objects (--objects "green block, blue block") or let the LLM name '
                "them from the overview image (--llm MODEL --description TEXT)"
            )
        if not self.objects and not self.description:
            raise PerceptionError("the LLM names the objects from the task: give --description")
        if not 0.0 <= self.box_threshold <= 1.0:
            raise PerceptionError(f"box_threshold must lie in [0, 1], got {self.box_threshold}")


@dataclass(frozen=True, eq=False)
class PerceptionRun:
    """What :func:`perceive_folder` found: the episode read, the prompts used, the poses."""

    episode: RGBDEpisode
    objects: tuple[str, ...]
    poses: EpisodePoses
    objects_from_llm: bool


def build_masker(config: PerceiveConfig) -> ObjectMasker:
    """The masker ``config`` asks for (loads the models when it asks for them)."""
    if config.masks is MaskSource.RECORDED:
        return RecordedMasks()
    from demoforge.perception.models.grounding_dino import GroundingDinoDetector
    from demoforge.perception.models.sam import SamSegmenter

    detector = GroundingDinoDetector.load(
        config.detector, box_threshold=config.box_threshold, device=config.device
    )
    return DetectAndSegment(detector, SamSegmenter.load(config.segmenter, device=config.device))


def perceive_folder(
    config: PerceiveConfig, *, on_frame: Callable[[int], None] | None = None
) -> PerceptionRun:
    """Read the folder, name the objects (given, or by the LLM), pose them in every frame."""
    episode = read_rgbd_folder(config.rgbd)
    objects = config.objects or _llm_objects(config, episode)
    poses = perceive_episode(
        episode,
        objects,
        build_masker(config),
        config.tracker,
        np.random.default_rng(config.seed),
        on_frame=on_frame,
    )
    return PerceptionRun(episode, tuple(objects), poses, not config.objects)


def _llm_objects(config: PerceiveConfig, episode: RGBDEpisode) -> tuple[str, ...]:
    from demoforge.llm.client import LLMClient
    from demoforge.perception.objects import list_objects

    assert config.llm is not None and config.description is not None  # __post_init__
    overview = episode.frames[0].images[episode.overview].rgb
    with LLMClient(config.llm) as client:
        prompts = list_objects(
            client, config.description, overview, prompt_dir=config.prompt_dir, seed=config.seed
        )
    return tuple(prompts)


def poses_json(run: PerceptionRun) -> dict[str, Any]:
    """The run as JSON: per object, one row per frame (a pose, or why there is none)."""
    per_object: dict[str, list[dict[str, Any]]] = {}
    for name in run.objects:
        rows = []
        for result in run.poses.results[name]:
            if isinstance(result, PoseEstimate):
                rows.append(
                    {
                        "frame": result.frame,
                        "pose": result.pose.as_pos_quat().tolist(),
                        "fitness": result.fitness,
                        "points": result.points,
                    }
                )
            else:
                rows.append(
                    {
                        "frame": result.frame,
                        "failure": result.reason.value,
                        "message": result.message,
                    }
                )
        per_object[name] = rows
    return {
        "objects": list(run.objects),
        "objects_from_llm": run.objects_from_llm,
        "frames": list(run.poses.frames),
        "pose_format": "position [m] + quaternion xyzw, world frame",
        "poses": per_object,
        "never_posed": run.poses.never_posed(),
    }
