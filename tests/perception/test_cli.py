"""``demoforge perceive`` and ``demoforge record --from-rgbd`` as a user runs them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from clitools import assert_one_error_line, run_cli
from demoforge.data.hdf5_layout import dataset_summary, read_demo
from demoforge.perception.frames import RGBDEpisode
from demoforge.perception.rgbd_folder import write_rgbd_folder
from demoforge.perception.sim.blocks import RenderedEpisode, render_block_episode

from .conftest import SMALL_RIG


@pytest.fixture(scope="module")
def mug_folder(mug_episode: RenderedEpisode, tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("rgbd") / "mug"
    episode = mug_episode.episode
    write_rgbd_folder(folder, RGBDEpisode(episode.cameras, episode.frames[:3], "cam0"))
    return folder


def test_perceive_poses_the_mug_and_names_the_object_it_never_saw(mug_folder: Path) -> None:
    # recorded masks: the STAND-IN for the detector, so the poses can be checked
    result = run_cli(
        "perceive",
        "--rgbd",
        mug_folder,
        "--objects",
        "mug, teapot",
        "--masks",
        "recorded",
        "--json",
    )
    assert result.returncode == 1, result.stderr  # teapot was never posed
    report = json.loads(result.stdout)
    assert report["objects"] == ["mug", "teapot"] and report["frames"] == [0, 1, 2]
    assert all(len(row["pose"]) == 7 for row in report["poses"]["mug"])
    assert {row["failure"] for row in report["poses"]["teapot"]} == {"not_detected"}
    assert report["never_posed"] == {
        "teapot": "'teapot' was never posed in 3 frames (not_detected in 3)"
    }
    table = run_cli("perceive", "--rgbd", mug_folder, "--objects", "mug", "--masks", "recorded")
    assert table.returncode == 0, table.stderr
    assert "3/3" in table.stdout


def test_perceive_runs_on_tiny_random_models(
    mug_episode: RenderedEpisode, tiny_model_dirs: tuple[Path, Path], tmp_path: Path
) -> None:
    """The default (model) path end to end on TINY RANDOM weights: plumbing only."""
    episode = mug_episode.episode
    folder = tmp_path / "two"
    write_rgbd_folder(folder, RGBDEpisode(episode.cameras, episode.frames[:2], "cam0"))
    detector, segmenter = tiny_model_dirs
    result = run_cli(
        "perceive",
        "--rgbd",
        folder,
        "--objects",
        "mug",
        "--detector",
        detector,
        "--segmenter",
        segmenter,
        "--box-threshold",
        "0",
        "--json",
    )
    assert result.returncode in (0, 1), result.stderr
    rows = json.loads(result.stdout)["poses"]["mug"]
    assert [row["frame"] for row in rows] == [0, 1]
    assert all("pose" in row or "failure" in row for row in rows)


def test_perceive_errors_are_one_line(mug_folder: Path, tmp_path: Path) -> None:
    assert_one_error_line(run_cli("perceive", "--rgbd", mug_folder), "name the objects (--objects")
    assert_one_error_line(
        run_cli("perceive", "--rgbd", tmp_path / "nowhere", "--objects", "mug"),
        "is not a folder",
    )
    assert_one_error_line(
        run_cli("perceive", "--rgbd", mug_folder, "--objects", "mug", "--masks", "sim"),
        "masks must be one of models, recorded",
    )
    assert_one_error_line(
        run_cli(
            "perceive", "--rgbd", mug_folder, "--objects", "mug", "--detector", tmp_path / "none"
        ),
        "cannot load Grounding DINO from",
    )


@pytest.fixture(scope="module")
def stack_folder(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RenderedEpisode]:
    rendered = render_block_episode("stack", seed=0, every=40, rig=SMALL_RIG)
    folder = tmp_path_factory.mktemp("rgbd") / "stack"
    write_rgbd_folder(folder, rendered.episode)
    return folder, rendered


def test_record_from_rgbd_builds_a_source_demo(
    stack_folder: tuple[Path, RenderedEpisode], tmp_path: Path
) -> None:
    folder, rendered = stack_folder
    scene = tmp_path / "goal.json"
    scene.write_text(json.dumps({"objects": {"goal_region": [0.0, 0.1, 0.0]}}), encoding="utf-8")
    out = tmp_path / "real.hdf5"
    result = run_cli(
        "record",
        "--task",
        "stack",
        "--from-rgbd",
        folder,
        "--scene",
        scene,
        "--masks",
        "recorded",
        "--objects",
        "blue_block=blue_block, green_block=green_block",
        "--out",
        out,
    )  # the recorded masks (a STAND-IN) are named after the task's objects
    assert result.returncode == 0, result.stderr
    assert "1 demo of 5 steps" in result.stdout
    assert dataset_summary(out).env_name == "stack"
    demo = read_demo(out, 0)
    robot = rendered.episode.robot
    assert robot is not None
    np.testing.assert_allclose(demo.eef_poses, robot.eef_poses)
    np.testing.assert_allclose(demo.actions[:-1, :7], robot.eef_poses[1:])
    np.testing.assert_allclose(demo.actions[:, 7], robot.gripper_commands)
    np.testing.assert_allclose(demo.object_poses["goal_region"][:, :3], [[0.0, 0.1, 0.0]] * 5)
    for name in ("blue_block", "green_block"):  # the first frame is the reference: its centre
        start = demo.object_poses[name][0, :3]
        assert np.linalg.norm(start[:2] - rendered.truth[name][0].position[:2]) < 0.01
    assert demo.images["overview"].shape == (5, 120, 160, 3)


def test_record_from_rgbd_without_every_object_is_one_error(
    stack_folder: tuple[Path, RenderedEpisode], tmp_path: Path
) -> None:
    folder, _ = stack_folder
    result = run_cli(
        "record",
        "--task",
        "stack",
        "--from-rgbd",
        folder,
        "--masks",
        "recorded",
        "--objects",
        "blue_block=blue_block, green_block=green_block",
        "--out",
        tmp_path / "x.h5",
    )
    assert_one_error_line(result, "'goal region' was never posed in 5 frames")
    assert not (tmp_path / "x.h5").exists()
    assert_one_error_line(
        run_cli(
            "record",
            "--task",
            "stack",
            "--from-rgbd",
            folder,
            "--objects",
            "cube=red cube",
            "--out",
            tmp_path / "x.h5",
        ),
        "--objects takes NAME=PROMPT pairs for the task's objects",
    )
