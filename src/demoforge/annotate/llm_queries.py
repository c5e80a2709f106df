"""F's two queries, built (paper §III-B): pure, so a prompt is tested without an LLM.

Query 1 shows the task, the state at the sampled timesteps and the first and last images.
Query 2 shows the task, the whole robot trajectory and the object poses at every timestep
query 1 selected; of those timesteps at most ``max_images``, spread evenly over them, go
with it as images (each image costs tokens, and a long demo may have many selected steps).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from demoforge.annotate.summary import object_rows, robot_trajectory, state_rows
from demoforge.core.annotation import AnnotationError
from demoforge.core.demo import Demo
from demoforge.llm.messages import ChatMessage
from demoforge.llm.prompts import Prompt


@dataclass(frozen=True)
class Query:
    """One query as built: its system and user texts, and the timesteps of its images."""

    system: str
    user: str
    image_steps: tuple[int, ...]

    def messages(self, demo: Demo, camera: str) -> list[ChatMessage]:
        """The chat: system, then the user text with ``camera``'s images at ``image_steps``."""
        images = tuple(_image(demo, camera, t) for t in self.image_steps)
        return [ChatMessage("system", self.system), ChatMessage("user", self.user, images)]


def _image(demo: Demo, camera: str, t: int) -> np.ndarray:
    if camera not in demo.images:
        raise AnnotationError(
            f"the source demo has no {camera!r} images; record it with images "
            f"(it has: {', '.join(demo.images) or 'none'})"
        )
    return np.asarray(demo.images[camera][t])


def image_steps(steps: Sequence[int], max_images: int) -> tuple[int, ...]:
    """At most ``max_images`` of ``steps``, spread evenly over them (first and last kept)."""
    if len(steps) <= max_images:
        return tuple(steps)
    return tuple(steps[i] for i in np.linspace(0, len(steps) - 1, max_images).astype(int))


def keyframe_query(
    prompt: Prompt,
    demo: Demo,
    shown: Sequence[int],
    *,
    task_description: str,
    home: Rotation,
    every: int,
) -> Query:
    """Query 1: the state at ``shown`` (sampled about every ``every`` steps), two images."""
    system, user = prompt.render(
        task_description=task_description,
        num_steps=len(demo),
        last_step=len(demo) - 1,
        every=every,
        trajectory=state_rows(demo, shown, home),
    )
    return Query(system, user, (0, len(demo) - 1))


def annotation_query(
    prompt: Prompt,
    demo: Demo,
    steps: Sequence[int],
    *,
    task_description: str,
    home: Rotation,
    max_images: int,
) -> Query:
    """Query 2: the trajectory, the object poses at every one of ``steps``, some images."""
    shown = image_steps(steps, max_images)
    system, user = prompt.render(
        task_description=task_description,
        num_steps=len(demo),
        last_step=len(demo) - 1,
        robot_trajectory=robot_trajectory(demo, home),
        selected=", ".join(map(str, steps)),
        object_poses=object_rows(demo, steps),
        shown=", ".join(map(str, shown)),
    )
    return Query(system, user, shown)
