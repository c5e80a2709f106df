"""A task's hand annotation, the baselines' only task knowledge: plain data, no I/O.

MimicGen needs a subtask spec: the demo cut into object-centric segments, each ending at a
gripper event, each tied to the object it moves relative to. One ACT Play needs anchor
points: key poses at gripper events, each tied to an object. Both are written in terms of
gripper events, so they apply to any source demo of the task. A task's spec is part of its
:class:`~demoforge.envs.base.TaskSpec` (``hand_spec``); these are what the paper's LLM
annotation claims to beat.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

MIMICGEN_OFFSET = (10, 20)  # MimicGen's published subtask_term_offset_range


class Event(StrEnum):
    """A moment of a source demo that a hand spec can point at."""

    CLOSE = "close"
    OPEN = "open"
    END = "end"


@dataclass(frozen=True)
class Mark:
    """The ``occurrence``-th (1-based) ``event`` of a demo, tied to ``object``.

    ``offset_range`` (steps, inclusive) is MimicGen's ``subtask_term_offset_range``: a
    subtask ends that many steps after its event, so that e.g. a grasp subtask ends once the
    object is lifted, not while it still sits on the table. An ``optional`` mark is left out
    of a demo that lacks its event.
    """

    event: Event
    object: str
    occurrence: int = 1
    offset_range: tuple[int, int] = (0, 0)
    optional: bool = False


@dataclass(frozen=True)
class ExpertSpec:
    """A task's hand annotation: MimicGen subtask ends and One ACT Play anchors."""

    subtask_ends: tuple[Mark, ...]  # each segment ends at its mark and follows its object
    anchors: tuple[Mark, ...]  # key poses after the start pose
