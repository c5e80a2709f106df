"""Annotate the demos of a source file in bulk (``demoforge annotate``)."""

from __future__ import annotations

from pathlib import Path

from demoforge.annotate.base import Annotator, SourceRef
from demoforge.annotate.expert_specs import OneActPlayAnnotator
from demoforge.annotate.heuristic import HeuristicAnnotator, heuristic_variants
from demoforge.annotate.llm import DEFAULT_MAX_IMAGES
from demoforge.annotate.store import save_annotation
from demoforge.core.annotation import AnnotationError
from demoforge.core.seeding import np_random
from demoforge.data.hdf5_layout import iter_demos
from demoforge.envs import task_spec
from demoforge.llm.config import LLMConfig

ANNOTATORS = ("llm", "heuristic", "oneactplay")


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
    if annotator not in ANNOTATORS:
        raise AnnotationError(
            f"unknown annotator {annotator!r}; choose one of {', '.join(ANNOTATORS)}"
        )
    demos = list(iter_demos(source))
    rng = np_random(seed)
    makers: list[Annotator]
    if annotator == "llm":
        if llm is None:
            raise AnnotationError(
                "the llm annotator needs an LLM configuration (--llm, --llm-base-url)"
            )
        from demoforge.annotate.llm import LLMAnnotator, LLMAnnotatorConfig
        from demoforge.llm.client import LLMClient

        text = description or task_spec(demos[0].task).description
        maker: Annotator = LLMAnnotator(
            LLMClient(llm),
            text,
            demos[0].eef_pose(0).rotation,
            LLMAnnotatorConfig(max_attempts=max_attempts, max_images=max_images),
            prompt_dir,
        )
        makers = [maker] * num
    elif annotator == "heuristic":
        makers = [HeuristicAnnotator(c) for c in heuristic_variants(rng, num)]
    else:
        makers = [OneActPlayAnnotator()] * num
    paths = []
    for i, maker in enumerate(makers):
        index = i % len(demos)
        annotation = maker.annotate(demos[index], SourceRef(str(source), index), rng)
        paths.append(save_annotation(annotation, out))
    return paths
