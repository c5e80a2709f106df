"""Annotate the demos of a source file in bulk (``demoforge annotate``)."""

from __future__ import annotations

from pathlib import Path

from demoforge.annotate.base import SourceRef
from demoforge.annotate.llm import DEFAULT_MAX_IMAGES
from demoforge.annotate.registry import AnnotatorContext, annotator_entry
from demoforge.annotate.store import save_annotation
from demoforge.core.seeding import np_random
from demoforge.data.hdf5_layout import iter_demos
from demoforge.envs import task_spec
from demoforge.llm.config import LLMConfig


def annotate_source(
    source: Path,
    out: Path,
    *,
    annotator: str,
    num: int,
    seed: int,
    llm: LLMConfig | None = None,
    description: str | None = None,
    prompt_dir: Path | None = None,
    max_attempts: int = 3,
    max_images: int = DEFAULT_MAX_IMAGES,
) -> list[Path]:
    """Write ``num`` annotations of the demos in ``source`` (round-robin) to ``out``.

    Heuristic annotations differ in their options (drawn from ``seed``), LLM ones in the
    sampled poses and the model's answers, so they are candidates for the bandit.
    """
    entry = annotator_entry(annotator)
    demos = list(iter_demos(source))
    client = None
    if entry.needs_llm and llm is not None:
        from demoforge.llm.client import LLMClient

        client = LLMClient(llm)
    text = description or task_spec(demos[0].task).description
    context = AnnotatorContext(
        demos[0].task, demos, text, client, prompt_dir, max_attempts, max_images
    )
    rng = np_random(seed)
    makers = [entry.make(context, rng) for _ in range(num)]  # options first, as drawn
    paths = []
    for i, maker in enumerate(makers):
        index = i % len(demos)
        annotation = maker.annotate(demos[index], SourceRef(str(source), index), rng)
        paths.append(save_annotation(annotation, out))
    return paths
