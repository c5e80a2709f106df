"""Scripted experts that record human-looking source demos."""

from __future__ import annotations

import numpy as np

from demoforge.core import Observation, Scene
from demoforge.envs.experts.blocks import block_expert
from demoforge.envs.experts.motion import HumanStyle, ScriptedExpert, Segment
from demoforge.envs.registry import task_spec
from demoforge.errors import DemoforgeError
from demoforge.plugins import load_object


def make_expert(scene: Scene, first_obs: Observation, rng: np.random.Generator) -> ScriptedExpert:
    """The scripted expert of ``scene``'s task (its ``TaskSpec.expert``, imported now)."""
    spec = task_spec(scene.task)
    if spec.expert is None:
        raise DemoforgeError(
            f"task {scene.task!r} has no scripted expert (TaskSpec.expert): record its source "
            "demo from a trajectory file (--from-trajectory) or from RGB-D (--from-rgbd)"
        )
    expert = load_object(spec.expert, f"the expert of task {spec.name!r}")
    made: ScriptedExpert = expert(scene, first_obs, rng)
    return made


__all__ = ["HumanStyle", "ScriptedExpert", "Segment", "block_expert", "make_expert"]
