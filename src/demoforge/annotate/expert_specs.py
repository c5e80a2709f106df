"""The hand-written "expert annotation" of each task, the baselines' only task knowledge.

MimicGen needs a subtask spec: the demo cut into object-centric segments, each ending at a
gripper event, each tied to the object it moves relative to. One ACT Play needs anchor
points: key poses at gripper events, each tied to an object. Both are written here, one
place per task, in terms of gripper events so they apply to any source demo of the task.
These are what the paper's LLM annotation claims to beat.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from enum import StrEnum

import numpy as np

from demoforge.annotate.base import Annotator, SourceRef
from demoforge.annotate.keyframes import FrameReason, gripper_events
from demoforge.core.annotation import (
    AdaptationKind,
    AdaptationRule,
    Annotation,
    AnnotationError,
    KeyPose,
    Provenance,
)
from demoforge.core.demo import Demo

SPEC_VERSION = "1"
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

    task: str
    subtask_ends: tuple[Mark, ...]  # each segment ends at its mark and follows its object
    anchors: tuple[Mark, ...]  # key poses after the start pose


def _stack_spec(task: str) -> ExpertSpec:
    # Written for the usual order (blue at the bottom): a hand spec cannot see a flip.
    phases = (
        Mark(Event.CLOSE, "blue_block", 1, MIMICGEN_OFFSET),
        Mark(Event.OPEN, "goal_region", 1, MIMICGEN_OFFSET),
        Mark(Event.CLOSE, "green_block", 2, MIMICGEN_OFFSET),
        Mark(Event.END, "goal_region"),
    )
    anchors = (
        Mark(Event.CLOSE, "blue_block"),
        Mark(Event.OPEN, "goal_region"),
        Mark(Event.CLOSE, "green_block", 2),
        Mark(Event.OPEN, "goal_region", 2),
        Mark(Event.END, "goal_region"),
    )
    return ExpertSpec(task, phases, anchors)


def _coffee_spec(task: str) -> ExpertSpec:
    # MimicGen's Coffee: grasp the pod (pod frame), then insert it and close the lid (machine
    # frame). The anchors add the release over the holder and the second close (lid push).
    phases = (
        Mark(Event.CLOSE, "coffee_pod", 1, MIMICGEN_OFFSET),
        Mark(Event.END, "coffee_machine"),
    )
    anchors = (
        Mark(Event.CLOSE, "coffee_pod"),
        Mark(Event.OPEN, "coffee_machine"),
        Mark(Event.CLOSE, "coffee_machine", 2),
        Mark(Event.END, "coffee_machine"),
    )
    return ExpertSpec(task, phases, anchors)


def _mug_cleanup_spec(task: str) -> ExpertSpec:
    # MimicGen's MugCleanup: open the drawer (drawer frame), grasp the mug (mug frame), then
    # place it and close the drawer. Objects are read in the new scene's first observation,
    # where the drawer is still closed: what happens with it open follows the cabinet.
    phases = (
        Mark(Event.OPEN, "drawer", 1, MIMICGEN_OFFSET),
        Mark(Event.CLOSE, "mug", 2, MIMICGEN_OFFSET),
        Mark(Event.END, "cabinet"),
    )
    anchors = (
        Mark(Event.CLOSE, "drawer_handle"),
        Mark(Event.OPEN, "cabinet"),
        Mark(Event.CLOSE, "mug", 2),
        Mark(Event.OPEN, "cabinet", 2),
        Mark(Event.CLOSE, "cabinet", 3),
        Mark(Event.END, "cabinet"),
    )
    return ExpertSpec(task, phases, anchors)


def _kitchen_spec(task: str) -> ExpertSpec:
    # MimicGen's Kitchen: switch on (button frame), grasp the pot (pot frame), put it on the
    # stove (stove frame), grasp the bread (bread frame), drop it into the pot, grasp the pot
    # again (both: the stove, where the pot then stands; the first observation still shows
    # the pot where it started), serve it (serving area frame), switch off (button frame).
    # The switch is pushed with a closed hand: each push is a close and an open.
    phases = (
        Mark(Event.OPEN, "button", 1, MIMICGEN_OFFSET),
        Mark(Event.CLOSE, "pot", 2, MIMICGEN_OFFSET),
        Mark(Event.OPEN, "stove", 2, MIMICGEN_OFFSET),
        Mark(Event.CLOSE, "bread", 3, MIMICGEN_OFFSET),
        Mark(Event.OPEN, "stove", 3, MIMICGEN_OFFSET),
        Mark(Event.CLOSE, "stove", 4, MIMICGEN_OFFSET),
        Mark(Event.OPEN, "serving_region", 4, MIMICGEN_OFFSET),
        Mark(Event.END, "button"),
    )
    anchors = (
        Mark(Event.CLOSE, "button"),
        Mark(Event.OPEN, "button"),
        Mark(Event.CLOSE, "pot", 2),
        Mark(Event.OPEN, "stove", 2),
        Mark(Event.CLOSE, "bread", 3),
        Mark(Event.OPEN, "stove", 3),
        Mark(Event.CLOSE, "stove", 4),
        Mark(Event.OPEN, "serving_region", 4),
        Mark(Event.CLOSE, "button", 5),
        Mark(Event.END, "button"),
    )
    return ExpertSpec(task, phases, anchors)


EXPERT_SPECS: dict[str, ExpertSpec] = {
    "pick-place": ExpertSpec(
        "pick-place",
        (Mark(Event.CLOSE, "green_block", 1, MIMICGEN_OFFSET), Mark(Event.END, "goal_region")),
        # anchors at the grasp and at the release, as the stack specs have; a demo that holds
        # the block at a goal in the air never lets go
        (
            Mark(Event.CLOSE, "green_block"),
            Mark(Event.OPEN, "goal_region", optional=True),
            Mark(Event.END, "goal_region"),
        ),
    ),
    **{task: _stack_spec(task) for task in ("stack", "stack-flipped", "stack-walking")},
    **{task: _coffee_spec(task) for task in ("coffee", "coffee-d1")},
    **{task: _mug_cleanup_spec(task) for task in ("mug-cleanup", "mug-cleanup-d1")},
    **{task: _kitchen_spec(task) for task in ("kitchen", "kitchen-d1")},
}


def expert_spec(task: str) -> ExpertSpec:
    """The hand spec of ``task``; tasks without one are listed in the error."""
    try:
        return EXPERT_SPECS[task]
    except KeyError:
        raise AnnotationError(
            f"no hand-written baseline spec for task {task!r}; specs exist for "
            f"{', '.join(sorted(EXPERT_SPECS))}"
        ) from None


def resolve(mark: Mark, demo: Demo, rng: np.random.Generator | None = None) -> int:
    """The timestep of ``mark`` in ``demo``; with ``rng``, plus an offset drawn from its range."""
    if mark.event is Event.END:
        return len(demo) - 1
    reason = FrameReason.GRIPPER_CLOSES if mark.event is Event.CLOSE else FrameReason.GRIPPER_OPENS
    times = [f.timestep for f in gripper_events(demo.actions[:, 7]) if f.reason is reason]
    if len(times) < mark.occurrence:
        raise AnnotationError(
            f"the {demo.task} hand spec expects gripper event '{mark.event}' #{mark.occurrence}, "
            f"but the source demo has {len(times)} such events"
        )
    offset = int(rng.integers(mark.offset_range[0], mark.offset_range[1] + 1)) if rng else 0
    return min(times[mark.occurrence - 1] + offset, len(demo) - 1)


def oneactplay_annotation(demo: Demo, source: SourceRef) -> Annotation:
    """One ACT Play's hand-labelled anchor points as an annotation of ``demo``."""
    spec = expert_spec(demo.task)
    keys = [
        KeyPose(
            timestep=0,
            pose=tuple(demo.eef_poses[0]),
            gripper=float(demo.actions[0, 7]),
            rule=AdaptationRule(kind=AdaptationKind.START_POSE, text="robot start"),
        )
    ]
    for mark in spec.anchors:
        try:
            t = resolve(mark, demo)
        except AnnotationError:
            if mark.optional:
                continue
            raise
        if t <= keys[-1].timestep:
            continue  # e.g. a release on the last step: one key pose per timestep
        rule = AdaptationRule(
            kind=AdaptationKind.FOLLOW_OBJECT,
            object=mark.object,
            text=f"hand anchor: {mark.event} #{mark.occurrence}",
        )
        keys.append(
            KeyPose(
                timestep=t,
                pose=tuple(demo.eef_poses[t]),
                gripper=float(demo.actions[t, 7]),
                objects=(mark.object,),
                rule=rule,
            )
        )
    provenance = Provenance(
        annotator="oneactplay",
        source_file=source.file,
        source_demo=source.index,
        prompt_version=SPEC_VERSION,
        created_at=datetime.now(UTC).isoformat(),
    )
    return Annotation.build(
        task=demo.task,
        num_steps=len(demo),
        key_poses=keys,
        description="One ACT Play hand-labelled anchor points.",
        provenance=provenance,
    )


class OneActPlayAnnotator(Annotator):
    """The One ACT Play baseline: the task's hand-labelled anchors, the same every time."""

    name = "oneactplay"

    def annotate(self, demo: Demo, source: SourceRef, rng: np.random.Generator) -> Annotation:
        """The hand anchors of ``demo``'s task placed on ``demo`` (``rng`` is unused)."""
        return oneactplay_annotation(demo, source)
