"""Every registered task passes the task checker; a broken task is told what it lacks."""

from __future__ import annotations

import dataclasses

import pytest

from clitools import assert_one_error_line, run_cli
from demoforge.envs.checker import TaskCheckError, check_task
from demoforge.envs.registry import simulator_installed, task_names, task_spec


@pytest.mark.parametrize("name", task_names())
def test_every_registered_task_passes_the_checker(name: str) -> None:
    spec = task_spec(name)
    if not simulator_installed(spec):
        pytest.skip(f"{spec.simulator} is not installed")
    assert check_task(name) == spec


def test_the_checker_lists_every_problem_of_a_spec() -> None:
    broken = dataclasses.replace(
        task_spec("stack"),
        name="broken",
        description=" ",
        entry_point="nowhere.at_all:Env",
        expert="demoforge.envs.experts.blocks:no_such_expert",
    )
    with pytest.raises(TaskCheckError) as raised:
        check_task(broken)
    message = str(raised.value)
    assert "task 'broken' is not ready" in message and "\n" not in message  # one line
    for problem in ("description is empty", "entry_point 'nowhere.at_all:Env' is not importable",
                    "spec.expert"):  # fmt: skip
        assert problem in message


def test_the_checker_catches_an_env_that_does_not_observe_its_objects() -> None:
    extra = dataclasses.replace(
        task_spec("stack"), object_names=("blue_block", "green_block", "goal_region", "lid")
    )
    with pytest.raises(TaskCheckError, match=r"lacks objects \['lid'\]"):
        check_task(extra)


def test_check_task_on_the_command_line_says_a_task_is_ready() -> None:
    """``demoforge check-task`` says so on success (check_task alone prints nothing)."""
    done = run_cli("check-task", "stack")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("task 'stack' is ready: it passes every check")


def test_check_task_on_the_command_line_refuses_in_one_line() -> None:
    done = run_cli("check-task", "demoforge.envs.registry:TASKS")
    assert_one_error_line(done, "is neither a TaskSpec nor a TaskEnv class")
