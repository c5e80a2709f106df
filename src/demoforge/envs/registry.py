"""The task registry: static specs listed without importing a simulator, envs made lazily."""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import replace
from typing import Any

from demoforge.envs.base import TaskEnv, TaskSpec, Workspace
from demoforge.errors import UnknownTaskError

_BLOCK_WORKSPACE = Workspace(low=(-0.35, -0.3, 0.0), high=(0.3, 0.3, 0.45))
_BLOCKS = "demoforge.envs.blocks.tasks"
_SUITE_WORKSPACE = Workspace(low=(-0.4, -0.45, 0.8), high=(0.35, 0.45, 1.35))
_SUITE = "demoforge.envs.robosuite_tasks"


def _suite_specs(
    name: str, description: str, objects: tuple[str, ...], budget: int, entry: str
) -> tuple[TaskSpec, TaskSpec]:
    """A robosuite task's two initial distributions: ``name`` (d0) and ``name-d1``.

    ``entry`` is ``"module:Class"`` of the d0 env, relative to the robosuite task package; the
    d1 env is ``ClassD1`` beside it.
    """
    module, cls = entry.split(":")
    d0 = TaskSpec(
        name=name,
        description=description,
        object_names=objects,
        step_budget=budget,
        workspace=_SUITE_WORKSPACE,
        entry_point=f"{_SUITE}.{module}:{cls}",
        simulator="robosuite",
        notes="d0: fixtures fixed, small object ranges.",
        extra={"distribution": "d0"},
    )
    d1 = replace(
        d0,
        name=f"{name}-d1",
        entry_point=f"{_SUITE}.{module}:{cls}D1",
        notes="d1: fixtures move and turn too, objects over wider ranges, yaw included.",
        extra={"distribution": "d1"},
    )
    return d0, d1


TASKS: dict[str, TaskSpec] = {
    spec.name: spec
    for spec in (
        TaskSpec(
            name="pick-place",
            description="Pick up the green block and place it in the blue highlighted region.",
            object_names=("green_block", "goal_region"),
            step_budget=150,
            workspace=_BLOCK_WORKSPACE,
            entry_point=f"{_BLOCKS}:PickPlaceEnv",
            notes="The goal region may float up to 20 cm above the table, as in panda-gym.",
        ),
        TaskSpec(
            name="stack",
            description="Place the two blocks in the highlighted region, stacking the green "
            "block on top of the blue block.",
            object_names=("blue_block", "green_block", "goal_region"),
            step_budget=300,
            workspace=_BLOCK_WORKSPACE,
            entry_point=f"{_BLOCKS}:StackEnv",
        ),
        TaskSpec(
            name="stack-flipped",
            description="Place the two blocks in the highlighted region, stacking them on top "
            "of each other.",
            object_names=("blue_block", "green_block", "goal_region"),
            step_budget=300,
            workspace=_BLOCK_WORKSPACE,
            entry_point=f"{_BLOCKS}:StackFlippedEnv",
            notes="In half of the episodes the goal ghosts swap colours and the order flips; "
            "only the image shows it.",
        ),
        TaskSpec(
            name="stack-walking",
            description="Place the two blocks in the highlighted region, stacking the green "
            "block on top of the blue block.",
            object_names=("blue_block", "green_block", "goal_region"),
            step_budget=300,
            workspace=_BLOCK_WORKSPACE,
            entry_point=f"{_BLOCKS}:StackWalkingEnv",
            notes="Blocks on the ground take a random 0.4 mm step every physics step (2 ms) until "
            "picked up.",
        ),
        *_suite_specs(
            "coffee",
            "Pick up the coffee pod, place it into the coffee machine, and close the coffee "
            "machine lid.",
            ("coffee_pod", "coffee_machine", "pod_holder", "lid"),
            300,
            "coffee:Coffee",
        ),
        *_suite_specs(
            "mug-cleanup",
            "Open the drawer, pick up the mug, place it in the drawer, then close the drawer.",
            ("mug", "cabinet", "drawer", "drawer_handle"),
            500,
            "mug_cleanup:MugCleanup",
        ),
        *_suite_specs(
            "kitchen",
            "Turn on the stove, place the pot on the stove, add the bread to the pot, move the "
            "pot from the stove to the serving area, then turn off the stove.",
            ("pot", "bread", "stove", "button", "serving_region"),
            900,
            "kitchen:Kitchen",
        ),
    )
}


def task_spec(name: str) -> TaskSpec:
    """The spec of task ``name``; an unknown name lists the known ones."""
    try:
        return TASKS[name]
    except KeyError:
        raise UnknownTaskError(name, TASKS) from None


# How to install each simulator a task may need (pybullet comes with the package).
SIMULATOR_INSTALL = {"robosuite": "bash scripts/install-robosuite.sh"}


def simulator_installed(spec: TaskSpec) -> bool:
    """Whether the simulator of ``spec`` can be imported (checked without importing it)."""
    return importlib.util.find_spec(spec.simulator) is not None


def make_env(name: str, **kwargs: Any) -> TaskEnv:
    """Build the env of task ``name`` (imports its simulator now)."""
    spec = task_spec(name)
    module_name, class_name = spec.entry_point.split(":")
    env_class = getattr(importlib.import_module(module_name), class_name)
    env: TaskEnv = env_class(**kwargs)
    return env
