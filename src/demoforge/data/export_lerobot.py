"""Export to a LeRobot v3.0 dataset, written by lerobot's own ``LeRobotDataset``.

One demo becomes one episode; one step one frame, with these features (``float32``):

- ``observation.state`` (9): EE position [m] (3), EE quaternion ``xyzw`` (4), the two
  finger positions [m] (2, each half the gripper opening);
- ``observation.environment_state`` (7 per object): position [m] + quaternion ``xyzw`` of
  every object, in the dataset's object order;
- ``action`` (8): the absolute EE goal, position [m], quaternion ``xyzw``, gripper command
  (-1 open, +1 closed);
- ``observation.images.<camera>`` (H, W, 3): ``image`` features (PNG in the parquet files),
  or ``video`` features (H.264 mp4 per camera) with ``video=True``.

The task text of every frame is the task's description. ``meta/demoforge.json`` records
which demo each episode came from and whether it succeeded. There are no ``next.reward`` /
``next.done`` features: lerobot 0.4.4 cannot store shape-(1,) features beside NumPy 2.4
(it calls ``float()`` on a 1-element array, which NumPy 2.4 refuses); episode ends are in
``meta/episodes``. lerobot is optional (see the README's Export section for the install
commands); lerobot itself writes ``meta/info.json``, the parquet data, the episode
metadata and ``meta/stats.json``.
"""

from __future__ import annotations

import contextlib
import importlib
import inspect
import json
import logging
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.compat import make_torchvision_importable
from demoforge.core.demo import Demo
from demoforge.data.hdf5_layout import DatasetSummary, iter_demos
from demoforge.errors import DependencyNotInstalled, ExportError

ROBOT_TYPE = "panda"
STATE_NAMES = (
    "eef_x",
    "eef_y",
    "eef_z",
    "eef_qx",
    "eef_qy",
    "eef_qz",
    "eef_qw",
    "finger_1",
    "finger_2",
)
ACTION_NAMES = ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper")
POSE_FIELDS = ("x", "y", "z", "qx", "qy", "qz", "qw")
IMAGE_PREFIX = "observation.images."
# H.264, not lerobot's default AV1: SVT-AV1 crashes the process (SIGFPE) on small frames,
# and H.264 plays everywhere.
VIDEO_CODEC = "h264"
INSTALL_HINT = (
    "install it without its pinned torch: run scripts/install-lerobot.sh (a plain "
    "pip install lerobot would replace the CPU torch with a CUDA build)"
)


@dataclass(frozen=True)
class FrameLayout:
    """The LeRobot feature spec of one dataset: names, dtypes and shapes per feature."""

    features: dict[str, dict[str, Any]]
    object_names: tuple[str, ...]
    cameras: tuple[str, ...]


def frame_layout(
    object_names: tuple[str, ...], cameras: dict[str, tuple[int, int]], *, video: bool
) -> FrameLayout:
    """The features for objects ``object_names`` and cameras ``{name: (height, width)}``."""
    features: dict[str, dict[str, Any]] = {
        "observation.state": {"dtype": "float32", "shape": (9,), "names": list(STATE_NAMES)},
        "action": {"dtype": "float32", "shape": (8,), "names": list(ACTION_NAMES)},
    }
    if object_names:
        features["observation.environment_state"] = {
            "dtype": "float32",
            "shape": (7 * len(object_names),),
            "names": [f"{name}.{f}" for name in object_names for f in POSE_FIELDS],
        }
    for camera, (height, width) in cameras.items():
        features[f"{IMAGE_PREFIX}{camera}"] = {
            "dtype": "video" if video else "image",
            "shape": (height, width, 3),
            "names": ["height", "width", "channels"],
        }
    return FrameLayout(features, tuple(object_names), tuple(cameras))


def episode_frames(demo: Demo, layout: FrameLayout, task: str) -> Iterator[dict[str, Any]]:
    """The frames ``LeRobotDataset.add_frame`` takes for ``demo``, one per step."""
    fingers = np.repeat(demo.gripper_widths[:, None] / 2.0, 2, axis=1)
    state = np.concatenate([demo.eef_poses, fingers], axis=1).astype(np.float32)
    actions = demo.actions.astype(np.float32)
    objects: NDArray[np.float32] | None = None
    if layout.object_names:
        missing = [n for n in layout.object_names if n not in demo.object_poses]
        if missing:
            raise ExportError(f"a demo has no poses for objects {missing}; cannot export it")
        objects = np.concatenate(
            [demo.object_poses[name] for name in layout.object_names], axis=1
        ).astype(np.float32)
    for t in range(len(demo)):
        frame: dict[str, Any] = {
            "observation.state": state[t],
            "action": actions[t],
            "task": task,
        }
        if objects is not None:
            frame["observation.environment_state"] = objects[t]
        for camera in layout.cameras:
            frame[f"{IMAGE_PREFIX}{camera}"] = demo.images[camera][t]
        yield frame


