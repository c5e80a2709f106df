"""The task registry: static specs listed without importing a simulator, envs made lazily.

A task is one :class:`~demoforge.envs.base.TaskSpec`: its env, its scripted expert and its
hand spec for the baselines. The built-in tasks are listed here; a task from another package
registers through the ``demoforge.tasks`` entry-point group (see :mod:`demoforge.plugins`),
by :func:`register_task`, or is named where a task is asked for as ``package.module:Name``
(a ``TaskSpec``, or a ``TaskEnv`` class with one as its ``spec`` attribute).
"""

from __future__ import annotations

import importlib.util
from dataclasses import replace
from typing import Any

from demoforge.core.hand_spec import ExpertSpec
from demoforge.envs.base import TaskEnv, TaskSpec, Workspace
from demoforge.envs.hand_specs import COFFEE, KITCHEN, MUG_CLEANUP, PICK_PLACE, STACK
from demoforge.envs.robosuite_tasks.arms import ARMS
from demoforge.errors import DemoforgeError, UnknownTaskError
from demoforge.plugins import PluginError, load_object, load_plugins

_BLOCK_WORKSPACE = Workspace(low=(-0.35, -0.3, 0.0), high=(0.3, 0.3, 0.45))
_BLOCKS = "demoforge.envs.blocks.tasks"
_BLOCK_CAMERAS = ("overview", "workspace")  # envs.blocks.world.CAMERAS, without pybullet
_SUITE_WORKSPACE = Workspace(low=(-0.4, -0.45, 0.8), high=(0.35, 0.45, 1.35))
_SUITE = "demoforge.envs.robosuite_tasks"
_SUITE_CONTROL_PERIOD = 0.05  # [s] MimicGen's 20 Hz (robosuite's default control_freq)
_EXPERTS = "demoforge.envs.experts"
_BLOCK_EXPERT = f"{_EXPERTS}.blocks:block_expert"


