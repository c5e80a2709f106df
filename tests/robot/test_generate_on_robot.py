"""``demoforge generate --robot`` end to end, on the simulated STAND-IN robot.

The set-up file names ``driver: simulated``: a kinematic robot whose cameras show rendered
scenes of the pick-place task, one per operator reset, with their segmentation standing in
for the detector (``masks: recorded``). The operator is the terminal's, fed from stdin: an
empty line when the scene is ready, y or n for the verdict, q to stop. Perception poses the
green block against the reference render of the source demo's scene (the source demo is
the simulator's, so its block pose is the true centre; the reference cloud's centre sits a
few millimetres off it, which moves the plan by as much).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from clitools import assert_one_error_line, run_cli
from demoforge.core import Pose, Scene
from demoforge.data import sources
from demoforge.data.hdf5_layout import dataset_summary
from demoforge.generate.store import RunStore
from demoforge.perception.sim.blocks import RigConfig, render_block_scenes

os.environ.setdefault("MUJOCO_GL", "egl")

TASK = "pick-place"
RIG = RigConfig(width=160, height=120, distance=0.6)
VERDICT_PROMPT = "Did the robot succeed?"


def _moved(scene: Scene, x: float, y: float, yaw_deg: float) -> Scene:
    """``scene`` with the green block at (x, y) on the table, turned by ``yaw_deg``."""
    block = scene.object_poses["green_block"]
    turned = Pose(np.array([x, y, block.position[2]]), Rotation.from_euler("z", yaw_deg, True))
    return Scene(scene.task, {**scene.object_poses, "green_block": turned}, scene.params)


@pytest.fixture(scope="module")
def setup_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A source demo, its reference render, three new scenes and the set-up file naming them."""
    pytest.importorskip("pybullet")
    from demoforge.perception.rgbd_folder import write_rgbd_folder

    root = tmp_path_factory.mktemp("robot")
    demo = next(sources.record_expert_demos(TASK, 1, 0))
    assert demo.success
    sources.write_source_dataset(root / "source.hdf5", TASK, [demo], 0)
    write_rgbd_folder(root / "reference", render_block_scenes(TASK, [demo.scene], rig=RIG).episode)
    scenes = [
        _moved(demo.scene, -0.10, -0.12, 20.0),  # A: a small move
        _moved(demo.scene, -0.27, -0.12, 0.0),  # B: beyond the robot's box (x >= -0.2)
        _moved(demo.scene, -0.12, -0.05, -15.0),  # C: another small move
    ]
    write_rgbd_folder(root / "scenes", render_block_scenes(TASK, scenes, rig=RIG).episode)
    goal = demo.scene.object_poses["goal_region"].position
    setup = {
        "driver": "simulated",
        "home": demo.eef_poses[0].tolist(),
        "control_period": 0.04,
        # the simulated expert moves up to 5 cm per 40 ms step; the box is tighter than the
        # task's workspace, so a plan can pass the task's checks and still be refused here
        "limits": {
            "workspace": {"low": [-0.2, -0.25, 0.0], "high": [0.25, 0.25, 0.4]},
            "max_linear_speed": 1.7,
            "max_angular_speed": 2.5,
            "max_step": 0.08,
            "max_rotation_step": 0.45,
        },
        "simulated": {"scenes": "scenes"},
        "perception": {
            "reference": "reference",
            "objects": {"green_block": "green_block"},  # recorded masks are named by object
            "fixed": {"goal_region": goal.tolist()},
            "masks": "recorded",
        },
    }
    path = root / "setup.yaml"
    path.write_text(yaml.safe_dump(setup), encoding="utf-8")
    return path


def _generate(setup: Path, out: Path, answers: str, *extra: str) -> tuple[int, str, str]:
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-m", "demoforge", "generate", "--task", TASK]
        + ["--source", str(setup.parent / "source.hdf5"), "--num-demos", "2"]
        + ["--out", str(out), "--robot", str(setup), *extra],
        input=answers,
        capture_output=True,
        text=True,
        timeout=300,
    )
    return result.returncode, result.stdout, result.stderr


def test_generate_on_the_simulated_robot_judges_refuses_aborts_and_resumes(
    setup_file: Path, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    # A: ready, success; B: ready (its plan is refused: no verdict asked); C: ready, failure;
    # then the operator quits at the next reset
    code, stdout, stderr = _generate(setup_file, out, "\ny\n\n\nn\nq\n")
    assert code == 2, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    assert "the operator stopped the run after 3 attempts; continue it with --resume" in lines[0]
    assert "kept 1 of 2 demos" in lines[0]
    assert stdout.count(VERDICT_PROMPT) == 2  # the refused plan never ran, so was never judged
    records = RunStore(out).records()
    assert [r.success for r in records] == [True, False, False]
    assert records[1].failure is not None
    assert records[1].failure.startswith("unsafe: plan refused before moving: step ")
    assert "outside the workspace" in records[1].failure
    assert records[2].failure == "rollout did not succeed"
    assert dataset_summary(out / "demos.hdf5").n_demos == 1  # what was kept is saved

    # the resumed session's robot shows its scenes from the first again: A, judged a success
    code, stdout, stderr = _generate(setup_file, out, "\ny\n", "--resume")
    assert code == 0, stderr
    assert "2 demos in" in stdout
    records = RunStore(out).records()
    assert [r.attempt for r in records] == [0, 1, 2, 3] and records[3].success
    assert dataset_summary(out / "demos.hdf5").n_demos == 2


def test_a_robot_run_refuses_parallel_workers(setup_file: Path, tmp_path: Path) -> None:
    source = setup_file.parent / "source.hdf5"
    common = ["generate", "--task", TASK, "--source", source, "-n", "1", "--robot", setup_file]
    for extra in (["--workers", "2"], ["--backend", "ray"]):
        result = run_cli(*common, "--out", tmp_path / "x", *extra)
        assert_one_error_line(result, "--robot rolls out on one robot, one attempt at a time")
    assert not (tmp_path / "x").exists()


def test_a_set_up_naming_an_object_the_task_lacks_is_one_error(
    setup_file: Path, tmp_path: Path
) -> None:
    setup = yaml.safe_load(setup_file.read_text())
    setup["perception"]["objects"] = {"red_block": "red cube"}
    setup["perception"]["reference"] = str(setup_file.parent / "reference")
    setup["simulated"]["scenes"] = str(setup_file.parent / "scenes")
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(setup), encoding="utf-8")
    source = setup_file.parent / "source.hdf5"
    result = run_cli(
        "generate", "--task", TASK, "--source", source, "-n", "1", "--out", tmp_path / "run",
        "--robot", bad,
    )  # fmt: skip
    assert_one_error_line(result, "perception names ['red_block'], which task 'pick-place'")