def import_lerobot_dataset() -> Any:
    """Return lerobot's ``LeRobotDataset`` class (:class:`DependencyNotInstalled` without it)."""
    try:
        importlib.import_module("lerobot")
    except ImportError as exc:
        raise DependencyNotInstalled(f"--format lerobot needs lerobot; {INSTALL_HINT}") from exc
    make_torchvision_importable()
    module = importlib.import_module("lerobot.datasets.lerobot_dataset")
    return module.LeRobotDataset


def _task_text(env_name: str) -> str:
    from demoforge.envs.registry import TASKS

    spec = TASKS.get(env_name)
    return spec.description if spec is not None else env_name


def _camera_shapes(summary: DatasetSummary) -> dict[str, tuple[int, int]]:
    """Each camera's (height, width), from the first demo's image datasets."""
    import h5py

    shapes: dict[str, tuple[int, int]] = {}
    with h5py.File(summary.path, "r") as handle:
        obs = handle[f"data/{summary.demos[0].name}/obs"]
        for camera in summary.cameras:
            shape = obs[f"{camera}_image"].shape
            shapes[camera] = (int(shape[1]), int(shape[2]))
    return shapes


def write_lerobot(
    summary: DatasetSummary,
    root: Path,
    *,
    fps: int,
    video: bool,
    repo_id: str,
    on_demo: Callable[[], None] | None = None,
) -> tuple[int, int]:
    """Write the dataset of ``summary`` as a LeRobot dataset at the new folder ``root``.

    ``on_demo`` is called after each episode is saved. Returns (episodes, frames) as lerobot
    counted them.
    """
    lerobot_dataset = import_lerobot_dataset()
    layout = frame_layout(summary.object_names, _camera_shapes(summary), video=video)
    task = _task_text(summary.env_name)
    options: dict[str, Any] = {}
    if video:
        odd = {c: hw for c, hw in _camera_shapes(summary).items() if hw[0] % 2 or hw[1] % 2}
        if odd:
            raise ExportError(f"--video needs even image sizes (H.264, yuv420p); got {odd}")
        if "vcodec" in inspect.signature(lerobot_dataset.create).parameters:
            options["vcodec"] = VIDEO_CODEC
    provenance = []
    with _quiet_lerobot():
        dataset = lerobot_dataset.create(
            repo_id,
            fps=int(fps),
            features=layout.features,
            root=root,
            robot_type=ROBOT_TYPE,
            use_videos=video,
            **options,
        )
        try:
            for index, demo in enumerate(iter_demos(summary.path)):
                for frame in episode_frames(demo, layout, task):
                    dataset.add_frame(frame)
                dataset.save_episode()
                provenance.append(
                    {
                        "episode_index": index,
                        "demo": summary.demos[index].name,
                        "source": demo.source,
                        "success": demo.success,
                        "num_frames": len(demo),
                    }
                )
                if on_demo is not None:
                    on_demo()
        finally:
            dataset.finalize()
    _remove_empty_dirs(root / "images")
    meta = {"source_dataset": str(summary.path), "task": summary.env_name, "episodes": provenance}
    (root / "meta" / "demoforge.json").write_text(json.dumps(meta, indent=2) + "\n")
    return int(dataset.meta.total_episodes), int(dataset.meta.total_frames)


@contextlib.contextmanager
def _quiet_lerobot() -> Iterator[None]:
    """Hide lerobot's decoder warnings, FFmpeg's encoder log and datasets' progress bars.

    lerobot warns that it will decode videos with pyav when torchcodec is missing; an
    export decodes nothing, so the warning would only mislead. After each video it encodes,
    lerobot hands FFmpeg's log back to FFmpeg's own callback, which prints libx264's
    statistics (about 17 lines per episode) to the terminal; meanwhile that hand-back
    restores PyAV's default instead, which drops FFmpeg's log (errors still raise).
    """
    import av.logging
    from datasets.utils import logging as datasets_logging

    root = logging.getLogger()
    level, bars = root.level, datasets_logging.is_progress_bar_enabled()
    restore_ffmpeg_log = av.logging.restore_default_callback
    root.setLevel(logging.ERROR)
    datasets_logging.disable_progress_bar()
    av.logging.restore_default_callback = lambda: av.logging.set_level(None)
    try:
        yield
    finally:
        av.logging.restore_default_callback = restore_ffmpeg_log
        root.setLevel(level)
        if bars:
            datasets_logging.enable_progress_bar()


def _remove_empty_dirs(folder: Path) -> None:
    """Remove ``folder`` if it holds only empty folders (lerobot's spent image scratch space)."""
    if not folder.is_dir():
        return
    for path in sorted(folder.rglob("*"), key=lambda p: len(p.parts), reverse=True):
        if path.is_dir() and not any(path.iterdir()):
            path.rmdir()
    if not any(folder.iterdir()):
        folder.rmdir()
