"""The baselines' annotators, from each task's hand annotation (``TaskSpec.hand_spec``).

One ACT Play's annotation is its hand-labelled anchor points as key poses; MimicGen's is its
subtask spec: the demo's subtask ends as key poses, each following its object, with the
spec's per-subtask end offsets (MimicGen's ``subtask_term_offset_range``) in its options,
drawn anew for every attempt when it is planned (:mod:`demoforge.retarget.mimicgen`).
These are what the paper's LLM annotation claims to beat.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import TYPE_CHECKING

import numpy as np
from pydantic import JsonValue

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
from demoforge.core.hand_spec import Event, ExpertSpec, Mark
from demoforge.envs.registry import task_spec

if TYPE_CHECKING:
    from demoforge.annotate.registry import AnnotatorContext

SPEC_VERSION = "1"


def expert_spec(task: str) -> ExpertSpec:
    """The hand spec of ``task`` (its ``TaskSpec.hand_spec``); a task without one is an error."""
    spec = task_spec(task).hand_spec
    if spec is None:
        raise AnnotationError(
            f"task {task!r} has no hand spec (TaskSpec.hand_spec), which the MimicGen and "
            "One ACT Play baselines need"
        )
    return spec


def resolve(mark: Mark, demo: Demo) -> int:
    """The timestep of ``mark`` in ``demo`` (its event; the last step for ``END``)."""
    if mark.event is Event.END:
        return len(demo) - 1
    reason = FrameReason.GRIPPER_CLOSES if mark.event is Event.CLOSE else FrameReason.GRIPPER_OPENS
    times = [f.timestep for f in gripper_events(demo.actions[:, 7]) if f.reason is reason]
    if len(times) < mark.occurrence:
        raise AnnotationError(
            f"the {demo.task} hand spec expects gripper event '{mark.event}' #{mark.occurrence}, "
            f"but the source demo has {len(times)} such events"
        )
    return times[mark.occurrence - 1]


def _key_pose(demo: Demo, t: int, mark: Mark, what: str) -> KeyPose:
    """The recorded EE pose at ``t``, following ``mark``'s object."""
    return KeyPose(
        timestep=t,
        pose=tuple(demo.eef_poses[t]),
        gripper=float(demo.actions[t, 7]),
        objects=(mark.object,),
        rule=AdaptationRule(
            kind=AdaptationKind.FOLLOW_OBJECT,
            object=mark.object,
            text=f"{what}: {mark.event} #{mark.occurrence}",
        ),
    )


def _hand_annotation(
    demo: Demo,
    source: SourceRef,
    annotator: str,
    description: str,
    keys: list[KeyPose],
    options: dict[str, JsonValue] | None = None,
) -> Annotation:
    """``keys`` after the start pose, as ``annotator``'s annotation of ``demo``."""
    start = KeyPose(
        timestep=0,
        pose=tuple(demo.eef_poses[0]),
        gripper=float(demo.actions[0, 7]),
        rule=AdaptationRule(kind=AdaptationKind.START_POSE, text="robot start"),
    )
    return Annotation.build(
        task=demo.task,
        num_steps=len(demo),
        key_poses=[start, *keys],
        description=description,
        provenance=Provenance(
            annotator=annotator,
            source_file=source.file,
            source_demo=source.index,
            prompt_version=SPEC_VERSION,
            created_at=datetime.now(UTC).isoformat(),
            options=options or {},
        ),
    )


def oneactplay_annotation(demo: Demo, source: SourceRef) -> Annotation:
    """One ACT Play's hand-labelled anchor points as an annotation of ``demo``."""
    keys: list[KeyPose] = []
    for mark in expert_spec(demo.task).anchors:
        try:
            t = resolve(mark, demo)
        except AnnotationError:
            if mark.optional:
                continue
            raise
        if t <= (keys[-1].timestep if keys else 0):
            continue  # e.g. a release on the last step: one key pose per timestep
        keys.append(_key_pose(demo, t, mark, "hand anchor"))
    return _hand_annotation(
        demo, source, "oneactplay", "One ACT Play hand-labelled anchor points.", keys
    )


OFFSETS = "subtask_term_offset_range"
"""The option of a MimicGen annotation: per subtask, the range of steps its end moves by in
each attempt, or ``None`` for the end of the demo, which stays."""


def mimicgen_annotation(demo: Demo, source: SourceRef) -> Annotation:
    """MimicGen's subtask spec on ``demo``: each subtask's end, following its object."""
    marks = expert_spec(demo.task).subtask_ends
    keys = [_key_pose(demo, resolve(mark, demo), mark, "subtask end") for mark in marks]
    offsets: list[JsonValue] = [
        None if m.event is Event.END else list(m.offset_range) for m in marks
    ]
    return _hand_annotation(
        demo, source, "mimicgen", "MimicGen hand subtask spec.", keys, {OFFSETS: offsets}
    )


class OneActPlayAnnotator(Annotator):
    """The One ACT Play baseline: the task's hand-labelled anchors, the same every time."""

    name = "oneactplay"

    def annotate(self, demo: Demo, source: SourceRef, rng: np.random.Generator) -> Annotation:
        """The hand anchors of ``demo``'s task placed on ``demo`` (``rng`` is unused)."""
        return oneactplay_annotation(demo, source)


class MimicGenAnnotator(Annotator):
    """The MimicGen baseline: the task's hand subtask spec, the same every time."""

    name = "mimicgen"

    def annotate(self, demo: Demo, source: SourceRef, rng: np.random.Generator) -> Annotation:
        """The subtask ends of ``demo``'s task placed on ``demo`` (``rng`` is unused)."""
        return mimicgen_annotation(demo, source)


def oneactplay_annotator(context: AnnotatorContext, rng: np.random.Generator) -> Annotator:
    """The registry's factory of the One ACT Play baseline."""
    return OneActPlayAnnotator()


def mimicgen_annotator(context: AnnotatorContext, rng: np.random.Generator) -> Annotator:
    """The registry's factory of the MimicGen baseline."""
    return MimicGenAnnotator()
