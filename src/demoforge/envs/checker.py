"""Check a task the way demoforge will use it, in the spirit of Gymnasium's ``check_env``.

:func:`check_task` reads the task's :class:`~demoforge.envs.base.TaskSpec`, builds its env
and exercises what generation relies on: a seeded reset is reproducible, every declared
object is observed, a stored scene is restored exactly, a step takes an absolute EE goal,
success is a plain bool, and the expert and hand spec the spec names exist. Every problem is
collected, so a task's author learns at once what is missing::

    demoforge check-task my_pkg.tasks:MY_TASK
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from demoforge.core import Observation
from demoforge.envs.base import TaskEnv, TaskSpec
from demoforge.envs.registry import make_env, task_spec
from demoforge.errors import DemoforgeError

TOLERANCE = 1e-6  # [m] a restored scene's object positions
PROTOCOL = ("reset", "reset_to", "step", "is_success", "success_report", "render", "close")
CHECKED = "spec, expert, hand spec, env methods, reset, reset_to, step, success"  # in words


class TaskCheckError(DemoforgeError):
    """A task that does not do what demoforge needs; the message lists every problem."""


@dataclass
class _Findings:
    task: str
    problems: list[str] = field(default_factory=list)

    def check(self, ok: bool, problem: str) -> bool:
        if not ok:
            self.problems.append(problem)
        return ok

    def attempt(self, what: str, action: Callable[[], object]) -> object | None:
        try:
            return action()
        except Exception as exc:  # the author needs to see any failure, not just ours
            self.problems.append(f"{what} raised {type(exc).__name__}: {exc}")
            return None


def _importable(target: str) -> bool:
    module, _, name = target.partition(":")
    try:
        return hasattr(importlib.import_module(module), name)
    except ImportError:
        return False


def _check_spec(spec: TaskSpec, found: _Findings) -> None:
    found.check(bool(spec.description.strip()), "spec.description is empty (the LLM reads it)")
    found.check(bool(spec.object_names), "spec.object_names is empty: what does the task move?")
    found.check(spec.step_budget > 0, f"spec.step_budget must be positive, is {spec.step_budget}")
    found.check(
        _importable(spec.entry_point), f"spec.entry_point {spec.entry_point!r} is not importable"
    )
    if spec.expert is not None:
        found.check(_importable(spec.expert), f"spec.expert {spec.expert!r} is not importable")
    if spec.hand_spec is not None:
        marks = (*spec.hand_spec.subtask_ends, *spec.hand_spec.anchors)
        unknown = sorted({m.object for m in marks} - set(spec.object_names))
        found.check(not unknown, f"spec.hand_spec names objects the task lacks: {unknown}")


def _check_observation(obs: object, spec: TaskSpec, when: str, found: _Findings) -> bool:
    if not found.check(isinstance(obs, Observation), f"{when} returned {type(obs).__name__}, "
                       "not an Observation"):  # fmt: skip
        return False
    assert isinstance(obs, Observation)
    missing = [n for n in spec.object_names if n not in obs.object_poses]
    found.check(not missing, f"{when}: the observation lacks objects {missing}")
    pose = obs.eef_pose.as_pos_quat()
    found.check(bool(np.all(np.isfinite(pose))), f"{when}: the EE pose is not finite")
    found.check(
        spec.workspace.contains(pose[:3], margin=0.05),
        f"{when}: the EE at {np.round(pose[:3], 3).tolist()} is outside spec.workspace",
    )
    found.check(bool(np.isfinite(obs.gripper_width)), f"{when}: the gripper width is not finite")
    return True


def _check_env(env: TaskEnv, spec: TaskSpec, found: _Findings) -> None:
    found.check(
        env.spec.name == spec.name, f"the env's spec is {env.spec.name!r}, not {spec.name!r}"
    )
    first = found.attempt("reset(seed=0)", lambda: env.reset(0))
    if first is None or not _check_observation(first, spec, "reset(seed=0)", found):
        return
    assert isinstance(first, Observation)
    scene = env.scene
    found.check(scene.task == spec.name, f"the scene's task is {scene.task!r}, not {spec.name!r}")
    again = found.attempt("a second reset(seed=0)", lambda: env.reset(0))
    if isinstance(again, Observation):
        moved = [
            n for n in spec.object_names
            if n in again.object_poses and n in first.object_poses
            and not np.allclose(again.object_poses[n].position,
                                first.object_poses[n].position, atol=TOLERANCE)
        ]  # fmt: skip
        found.check(not moved, f"reset(seed=0) is not reproducible: {moved} moved")
    restored = found.attempt("reset_to(scene)", lambda: env.reset_to(scene))
    if isinstance(restored, Observation):
        off = [
            n for n in spec.object_names
            if n in restored.object_poses
            and not np.allclose(restored.object_poses[n].position,
                                scene.object_poses[n].position, atol=TOLERANCE)
        ]  # fmt: skip
        found.check(not off, f"reset_to(scene) does not restore {off}")
    hold = np.concatenate([first.eef_pose.as_pos_quat(), [-1.0]])
    stepped = found.attempt("step(the EE's own pose, gripper open)", lambda: env.step(hold))
    if stepped is not None:
        _check_observation(stepped, spec, "step()", found)
    success = found.attempt("is_success()", env.is_success)
    found.check(isinstance(success, bool | np.bool_), "is_success() must return a bool")
    report = found.attempt("success_report()", env.success_report)
    found.check(isinstance(report, dict), "success_report() must return a dict of bools")


def check_task(task: str | TaskSpec, *, build: bool = True) -> TaskSpec:
    """Check ``task`` (a name, ``package.module:Name``, or a spec); raise :class:`TaskCheckError`.

    ``build=False`` checks the spec alone, without starting its simulator.
    """
    spec = task if isinstance(task, TaskSpec) else task_spec(task)
    found = _Findings(spec.name)
    _check_spec(spec, found)
    if build and not found.problems:
        env = found.attempt("building the env", lambda: make_env(spec))
        lacking = [m for m in PROTOCOL if not callable(getattr(type(env), m, None))]
        if env is not None and lacking:
            found.problems.append(f"{spec.entry_point} lacks the TaskEnv methods {lacking}")
        elif env is not None:
            try:
                _check_env(cast(TaskEnv, env), spec, found)
            finally:
                cast(TaskEnv, env).close()
    if found.problems:  # one line, as every error of the command line is
        raise TaskCheckError(f"task {spec.name!r} is not ready: {'; '.join(found.problems)}")
    return spec
