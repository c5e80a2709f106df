"""``demoforge video``: a demo's stored camera frames as an mp4 (or a GIF), written atomically.

mp4 is encoded with H.264 (``yuv420p``, playable in browsers) through imageio-ffmpeg, whose
wheel carries its own ffmpeg binary; without imageio-ffmpeg, or for an ``.gif`` output,
Pillow writes an animated GIF. Frames with an odd width or height are padded by one black
row/column (H.264 in ``yuv420p`` needs even sizes); nothing is rescaled. A GIF stores
frame times in 10 ms units and merges identical consecutive frames (a pause in the demo)
into one longer frame, so its frame count can be lower while its play time is the same.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from demoforge.data.atomic import AtomicOutput
from demoforge.data.hdf5_layout import dataset_header
from demoforge.envs.registry import task_spec
from demoforge.errors import DemoforgeError


class VideoError(DemoforgeError):
    """A video that cannot be made (no images, an existing output, a bad option)."""


@dataclass(frozen=True)
class VideoResult:
    """What :func:`write_demo_video` wrote."""

    path: Path
    n_frames: int
    fps: float
    camera: str
    container: str  # "mp4" or "gif"


def dataset_of(path: str | Path) -> Path:
    """The dataset file of ``path``: a run folder's ``demos.hdf5``, or ``path`` itself."""
    path = Path(path)
    return path / "demos.hdf5" if path.is_dir() else path


def default_output(path: str | Path, index: int, suffix: str = ".mp4") -> Path:
    """``D/videos/demo_<i>.mp4`` for a run folder ``D``, ``<stem>_demo_<i>.mp4`` beside a file."""
    path = Path(path)
    if path.is_dir():
        return path / "videos" / f"demo_{index}{suffix}"
    return path.with_name(f"{path.stem}_demo_{index}{suffix}")


def even_frames(frames: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """``(T, H, W, 3)`` padded at the bottom/right to even ``H`` and ``W``."""
    pad_h, pad_w = frames.shape[1] % 2, frames.shape[2] % 2
    if not pad_h and not pad_w:
        return frames
    return np.pad(frames, ((0, 0), (0, pad_h), (0, pad_w), (0, 0)))


def _has_ffmpeg() -> bool:
    try:
        importlib.import_module("imageio_ffmpeg")
    except ImportError:
        return False
    return True


def write_mp4(frames: NDArray[np.uint8], path: Path, fps: float) -> None:
    """Encode ``(T, H, W, 3)`` uint8 frames as H.264 mp4 at ``path`` (any file name)."""
    imageio_ffmpeg = importlib.import_module("imageio_ffmpeg")
    frames = even_frames(frames)
    writer = imageio_ffmpeg.write_frames(
        str(path),
        size=(frames.shape[2], frames.shape[1]),
        fps=fps,
        codec="libx264",
        pix_fmt_out="yuv420p",
        macro_block_size=1,
        output_params=["-f", "mp4", "-movflags", "+faststart"],
    )
    writer.send(None)
    for frame in frames:
        writer.send(np.ascontiguousarray(frame))
    writer.close()


def write_gif(frames: Sequence[NDArray[np.uint8]], path: Path, fps: float) -> None:
    """Write an animated GIF (frame times are whole milliseconds, as GIF stores them)."""
    from PIL import Image

    images = [Image.fromarray(np.asarray(frame)) for frame in frames]
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=max(1, round(1000.0 / fps)),
        loop=0,
    )


def _frames(dataset: Path, index: int, camera: str | None) -> tuple[NDArray[np.uint8], str]:
    from demoforge.data.hdf5_layout import read_demo

    demo = read_demo(dataset, index)
    if not demo.images:
        raise VideoError(
            f"demo {index} of {dataset} has no stored images; generate with --images to record them"
        )
    if camera is None:
        camera = sorted(demo.images)[0]
    if camera not in demo.images:
        known = ", ".join(sorted(demo.images))
        raise VideoError(f"demo {index} of {dataset} has no camera {camera!r}; it has: {known}")
    return np.asarray(demo.images[camera], dtype=np.uint8), camera


def write_demo_video(
    path: str | Path,
    index: int,
    out: str | Path | None = None,
    *,
    fps: float | None = None,
    camera: str | None = None,
    force: bool = False,
) -> VideoResult:
    """Write demo ``index`` of ``path`` (a run folder or a dataset file) as a video.

    ``out`` defaults to :func:`default_output`; its suffix picks the container (``.gif``
    for a GIF, anything else mp4). Without imageio-ffmpeg a GIF is written instead, with
    ``.gif`` as the suffix of the default output.
    """
    if fps is None:  # the task's control rate: the video plays in real time
        task = dataset_header(dataset_of(path)).env_args["env_name"]
        fps = 1.0 / task_spec(task).control_period
    if not fps > 0:
        raise VideoError(f"--fps must be positive, got {fps}")
    gif = (out is not None and Path(out).suffix.lower() == ".gif") or not _has_ffmpeg()
    if out is not None and gif and Path(out).suffix.lower() not in ("", ".gif"):
        raise VideoError(
            f"cannot write {out}: mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); "
            "without it choose an --out ending in .gif"
        )
    target = (
        Path(out) if out is not None else default_output(path, index, ".gif" if gif else ".mp4")
    )
    if target.exists() and not force:
        raise VideoError(f"{target} exists; pass --force to replace it")
    frames, camera = _frames(dataset_of(path), index, camera)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise VideoError(f"cannot create the folder {target.parent}: {exc}") from exc
    output = AtomicOutput(target)
    try:
        if gif:
            write_gif(list(frames), output.temp_path, fps)
        else:
            write_mp4(frames, output.temp_path, fps)
        output.commit()
    except BaseException:
        output.discard()
        raise
    return VideoResult(target, len(frames), float(fps), camera, "gif" if gif else "mp4")
