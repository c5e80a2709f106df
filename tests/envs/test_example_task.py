"""examples/robosuite_stack: robosuite's own Stack environment as a plugin task.

Named on the command line as ``robosuite_stack:SPEC`` with the example's folder on
``PYTHONPATH``: nothing of demoforge knows it. The checker passes it, ``record`` makes a
source demo with its scripted motion, and ``generate`` makes successful demos from that.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "robosuite_stack"
pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("robosuite") is None, reason="robosuite is not installed"
)


def run(*args: str | Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    path = os.pathsep.join([str(EXAMPLE), os.environ.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=600,
        env={**os.environ, "PYTHONPATH": path, "MUJOCO_GL": "egl"},
    )  # fmt: skip


def test_robosuite_stack_as_a_plugin_task_generates_successful_demos(tmp_path: Path) -> None:
    checked = run("-c", "from demoforge.envs.checker import check_task; "
                  "print(check_task('robosuite_stack:SPEC').name)", cwd=tmp_path)  # fmt: skip
    assert checked.returncode == 0 and checked.stdout.strip() == "robosuite-stack", checked.stderr
    task = ("--task", "robosuite_stack:SPEC")
    recorded = run("-m", "demoforge", "record", *task, "--out", "source.hdf5", cwd=tmp_path)
    assert recorded.returncode == 0 and "(1 successful)" in recorded.stdout, recorded.stderr
    made = run("-m", "demoforge", "generate", *task, "--source", "source.hdf5",
               "--num-demos", "3", "--out", "run", cwd=tmp_path)  # fmt: skip
    assert made.returncode == 0, made.stderr
    stats = json.loads((tmp_path / "run" / "stats.json").read_text())
    assert stats["task"] == "robosuite-stack" and stats["successes"] == 3
