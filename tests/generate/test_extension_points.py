"""A new annotator and a new task, each registered in one place, and `generate` runs with them.

Nothing else is edited: the toy task is a stack variant defined here (its env class, its
spec, registered once), the toy annotator a factory here (registered once).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from demoforge.annotate import registry as annotators
from demoforge.annotate.base import Annotator, SourceRef
from demoforge.annotate.keyframes import FrameReason, gripper_events
from demoforge.annotate.registry import AnnotatorContext, AnnotatorEntry, register_annotator
from demoforge.core.annotation import (
    AdaptationKind,
    AdaptationRule,
    Annotation,
    KeyPose,
    Provenance,
)
from demoforge.core.demo import Demo
from demoforge.data.sources import record_expert_demos, write_source_dataset
from demoforge.envs import registry as envs_registry
from demoforge.envs.blocks.tasks import StackEnv
from demoforge.envs.registry import register_task, task_spec
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate

TOY_TASK = dataclasses.replace(
    task_spec("stack"),
    name="toy-stack",
    description="Stack the green block on the blue one (a task registered by a test).",
    entry_point=f"{__name__}:ToyStackEnv",
)


class ToyStackEnv(StackEnv):
    """The stack world under another task name."""

    spec = TOY_TASK


class GripperEventAnnotator(Annotator):
    """Key poses at the start, at every gripper event and at the end: a grasp follows the
    block under the hand, a release and the end follow the goal."""

    name = "gripper-events"

    def annotate(self, demo: Demo, source: SourceRef, rng: np.random.Generator) -> Annotation:
        start = KeyPose(timestep=0, pose=tuple(demo.eef_poses[0]),
                        gripper=float(demo.actions[0, 7]),
                        rule=AdaptationRule(kind=AdaptationKind.START_POSE))  # fmt: skip
        ends = [(e.timestep, e.reason) for e in gripper_events(demo.actions[:, 7])]
        if ends[-1][0] < len(demo) - 1:
            ends.append((len(demo) - 1, FrameReason.GRIPPER_OPENS))
        keys = [start]
        for t, reason in ends:
            blocks = ("blue_block", "green_block")
            here = demo.eef_poses[t, :3]
            held = min(blocks, key=lambda n: np.linalg.norm(demo.object_poses[n][t, :3] - here))
            name = held if reason is FrameReason.GRIPPER_CLOSES else "goal_region"
            keys.append(
                KeyPose(timestep=t, pose=tuple(demo.eef_poses[t]),
                        gripper=float(demo.actions[t, 7]), objects=(name,),
                        rule=AdaptationRule(kind=AdaptationKind.FOLLOW_OBJECT, object=name))
            )  # fmt: skip
        provenance = Provenance(
            annotator=self.name, source_file=source.file, source_demo=source.index,
            created_at="2026-01-01T00:00:00",
        )  # fmt: skip
        return Annotation.build(
            task=demo.task, num_steps=len(demo), key_poses=keys, provenance=provenance
        )


def _gripper_events(context: AnnotatorContext, rng: np.random.Generator) -> Annotator:
    return GripperEventAnnotator()


@pytest.fixture(autouse=True)
def _registries_restored(monkeypatch: pytest.MonkeyPatch) -> None:
    """What a test registers is gone after it."""
    monkeypatch.setattr(envs_registry, "TASKS", dict(envs_registry.TASKS))
    monkeypatch.setattr(annotators, "_ANNOTATORS", dict(annotators._ANNOTATORS))


def test_generate_runs_a_toy_task_with_a_toy_annotator(tmp_path: Path) -> None:
    register_task(TOY_TASK)
    register_annotator(
        AnnotatorEntry("gripper-events", _gripper_events, True, "a test's toy annotator")
    )
    source = tmp_path / "toy.hdf5"
    write_source_dataset(source, "toy-stack", record_expert_demos("toy-stack", 1, 0), 0)
    out = tmp_path / "run"
    result = generate(
        GenerateConfig(task="toy-stack", source=source, out=out, num_demos=3,
                       annotator="gripper-events", max_attempts=30)
    )  # fmt: skip
    assert result.complete, result.message
    assert result.stats["successes"] == 3 and result.stats["task"] == "toy-stack"
    annotations = list((out / "annotations").glob("*.json"))
    assert annotations and all("gripper-events" in p.read_text() for p in annotations)
