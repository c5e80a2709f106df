"""The annotator registry: every kind of annotation, in one place.

An entry names a kind (``--annotator NAME``), says how to build its annotator from an
:class:`AnnotatorContext`, whether the bandit chooses among its annotations, and how its
annotations are planned in a new scene (``planner``, a name the planning stage knows:
``warp`` retargets the key poses and warps the demo through them, the paper's way;
``segments`` moves whole subtask segments with their objects, MimicGen's way).

Generation, ``demoforge annotate`` and the CLI's help read this table; a new kind is one
:func:`register_annotator` call (or an entry point in the ``demoforge.annotators`` group,
see :mod:`demoforge.plugins`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING

from demoforge.plugins import PluginError, load_object, load_plugins
from demoforge.text import did_you_mean

if TYPE_CHECKING:  # the table is read by the CLI at start-up: it imports nothing heavy
    import numpy as np

    from demoforge.annotate.base import Annotator
    from demoforge.core.demo import Demo
    from demoforge.llm.client import LLMClient


class JobKind(StrEnum):
    """What one generation attempt does with its annotation."""

    PULL = "pull"  # try an annotation the bandit chose
    NEW = "new"  # make a new annotation first (on the worker), then try it
    BASELINE = "baseline"  # a baseline's fixed annotation of the source demo drawn


@dataclass(frozen=True)
class AnnotatorContext:
    """What a factory may use: the sources, the task's text, and the LLM when one is set."""

    task: str
    sources: Sequence[Demo]
    description: str
    client: LLMClient | None = None
    prompt_dir: Path | None = None
    max_attempts: int = 3
    max_images: int | None = None  # None: the LLM annotator's default


AnnotatorFactory = Callable[["AnnotatorContext", "np.random.Generator"], "Annotator"]
"""Builds the annotator of one new annotation; it may draw its options from the generator."""


@dataclass(frozen=True)
class AnnotatorEntry:
    """One kind of annotation.

    ``uses_bandit``: annotations are made on demand and chosen among by the bandit; without
    it the kind is a baseline, whose one annotation per source demo is made once and reused.
    ``needs_llm``: the factory needs ``context.client``. ``summary``: a line for ``--help``.
    ``factory`` may be given as ``"module:function"``, imported when first used.
    """

    name: str
    factory: AnnotatorFactory | str
    uses_bandit: bool
    summary: str
    needs_llm: bool = False
    planner: str = "warp"

    def make(self, context: AnnotatorContext, rng: np.random.Generator) -> Annotator:
        """A new annotator of this kind."""
        factory = self.factory
        if isinstance(factory, str):
            factory = load_object(factory, f"the factory of annotator {self.name!r}")
        made: Annotator = factory(context, rng)
        return made


_ANNOTATORS: dict[str, AnnotatorEntry] = {}


def register_annotator(entry: AnnotatorEntry) -> AnnotatorEntry:
    """Add ``entry`` (the same entry again is a no-op; another of its name is an error)."""
    if _ANNOTATORS.get(entry.name, entry) != entry:
        from demoforge.core.annotation import AnnotationError

        raise AnnotationError(f"a different annotator named {entry.name!r} is registered already")
    _ANNOTATORS[entry.name] = entry
    return entry


def annotator_entry(name: str) -> AnnotatorEntry:
    """The entry of ``name``; an unknown name gets the known ones and a "did you mean"."""
    if name not in _ANNOTATORS:
        _register_plugins()
    try:
        return _ANNOTATORS[name]
    except KeyError:
        from demoforge.core.annotation import AnnotationError

        raise AnnotationError(
            f"unknown annotator {name!r}{did_you_mean(name, _ANNOTATORS)} (annotators: "
            f"{', '.join(_ANNOTATORS)})"
        ) from None


def annotator_names() -> tuple[str, ...]:
    """Every registered kind, in registration order (installed plugins' included)."""
    _register_plugins()
    return tuple(_ANNOTATORS)


def _register_plugins() -> None:
    """Register the annotators of the ``demoforge.annotators`` entry points (once)."""
    for where, found in load_plugins("annotators"):
        if not isinstance(found, AnnotatorEntry):
            raise PluginError(f"{where} is not an AnnotatorEntry")
        register_annotator(found)


def annotators_help() -> str:
    """One clause per built-in kind, for ``--annotator``'s help."""
    return "; ".join(f"{e.name}: {e.summary}" for e in _ANNOTATORS.values())


def llm_annotator(context: AnnotatorContext, rng: np.random.Generator) -> Annotator:
    """F on the context's LLM client."""
    from demoforge.annotate.llm import LLMAnnotator, LLMAnnotatorConfig
    from demoforge.core.annotation import AnnotationError

    if context.client is None:
        raise AnnotationError(
            "the llm annotator needs an LLM configuration (--llm, --llm-base-url)"
        )
    config = LLMAnnotatorConfig(max_attempts=context.max_attempts)
    if context.max_images is not None:
        config = replace(config, max_images=context.max_images)
    return LLMAnnotator(
        context.client,
        context.description,
        context.sources[0].eef_pose(0).rotation,
        config,
        context.prompt_dir,
    )


_HERE = "demoforge.annotate"
for _entry in (
    AnnotatorEntry(
        "llm", f"{_HERE}.registry:llm_annotator", True,
        "the paper's F on an LLM, its annotations chosen among by the bandit", True,
    ),
    AnnotatorEntry(
        "heuristic", f"{_HERE}.heuristic:heuristic_annotator", True,
        "key frames at gripper events and pauses, no LLM, chosen among by the bandit",
    ),
    AnnotatorEntry(
        "oneactplay", f"{_HERE}.expert_specs:oneactplay_annotator", False,
        "baseline, One ACT Play's hand-written anchors",
    ),
    AnnotatorEntry(
        "mimicgen", f"{_HERE}.expert_specs:mimicgen_annotator", False,
        "baseline, MimicGen's hand-written subtask segments", False, "segments",
    ),
):  # fmt: skip
    register_annotator(_entry)