def _suite_specs(
    name: str,
    description: str,
    objects: tuple[str, ...],
    budget: int,
    entry: str,
    hand_spec: ExpertSpec,
) -> tuple[TaskSpec, TaskSpec]:
    """A robosuite task's two initial distributions: ``name`` (d0) and ``name-d1``.

    ``entry`` is ``"module:Class"`` of the d0 env, relative to the robosuite task package; the
    d1 env is ``ClassD1`` beside it. Both share the expert ``module_expert`` of
    ``demoforge.envs.experts.module`` and the hand spec.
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
        expert=f"{_EXPERTS}.{module}:{module}_expert",
        hand_spec=hand_spec,
        arms=ARMS,
        control_period=_SUITE_CONTROL_PERIOD,
    )
    d1 = replace(
        d0,
        name=f"{name}-d1",
        entry_point=f"{_SUITE}.{module}:{cls}D1",
        notes="d1: fixtures move and turn too, objects over wider ranges, yaw included.",
        extra={"distribution": "d1"},
    )
    return d0, d1


_STACK = TaskSpec(
    name="stack",
    description="Place the two blocks in the highlighted region, stacking the green block on "
    "top of the blue block.",
    object_names=("blue_block", "green_block", "goal_region"),
    step_budget=300,
    workspace=_BLOCK_WORKSPACE,
    entry_point=f"{_BLOCKS}:StackEnv",
    cameras=_BLOCK_CAMERAS,
    expert=_BLOCK_EXPERT,
    hand_spec=STACK,  # written for the usual order: a hand spec cannot see a flip
    role_swap=("blue_block", "green_block"),  # stack-flipped's bottom and top
)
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
            cameras=_BLOCK_CAMERAS,
            notes="The goal region may float up to 20 cm above the table, as in panda-gym.",
            expert=_BLOCK_EXPERT,
            hand_spec=PICK_PLACE,
        ),
        _STACK,
        replace(
            _STACK,
            name="stack-flipped",
            description="Place the two blocks in the highlighted region, stacking them on top "
            "of each other.",
            entry_point=f"{_BLOCKS}:StackFlippedEnv",
            notes="In half of the episodes the goal ghosts swap colours and the order flips; "
            "only the image shows it.",
        ),
        replace(
            _STACK,
            name="stack-walking",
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
            COFFEE,
        ),
        *_suite_specs(
            "mug-cleanup",
            "Open the drawer, pick up the mug, place it in the drawer, then close the drawer.",
            ("mug", "cabinet", "drawer", "drawer_handle"),
            500,
            "mug_cleanup:MugCleanup",
            MUG_CLEANUP,
        ),
        *_suite_specs(
            "kitchen",
            "Turn on the stove, place the pot on the stove, add the bread to the pot, move the "
            "pot from the stove to the serving area, then turn off the stove.",
            ("pot", "bread", "stove", "button", "serving_region"),
            900,
            "kitchen:Kitchen",
            KITCHEN,
        ),
    )
}


def register_task(spec: TaskSpec) -> TaskSpec:
    """Add ``spec`` to the registry (the same spec again is a no-op; another of its name is not)."""
    known = TASKS.get(spec.name)
    if known is not None and known != spec:
        raise DemoforgeError(f"a different task named {spec.name!r} is registered already")
    TASKS[spec.name] = spec
    return spec


def task_spec(name: str) -> TaskSpec:
    """The spec of task ``name`` (or ``package.module:Name``); an unknown name lists the known."""
    if ":" in name:
        return _import_task(name)
    if name not in TASKS:
        _register_plugins()
    try:
        return TASKS[name]
    except KeyError:
        raise UnknownTaskError(name, TASKS) from None


def task_names() -> list[str]:
    """Every task: the built-in ones, then those of installed plugins."""
    _register_plugins()
    return list(TASKS)


def _register_plugins() -> None:
    """Register the tasks of the ``demoforge.tasks`` entry points (once)."""
    for where, found in load_plugins("tasks"):
        spec = found if isinstance(found, TaskSpec) else getattr(found, "spec", None)
        if not isinstance(spec, TaskSpec):
            raise PluginError(f"{where} is not a TaskSpec or a TaskEnv class with a `spec`")
        register_task(spec)


def _import_task(target: str) -> TaskSpec:
    """The task ``package.module:Name`` names: a ``TaskSpec``, or a ``TaskEnv`` class with one."""
    found = load_object(target, "task")
    if isinstance(found, TaskSpec):
        return register_task(found)
    spec = getattr(found, "spec", None)
    if isinstance(found, type) and isinstance(spec, TaskSpec):
        return register_task(spec)
    raise DemoforgeError(
        f"{target} is neither a TaskSpec nor a TaskEnv class with a TaskSpec as its `spec`; "
        "see demoforge.envs.checker for what a task needs"
    )


# How to install each simulator a task may need (pybullet comes with the package).
SIMULATOR_INSTALL = {"robosuite": "bash scripts/install-robosuite.sh"}


def simulator_installed(spec: TaskSpec) -> bool:
    """Whether the simulator of ``spec`` can be imported (checked without importing it)."""
    return importlib.util.find_spec(spec.simulator) is not None


def camera_options(cameras: tuple[str, ...]) -> dict[str, Any]:
    """The :func:`make_env` options that draw ``cameras`` in every observation.

    None for the overview alone, which every task draws by default: a task whose env takes
    no ``cameras`` (it has that one camera alone) is built as always.
    """
    return {} if cameras == ("overview",) else {"cameras": cameras}


def make_env(task: str | TaskSpec, *, arm: str | None = None, **kwargs: Any) -> TaskEnv:
    """Build the env of ``task`` (a name or a spec; imports its simulator now).

    ``arm``: one of ``spec.arms`` (default: the first, the task's own).
    """
    spec = task if isinstance(task, TaskSpec) else task_spec(task)
    if spec.check_arm(arm) != spec.arms[0]:
        kwargs["robot"] = arm
    env_class = load_object(spec.entry_point, f"the env of task {spec.name!r}")
    env: TaskEnv = env_class(**kwargs)
    return env
