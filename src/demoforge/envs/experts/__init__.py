"""Scripted experts that record human-looking source demos."""

from __future__ import annotations

import importlib

import numpy as np

from demoforge.core import Observation, Scene
from demoforge.envs.experts.blocks import block_expert
from demoforge.envs.experts.motion import HumanStyle, ScriptedExpert, Segment

# The robosuite tasks' experts, imported only when asked (they import the task models).
_SUITE_EXPERTS = {
    "coffee": "coffee:coffee_expert",
    "mug-cleanup": "mug_cleanup:mug_cleanup_expert",
    "kitchen": "kitchen:kitchen_expert",
}


def make_expert(scene: Scene, first_obs: Observation, rng: np.random.Generator) -> ScriptedExpert:
    """The scripted expert of ``scene``'s task (a robosuite task's d0 and d1 share one)."""
    entry = _SUITE_EXPERTS.get(scene.task.removesuffix("-d1"))
    if entry is None:
        return block_expert(scene, first_obs, rng)
    module, function = entry.split(":")
    expert = getattr(importlib.import_module(f"demoforge.envs.experts.{module}"), function)
    made: ScriptedExpert = expert(scene, first_obs, rng)
    return made


__all__ = ["HumanStyle", "ScriptedExpert", "Segment", "block_expert", "make_expert"]
