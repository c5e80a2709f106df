"""The robosuite tasks on other arms: one tool frame for all, the arm stored with the data."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from clitools import assert_one_error_line, run_cli

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("robosuite") is None, reason="robosuite is not installed"
)


def test_the_panda_is_the_reference_tool_frame() -> None:
    """The Panda's tool frame is its grip site, bit for bit; the constant is its measurement."""
    from demoforge.envs import make_env
    from demoforge.envs.robosuite_tasks.arms import PANDA_PAD_DEPTH, _pad_depth

    env = make_env("coffee", render_on_reset=False)
    try:
        env.reset(0)
        assert env.tool.tool_offset == 0.0
        assert _pad_depth(env._robot, env.sim) == pytest.approx(PANDA_PAD_DEPTH, abs=1e-6)
    finally:
        env.close()


def test_an_unknown_arm_gets_a_suggestion(tmp_path: Path) -> None:
    result = run_cli("record", "--task", "coffee", "--robot-arm", "UR5", "--out", tmp_path / "x")
    assert_one_error_line(result, "does not run on arm 'UR5' (did you mean 'UR5e'?)")
    block = run_cli("record", "--task", "stack", "--robot-arm", "UR5e", "--out", tmp_path / "y")
    assert_one_error_line(block, "task 'stack' does not run on arm 'UR5e'; it runs on Panda")


def test_a_dataset_replays_only_on_the_arm_that_made_it(tmp_path: Path) -> None:
    data = tmp_path / "ur5e.hdf5"
    made = run_cli("record", "--task", "coffee", "--robot-arm", "UR5e", "--out", data)
    assert made.returncode == 0, made.stderr
    assert_one_error_line(
        run_cli("replay", data, "--task", "coffee"), "was recorded on UR5e, not Panda"
    )
    assert run_cli("replay", data, "--task", "coffee", "--robot-arm", "UR5e").returncode in (0, 1)


@pytest.mark.slow
@pytest.mark.parametrize("arm", ["Sawyer", "UR5e"])
def test_a_panda_source_demo_generates_on_another_arm(arm: str, tmp_path: Path) -> None:
    source = tmp_path / "coffee.hdf5"
    assert run_cli("record", "--task", "coffee", "--out", source).returncode == 0
    run = tmp_path / "run"
    made = run_cli("generate", "--task", "coffee", "--source", source, "--num-demos", "3",
                   "--out", run, "--robot-arm", arm, "--max-attempts", "30")  # fmt: skip
    assert made.returncode == 0, made.stderr
    header = json.loads(run_cli("inspect", run / "demos.hdf5", "--json").stdout)
    assert header["demos"] == header["successful"] == 3


def test_every_arm_builds_with_its_tool_frame_pointing_down() -> None:
    """Sawyer too (its model is mended for MuJoCo 3.3); each open gripper has a positive gap."""

    from demoforge.envs import make_env
    from demoforge.envs.robosuite_tasks.arms import ARMS

    for arm in ARMS:
        env = make_env("coffee", arm=arm, render_on_reset=False)
        try:
            first = env.reset(0)
            down = first.eef_pose.rotation.apply([0.0, 0.0, 1.0])
            assert down[2] < -0.95, (arm, down)  # the tool's z points at the table
            assert 0.0 < first.gripper_width < 0.2, (arm, first.gripper_width)
        finally:
            env.close()
