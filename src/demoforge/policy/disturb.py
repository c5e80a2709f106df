"""Disturbances for evaluation: a task object slid across the table before it is grasped.

The paper's case for the ensemble: a feed-forward plan "cannot respond to disturbances in
the environment". ``demoforge evaluate --disturb D`` moves one loose object of each scene by
``D`` metres in a random horizontal direction at a random step of ``steps``, if the robot has
not touched it yet. Object, direction and step are drawn from the scene seed alone, so every
agent meets the same disturbance on a scene. A direction whose spot is taken (another
object, the fingers, off the workspace) gives way to the next one an eighth of a turn on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Observation
from demoforge.core.seeding import derive_rng
from demoforge.envs.base import Displaceable, TaskEnv
from demoforge.policy.errors import PolicyError

DISTURB_STREAM = 21  # evaluation's scenes come from stream 20 (policy.evaluate.EVAL_STREAM)
TURNS = 8  # directions tried, an eighth of a turn apart, before the disturbance is dropped


@dataclass(frozen=True)
class DisturbConfig:
    """``distance`` [m] an object is moved, at a step drawn uniformly from ``steps``."""

    distance: float
    steps: tuple[int, int] = (5, 20)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.distance) and self.distance > 0):
            raise ValueError(f"DisturbConfig.distance must be positive [m], got {self.distance!r}")
        low, high = self.steps
        if not (0 <= low <= high):
            raise ValueError(f"DisturbConfig.steps must be 0 <= first <= last, got {self.steps}")


@dataclass(frozen=True)
class Disturbance:
    """What happens to one scene: ``name`` slides ``distance`` toward ``angle`` at ``step``."""

    step: int
    name: str
    angle: float  # [rad] from +x, counter-clockwise
    distance: float

    def offset(self, turn: int = 0) -> NDArray[np.float64]:
        """The move [m] in xy, ``turn`` eighths of a turn on from the drawn direction."""
        angle = self.angle + turn * 2 * math.pi / TURNS
        return self.distance * np.array([math.cos(angle), math.sin(angle)])


def draw_disturbance(
    config: DisturbConfig, scene_seed: int, objects: tuple[str, ...]
) -> Disturbance:
    """The disturbance of the scene ``scene_seed``: the same for every agent."""
    if not objects:
        raise PolicyError("this task has no loose objects to disturb")
    rng = derive_rng(scene_seed, DISTURB_STREAM)
    name = objects[int(rng.integers(len(objects)))]
    angle = float(rng.uniform(0.0, 2 * math.pi))
    step = int(rng.integers(config.steps[0], config.steps[1] + 1))
    return Disturbance(step, name, angle, config.distance)


def displaceable(env: TaskEnv) -> Displaceable:
    """``env`` as a :class:`Displaceable`, or a :class:`PolicyError` saying it is not one."""
    if not isinstance(env, Displaceable):
        raise PolicyError(
            f"task {env.spec.name!r} cannot be disturbed: its env cannot move its objects "
            "mid-episode (--disturb is for simulated tasks that can)"
        )
    return env


def apply_disturbance(
    env: Displaceable, disturbance: Disturbance
) -> tuple[Observation | None, dict[str, Any]]:
    """Move the object (trying the next directions if the drawn one is taken).

    Returns the new observation (``None`` if nothing moved) and the episode log's record: what
    was drawn (the same for every agent on the scene) and whether, and by how much, it moved
    (which depends on where the agent has brought the robot by then).
    """
    drawn = {"step": disturbance.step, "object": disturbance.name, "angle": disturbance.angle}
    for turn in range(TURNS):
        offset = disturbance.offset(turn)
        moved = env.displace(disturbance.name, offset)
        if moved is not None:
            return moved, drawn | {"applied": True, "offset": offset.tolist()}
    return None, drawn | {"applied": False}
