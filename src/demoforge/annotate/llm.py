"""The LLM annotator F (paper §III-B): two queries, repair, reject and retry.

Query 1 shows the task, the first and last overview images and the state about every 5
steps (with jitter) and asks which timesteps matter. Query 2, a fresh conversation, shows
the object poses at those timesteps (and images at up to ``max_images`` of them) and the
whole robot trajectory, and asks for the key poses, their objects and rules, and a
description. Both are built apart from asking (:mod:`demoforge.annotate.llm_queries`).
The reply is repaired (:mod:`demoforge.annotate.llm_repair`); a reply that cannot be used
is discarded and the annotation made again, up to ``max_attempts`` times.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from pydantic import JsonValue
from scipy.spatial.transform import Rotation

from demoforge.annotate.base import Annotator, SourceRef
from demoforge.annotate.llm_queries import annotation_query, keyframe_query
from demoforge.annotate.llm_repair import AnnotationRejected, repair_key_poses
from demoforge.annotate.summary import sample_timesteps
from demoforge.core.annotation import Annotation, AnnotationError, Provenance
from demoforge.core.demo import Demo
from demoforge.llm.client import LLMClient, Reply
from demoforge.llm.errors import LLMResponseError
from demoforge.llm.prompts import load_prompt
from demoforge.llm.schemas import AnnotationReply, KeyframeSelection

# Query 2 shows at most this many of the selected timesteps as images (spread evenly over
# them): each image costs tokens, and a long demo may have many selected steps. Its text
# gives the object poses at every selected timestep.
DEFAULT_MAX_IMAGES = 8


class AnnotationFailed(AnnotationError):
    """Every attempt at an LLM annotation was rejected."""


@dataclass(frozen=True)
class LLMAnnotatorConfig:
    """Options of F: pose sampling (every ``every`` steps, ``±jitter``), attempts, images.

    ``max_images``: query 2 shows at most this many of the timesteps query 1 selected, as
    ``camera`` images (their object poses it gives at all of them); more let the LLM see
    more of the demo, at more tokens per annotation.
    """

    every: int = 5
    jitter: int = 1
    max_attempts: int = 3
    camera: str = "overview"
    max_images: int = DEFAULT_MAX_IMAGES

    def __post_init__(self) -> None:
        if self.max_attempts < 1:
            raise ValueError(f"max_attempts must be >= 1, got {self.max_attempts}")
        if self.max_images < 1:
            raise ValueError(f"max_images must be >= 1, got {self.max_images}")


class LLMAnnotator(Annotator):
    """F on an OpenAI-compatible LLM; ``home`` is the first pose of the first source demo."""

    name = "llm"

    def __init__(
        self,
        client: LLMClient,
        task_description: str,
        home: Rotation,
        config: LLMAnnotatorConfig | None = None,
        prompt_dir: Path | None = None,
    ) -> None:
        self.client = client
        self.task_description = task_description
        self.home = home
        self.config = config or LLMAnnotatorConfig()
        self.keyframe_prompt = load_prompt("keyframes", prompt_dir)
        self.annotation_prompt = load_prompt("annotation", prompt_dir)

    @property
    def prompt_version(self) -> str:
        """The versions of both templates, as provenance records them."""
        return f"{self.keyframe_prompt.version}+{self.annotation_prompt.version}"

    def select_timesteps(self, demo: Demo, rng: np.random.Generator, seed: int) -> list[int]:
        """Query 1: the timesteps the LLM wants to look at."""
        shown = sample_timesteps(len(demo), self.config.every, self.config.jitter, rng)
        query = keyframe_query(
            self.keyframe_prompt,
            demo,
            shown,
            task_description=self.task_description,
            home=self.home,
            every=self.config.every,
        )
        reply = self.client.complete(
            query.messages(demo, self.config.camera),
            KeyframeSelection,
            name="keyframes",
            seed=seed,
        )
        steps = sorted(set(reply.parsed.timesteps))
        outside = [t for t in steps if not 0 <= t < len(demo)]
        if outside or not steps:
            self.client.discard(reply)
            raise AnnotationRejected(
                f"query 1 named timesteps {outside or steps} outside the demo (0..{len(demo) - 1})"
            )
        return steps

    def describe(self, demo: Demo, steps: list[int], seed: int) -> Reply[AnnotationReply]:
        """Query 2 (a fresh conversation): key poses, objects, rules and a description."""
        query = annotation_query(
            self.annotation_prompt,
            demo,
            steps,
            task_description=self.task_description,
            home=self.home,
            max_images=self.config.max_images,
        )
        return self.client.complete(
            query.messages(demo, self.config.camera),
            AnnotationReply,
            name="annotation",
            seed=seed,
        )

    def annotate(self, demo: Demo, source: SourceRef, rng: np.random.Generator) -> Annotation:
        """Make the annotation, discarding and retrying unusable replies."""
        reasons = []
        for attempt in range(self.config.max_attempts):
            seed = int(rng.integers(2**31))
            try:
                return self._attempt(demo, source, rng, seed, attempt)
            except (LLMResponseError, AnnotationRejected) as exc:
                reasons.append(f"attempt {attempt + 1}: {exc}")
        raise AnnotationFailed(
            f"no usable LLM annotation in {self.config.max_attempts} attempts "
            f"({'; '.join(reasons)})"
        )

    def _attempt(
        self, demo: Demo, source: SourceRef, rng: np.random.Generator, seed: int, attempt: int
    ) -> Annotation:
        steps = self.select_timesteps(demo, rng, seed)
        described = self.describe(demo, steps, seed)
        try:
            return self._build(demo, source, seed, attempt, steps, described.parsed)
        except AnnotationRejected:
            self.client.discard(described)  # a rerun asks again instead of reading it back
            raise

    def _build(
        self,
        demo: Demo,
        source: SourceRef,
        seed: int,
        attempt: int,
        steps: list[int],
        reply: AnnotationReply,
    ) -> Annotation:
        repaired = repair_key_poses(reply, demo, self.home)
        provenance = Provenance(
            annotator=self.name,
            source_file=source.file,
            source_demo=source.index,
            model=self.client.config.model,
            prompt_version=self.prompt_version,
            seed=seed,
            created_at=datetime.now(UTC).isoformat(),
            options={  # JSON values only
                "every": self.config.every,
                "jitter": self.config.jitter,
                "selected_timesteps": list[JsonValue](steps),
                "replaced_poses": list[JsonValue](repaired.replaced),
                "added_poses": list[JsonValue](repaired.added),
                "attempt": attempt + 1,
                "reasoning": reply.reasoning,
            },
        )
        try:
            return Annotation.build(
                task=demo.task,
                num_steps=len(demo),
                key_poses=repaired.key_poses,
                description=repaired.description,
                provenance=provenance,
            )
        except AnnotationError as exc:  # e.g. a rule whose object the key pose does not list
            raise AnnotationRejected(str(exc)) from None
