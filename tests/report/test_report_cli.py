"""`demoforge report` and `demoforge video` on a small real run (record + generate 3 demos)."""

from __future__ import annotations

import base64
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageSequence

from clitools import assert_one_error_line, run_cli
from demoforge.core.demo import Demo, Scene
from demoforge.data import dataset_summary, write_demos
from demoforge.report.video import VideoError, even_frames, write_demo_video

FIGURES = {"progress", "annotations", "key_poses", "images", "time"}


@pytest.fixture(scope="module")
def run_dir(
    tmp_path_factory: pytest.TempPathFactory, source_file: Callable[[str, int], Path]
) -> Path:
    source = source_file("stack", 0)  # recorded once per session (tests/conftest.py)
    run = tmp_path_factory.mktemp("run") / "run"
    done = run_cli("generate", "--task", "stack", "--source", source, "--num-demos", "3",
               "--out", run, "--images", "--seed", "1")  # fmt: skip
    assert done.returncode == 0, done.stderr
    return run


def test_report_writes_a_self_contained_page_and_pngs(run_dir: Path) -> None:
    done = run_cli("report", run_dir)
    assert done.returncode == 0, done.stderr
    page = (run_dir / "report.html").read_text()
    pngs = {p.stem: p for p in (run_dir / "report").glob("*.png")}
    assert set(pngs) == FIGURES
    sources = re.findall(r'src="([^"]+)"', page)
    assert len(sources) == len(FIGURES)
    assert all(s.startswith("data:image/png;base64,") for s in sources)
    assert not re.search(r"(href|src)=\"(https?:|//|/)", page)  # nothing outside the page
    inline = {base64.b64decode(s.split(",", 1)[1]) for s in sources}
    assert inline == {p.read_bytes() for p in pngs.values()}
    for path in pngs.values():
        with Image.open(path) as image:
            assert image.format == "PNG" and image.width >= 600
    assert "Run configuration (run.json)" in page and ">stack<" in page
    assert "3 / 3" in page  # successful demos card
    config = page[page.index("<section id='config'>") :]
    config = config[: config.index("</section>")]
    assert ">annotator<" in config and ">heuristic<" in config
    assert ">retarget<" not in config and ">llm<" not in config  # the LLM's unused settings


def test_a_run_extended_by_resume_reports_its_new_goal(
    tmp_path: Path, source_file: Callable[[str, int], Path]
) -> None:
    """After ``--resume --num-demos 3`` on a 2-demo run: 3 of 3, and run.json says 3."""
    run = tmp_path / "run"
    made = ("generate", "--task", "stack", "--source", source_file("stack", 0), "--out", run)
    for goal, again in (("2", ()), ("3", ("--resume",))):
        done = run_cli(*made, "--num-demos", goal, *again)
        assert done.returncode == 0, done.stderr
    assert run_cli("report", run).returncode == 0
    page = (run / "report.html").read_text()
    assert "3 / 3" in page and "3 / 2" not in page
    config = page[page.index("<section id='config'>") :]
    config = config[: config.index("</section>")]
    assert "<span>num_demos</span><code>3</code>" in config


def test_video_has_one_frame_per_step(run_dir: Path) -> None:
    import imageio_ffmpeg

    done = run_cli("video", run_dir, "--demo", "1")
    assert done.returncode == 0, done.stderr
    path = run_dir / "videos" / "demo_1.mp4"
    steps = dataset_summary(run_dir / "demos.hdf5").demos[1].num_samples
    frames = imageio_ffmpeg.read_frames(str(path))
    meta = next(frames)
    assert meta["size"] == (128, 128) and meta["fps"] == 25
    assert sum(1 for _ in frames) == steps
    again = run_cli("video", run_dir, "--demo", "1")
    assert_one_error_line(again, "exists; pass --force to replace it")


def test_gif_video(run_dir: Path, tmp_path: Path) -> None:
    result = write_demo_video(run_dir, 0, tmp_path / "d0.gif", fps=10)
    steps = dataset_summary(run_dir / "demos.hdf5").demos[0].num_samples
    assert result.n_frames == steps
    with Image.open(result.path) as gif:
        # GIF merges identical consecutive frames (a pause) into one longer frame
        durations = [frame.info["duration"] for frame in ImageSequence.Iterator(gif)]
        assert 1 < gif.n_frames <= steps
    assert sum(durations) == 100 * steps  # 10 fps: every step still shows for 100 ms


def test_video_of_a_demo_without_images(tmp_path: Path) -> None:
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (4, 1))
    poses = np.concatenate([np.zeros((4, 3)), quat], axis=1)
    demo = Demo(
        task="stack", scene=Scene(task="stack", object_poses={}), eef_poses=poses,
        gripper_widths=np.full(4, 0.08), actions=np.concatenate([poses, -np.ones((4, 1))], 1),
        object_poses={}, success=True,
    )  # fmt: skip
    path = tmp_path / "bare.hdf5"
    write_demos(path, [demo], {}, np.random.default_rng(0))
    with pytest.raises(VideoError, match="has no stored images; generate with --images"):
        write_demo_video(path, 0)
    assert_one_error_line(run_cli("video", path, "--demo", "0"), "has no stored images")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bare.hdf5"]


def test_report_of_a_folder_that_is_no_run(tmp_path: Path) -> None:
    assert_one_error_line(
        run_cli("report", tmp_path), "is not a generation run folder: it has no run.json"
    )
    assert_one_error_line(run_cli("report", tmp_path / "nope"), "not found")


def test_odd_frames_are_padded_not_scaled() -> None:
    frames = np.full((2, 5, 7, 3), 200, dtype=np.uint8)
    padded = even_frames(frames)
    assert padded.shape == (2, 6, 8, 3)
    np.testing.assert_array_equal(padded[:, :5, :7], frames)
    assert not padded[:, 5].any() and not padded[:, :, 7].any()
    assert even_frames(padded) is padded
