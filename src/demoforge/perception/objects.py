"""The LLM names the task's objects from the overview image (paper §III-F, first step).

The ``objects`` prompt template (:mod:`demoforge.llm.prompts`) gets the task description and
the overview camera's first image; the reply (:class:`~demoforge.llm.schemas.ObjectList`)
names each object with its colour, and :func:`detector_prompts` turns that into the text
prompts the detector searches for (``"green block"``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from demoforge.llm.client import LLMClient
from demoforge.llm.messages import ChatMessage
from demoforge.llm.prompts import load_prompt
from demoforge.llm.schemas import ObjectList, SceneObject
from demoforge.perception.errors import PerceptionError


def object_list_messages(
    task_description: str, overview: NDArray[np.uint8], prompt_dir: Path | None = None
) -> list[ChatMessage]:
    """The conversation asking for the task's objects in the ``overview`` image (H, W, 3)."""
    system, user = load_prompt("objects", prompt_dir).render(task_description=task_description)
    return [ChatMessage("system", system), ChatMessage("user", user, (overview,))]


def detector_prompts(objects: Sequence[SceneObject]) -> list[str]:
    """``"<colour> <name>"`` per object (the name alone when it already says the colour).

    Repeated prompts are kept once, in order; blank names are skipped.
    """
    prompts: list[str] = []
    for item in objects:
        name, colour = " ".join(item.name.split()), " ".join(item.colour.split())
        if not name:
            continue
        prompt = name if not colour or colour.lower() in name.lower() else f"{colour} {name}"
        if prompt.lower() not in (p.lower() for p in prompts):
            prompts.append(prompt)
    return prompts


def list_objects(
    client: LLMClient,
    task_description: str,
    overview: NDArray[np.uint8],
    *,
    prompt_dir: Path | None = None,
    seed: int | None = None,
) -> list[str]:
    """The detector prompts of the objects the LLM names (see the module docstring).

    Raises :class:`PerceptionError` when the reply names no object; LLM errors pass through.
    """
    messages = object_list_messages(task_description, overview, prompt_dir)
    reply = client.complete(messages, ObjectList, name="objects", seed=seed)
    prompts = detector_prompts(reply.parsed.objects)
    if not prompts:
        raise PerceptionError(
            f"the LLM named no objects for the task {task_description!r}; name them with --objects"
        )
    return prompts
