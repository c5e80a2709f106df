"""Bring your own task: a package installed from a folder declares a task, demoforge runs it.

The package lives in a temporary folder and is installed by pip into another one, which the
commands see on their ``PYTHONPATH``: nothing of demoforge is edited, and its task, annotator
and policy family are found only through the ``demoforge.tasks``, ``demoforge.annotators``
and ``demoforge.policies`` entry-point groups.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

PACKAGE = {
    "pyproject.toml": """
        [build-system]
        requires = ["setuptools>=70"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "demoforge-toy-task"
        version = "0.1"

        [project.entry-points."demoforge.tasks"]
        toy-stack = "toy_task:TOY_STACK"

        [project.entry-points."demoforge.annotators"]
        toy-heuristic = "toy_task:TOY_ANNOTATOR"

        [project.entry-points."demoforge.policies"]
        toy-mlp = "toy_task:TOY_POLICY"

        [tool.setuptools]
        py-modules = ["toy_task"]
    """,
    "toy_task.py": '''
        """A task of another package (the stack world under its own name), an annotator and a
        policy family."""

        import dataclasses

        from demoforge.annotate.heuristic import heuristic_annotator
        from demoforge.annotate.registry import AnnotatorEntry
        from demoforge.envs.blocks.tasks import StackEnv
        from demoforge.envs.registry import task_spec
        from demoforge.policy.families import PolicyFamily
        from demoforge.policy.mlp.config import MLPConfig

        TOY_ANNOTATOR = AnnotatorEntry(
            "toy-heuristic", heuristic_annotator, True, "the heuristic annotator, by a plugin"
        )
        TOY_POLICY = PolicyFamily(
            "toy-mlp", MLPConfig, "demoforge.policy.mlp.model:ChunkMLP", "the MLP, by a plugin"
        )

        TOY_STACK = dataclasses.replace(
            task_spec("stack"),
            name="toy-stack",
            description="Stack the green block on the blue block, in a plugin's task.",
            entry_point="toy_task:ToyStackEnv",
        )


        class ToyStackEnv(StackEnv):
            spec = TOY_STACK
    ''',
}


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder the plugin package is installed into."""
    pytest.importorskip("setuptools")
    source, target = tmp_path_factory.mktemp("toy-package"), tmp_path_factory.mktemp("site")
    for name, text in PACKAGE.items():
        (source / name).write_text(textwrap.dedent(text).lstrip())
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--target", str(target), str(source)],
        check=True, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    return target


def demoforge(site: Path, *args: str | Path) -> subprocess.CompletedProcess[str]:
    """``python -m demoforge ARGS`` (``python -c CODE`` for ``"-c", CODE``) seeing ``site``."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]),
    }
    command = list(args) if args[0] == "-c" else ["-m", "demoforge", *args]
    return subprocess.run(
        [sys.executable, *map(str, command)],
        capture_output=True, text=True, timeout=600, env=env,
    )  # fmt: skip


def test_an_installed_plugin_task_is_listed_recorded_generated_and_replayed(
    site: Path, tmp_path: Path
) -> None:
    listed = demoforge(site, "tasks", "--json")
    assert listed.returncode == 0, listed.stderr
    toy = next(t for t in json.loads(listed.stdout) if t["name"] == "toy-stack")
    assert toy["objects"] == ["blue_block", "green_block", "goal_region"]

    source = tmp_path / "toy.hdf5"
    recorded = demoforge(site, "record", "--task", "toy-stack", "--out", source)
    assert recorded.returncode == 0, recorded.stderr
    run = tmp_path / "run"
    made = demoforge(site, "generate", "--task", "toy-stack", "--source", source,
                     "--num-demos", "2", "--out", run, "--annotator", "toy-heuristic")  # fmt: skip
    assert made.returncode == 0, made.stderr
    replayed = demoforge(site, "replay", run / "demos.hdf5", "--task", "toy-stack", "--json")
    assert replayed.returncode == 0, replayed.stderr
    report = json.loads(replayed.stdout)
    assert report["demos"] == report["replay_successes"] == 2
    assert json.loads((run / "stats.json").read_text())["annotator"] == "toy-heuristic"
    family = demoforge(site, "-c", "from demoforge.policy.families import policy_family; "
                       "print(policy_family('toy-mlp').summary)")  # fmt: skip
    assert family.stdout.strip() == "the MLP, by a plugin", family.stderr


def test_without_the_plugin_the_task_is_unknown(tmp_path: Path) -> None:
    result = demoforge(tmp_path, "record", "--task", "toy-stack", "--out", tmp_path / "x.hdf5")
    assert result.returncode == 2 and "unknown task 'toy-stack'" in result.stderr
