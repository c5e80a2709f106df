from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from demoforge.perception.errors import RGBDFolderError
from demoforge.perception.frames import RGBDEpisode, RobotTrack
from demoforge.perception.masks import RecordedMasks
from demoforge.perception.pipeline import perceive_episode
from demoforge.perception.rgbd_folder import frame_file, read_rgbd_folder, write_rgbd_folder
from demoforge.perception.sim.blocks import RenderedEpisode
from demoforge.perception.track import FailureReason, PoseEstimate, TrackerConfig


def _with_robot(rendered: RenderedEpisode) -> RGBDEpisode:
    n = len(rendered.episode.frames)
    poses = np.tile([0.1, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0], (n, 1))
    poses[:, 0] += np.linspace(0, 0.1, n)
    robot = RobotTrack(poses, np.linspace(0.08, 0.0, n), np.linspace(-1, 1, n))
    episode = rendered.episode
    return RGBDEpisode(episode.cameras, episode.frames, episode.overview, robot)


def test_a_written_episode_reads_back(mug_episode: RenderedEpisode, tmp_path: Path) -> None:
    episode = _with_robot(mug_episode)
    write_rgbd_folder(tmp_path / "ep", episode)
    back = read_rgbd_folder(tmp_path / "ep")
    assert back.overview == "cam0" and set(back.cameras) == set(episode.cameras)
    for name, camera in episode.cameras.items():
        assert back.cameras[name].intrinsics == camera.intrinsics
        assert back.cameras[name].pose.isclose(camera.pose, atol_m=1e-12, atol_rad=1e-12)
    assert [f.index for f in back.frames] == [f.index for f in episode.frames]
    for frame, read in zip(episode.frames, back.frames, strict=True):
        assert read.time == frame.time
        for camera, image in frame.images.items():
            np.testing.assert_array_equal(read.images[camera].rgb, image.rgb)
            assert image.depth is not None and read.images[camera].depth is not None
            np.testing.assert_allclose(read.images[camera].depth, image.depth, atol=0.0005)
            np.testing.assert_array_equal(read.masks[camera]["mug"], frame.masks[camera]["mug"])
    assert back.robot is not None and episode.robot is not None
    np.testing.assert_allclose(back.robot.eef_poses, episode.robot.eef_poses)
    np.testing.assert_allclose(back.robot.gripper_commands, episode.robot.gripper_commands)
    with pytest.raises(RGBDFolderError, match="exists"):
        write_rgbd_folder(tmp_path / "ep", episode)


def test_a_frame_without_depth_files_leaves_only_that_frame_unposed(
    mug_episode: RenderedEpisode, tmp_path: Path
) -> None:
    write_rgbd_folder(tmp_path / "ep", mug_episode.episode)
    for camera in mug_episode.episode.cameras:
        frame_file(tmp_path / "ep", "depth", camera, 2).unlink()
    episode = read_rgbd_folder(tmp_path / "ep")
    assert all(image.depth is None for image in episode.frames[2].images.values())
    result = perceive_episode(
        episode, ["mug"], RecordedMasks(), TrackerConfig(), np.random.default_rng(0)
    )
    rows = result.results["mug"]
    assert getattr(rows[2], "reason", None) is FailureReason.NO_DEPTH
    assert all(isinstance(r, PoseEstimate) for i, r in enumerate(rows) if i != 2)


def _broken(mug_episode: RenderedEpisode, tmp_path: Path) -> Path:
    folder = tmp_path / "ep"
    write_rgbd_folder(
        folder, RGBDEpisode(mug_episode.episode.cameras, mug_episode.episode.frames[:1], "cam0")
    )
    return folder


def test_folder_problems_name_the_file(mug_episode: RenderedEpisode, tmp_path: Path) -> None:
    with pytest.raises(RGBDFolderError, match="is not a folder"):
        read_rgbd_folder(tmp_path / "none")
    folder = _broken(mug_episode, tmp_path)
    (folder / "frames.csv").write_text("frame,t,x,y\n0,0.0,1,2\n", encoding="utf-8")
    with pytest.raises(RGBDFolderError, match="either all or none of x,y,z"):
        read_rgbd_folder(folder)
    (folder / "frames.csv").write_text("frame,t\n0,soon\n", encoding="utf-8")
    with pytest.raises(RGBDFolderError, match="line 2, column 't': 'soon' is not a number"):
        read_rgbd_folder(folder)
    (folder / "frames.csv").write_text("frame,t\n0,0.0\n", encoding="utf-8")
    raw = json.loads((folder / "cameras.json").read_text(encoding="utf-8"))
    raw["cameras"]["cam1"]["width"] = 100
    (folder / "cameras.json").write_text(json.dumps(raw), encoding="utf-8")
    with pytest.raises(
        RGBDFolderError, match=r"cam1/000000.png: expected an 8-bit RGB image of 100"
    ):
        read_rgbd_folder(folder)
    del raw["cameras"]["cam1"]["fx"]
    (folder / "cameras.json").write_text(json.dumps(raw), encoding="utf-8")
    with pytest.raises(RGBDFolderError, match="camera 'cam1' needs width, height, fx"):
        read_rgbd_folder(folder)
    (folder / "cameras.json").unlink()
    with pytest.raises(RGBDFolderError, match="cameras.json is missing"):
        read_rgbd_folder(folder)


@pytest.mark.parametrize("name", ["../outside", "/etc", "a/b", "..", ""])
def test_a_camera_name_cannot_reach_outside_the_folder(
    mug_episode: RenderedEpisode, tmp_path: Path, name: str
) -> None:
    folder = _broken(mug_episode, tmp_path)
    raw = json.loads((folder / "cameras.json").read_text(encoding="utf-8"))
    raw["cameras"][name] = raw["cameras"].pop("cam1")
    raw["overview"] = name
    (folder / "cameras.json").write_text(json.dumps(raw), encoding="utf-8")
    with pytest.raises(RGBDFolderError, match=f"camera name {name!r} must be letters"):
        read_rgbd_folder(folder)
