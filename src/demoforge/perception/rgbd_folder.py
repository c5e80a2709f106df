"""A recorded RGB-D episode on disk: read it into an :class:`RGBDEpisode`, or write one.

The format (``docs/rgbd-format.md`` says the same for users)::

    EPISODE/
      cameras.json                      intrinsics and T_camera→world of every camera
      frames.csv                        frame,t[,x,y,z,qx,qy,qz,qw,gripper_width,gripper]
      rgb/<camera>/<frame>.png          8-bit RGB, one per camera and frame (required)
      depth/<camera>/<frame>.png        16-bit depth, depth_scale metres per unit; 0: no depth;
                                        a missing file: that image has no depth
      masks/<camera>/<frame>/<object>.png   optional recorded masks (non-zero: the object)

``<frame>`` is the frame number of ``frames.csv`` written with six digits (``000012.png``).
``cameras.json`` is ``{"overview": NAME, "depth_scale": 0.001, "cameras": {NAME: {"width",
"height", "fx", "fy", "cx", "cy", "pose": [x, y, z, qx, qy, qz, qw]}}}`` with the pose in the
optical frame (x right, y down, z forward) [m], quaternion ``xyzw``. The robot columns of
``frames.csv`` are all there or all absent: the end-effector pose in the world frame [m,
xyzw], the finger opening [m] and the gripper command in [-1, 1] (-1 open).
"""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Pose
from demoforge.perception.cameras import Camera, CameraIntrinsics, RGBDImage
from demoforge.perception.errors import PerceptionError, RGBDFolderError
from demoforge.perception.frames import RGBDEpisode, RGBDFrame, RobotTrack

DEFAULT_DEPTH_SCALE = 0.001  # [m] per depth unit: millimetres, as RealSense cameras write
ROBOT_COLUMNS = ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper_width", "gripper")
_INTRINSICS = ("width", "height", "fx", "fy", "cx", "cy")
_CAMERA_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def frame_file(folder: Path, kind: str, camera: str, frame: int) -> Path:
    """Where ``kind`` (``rgb`` or ``depth``) of ``camera`` at ``frame`` lives."""
    return folder / kind / camera / f"{frame:06d}.png"


def read_rgbd_folder(folder: Path) -> RGBDEpisode:
    """The episode in ``folder`` (see the module docstring); raises :class:`RGBDFolderError`."""
    if not folder.is_dir():
        raise RGBDFolderError(f"{folder} is not a folder; expected an RGB-D episode folder")
    cameras, overview, scale = _read_cameras(folder / "cameras.json")
    numbers, times, robot = _read_frames(folder / "frames.csv")
    frames = [
        RGBDFrame(
            number,
            time,
            {name: _read_image(folder, camera, number, scale) for name, camera in cameras.items()},
            _read_masks(folder, list(cameras), number),
        )
        for number, time in zip(numbers, times, strict=True)
    ]
    try:
        return RGBDEpisode(cameras, frames, overview, robot)
    except PerceptionError as exc:
        raise RGBDFolderError(f"{folder}: {exc}") from None


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RGBDFolderError(f"{path} is missing; see docs/rgbd-format.md") from None
    except (OSError, ValueError) as exc:
        raise RGBDFolderError(f"cannot read {path} as JSON: {exc}") from None


def _read_cameras(path: Path) -> tuple[dict[str, Camera], str, float]:
    raw = _read_json(path)
    if not isinstance(raw, dict) or not isinstance(raw.get("cameras"), dict) or not raw["cameras"]:
        raise RGBDFolderError(
            f'{path} needs {{"cameras": {{NAME: {{...}}}}}} with one camera or more'
        )
    cameras = {}
    for name, entry in raw["cameras"].items():
        if not _CAMERA_NAME.fullmatch(name):  # it names folders: rgb/NAME/, depth/NAME/
            raise RGBDFolderError(
                f"{path}: camera name {name!r} must be letters, digits, '_', '-' or '.', "
                "starting with a letter or digit"
            )
        try:
            intrinsics = CameraIntrinsics(
                int(entry["width"]),
                int(entry["height"]),
                *(float(entry[k]) for k in _INTRINSICS[2:]),
            )
            pose = Pose.from_pos_quat(np.asarray(entry["pose"], dtype=np.float64))
        except (KeyError, TypeError, ValueError, PerceptionError) as exc:
            raise RGBDFolderError(
                f"{path}: camera {name!r} needs {', '.join(_INTRINSICS)} and pose [x, y, z, qx, "
                f"qy, qz, qw] (T_camera→world, optical frame): {exc}"
            ) from None
        cameras[name] = Camera(name, intrinsics, pose)
    overview = raw.get("overview", next(iter(cameras)))
    if not isinstance(overview, str) or overview not in cameras:
        raise RGBDFolderError(
            f"{path}: overview camera {overview!r} is not among {sorted(cameras)}"
        )
    scale = raw.get("depth_scale", DEFAULT_DEPTH_SCALE)
    if isinstance(scale, bool) or not isinstance(scale, int | float) or not 0 < scale < math.inf:
        raise RGBDFolderError(f"{path}: depth_scale must be positive [m per unit], got {scale!r}")
    return cameras, str(overview), float(scale)


def _read_frames(path: Path) -> tuple[list[int], list[float], RobotTrack | None]:
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
    except FileNotFoundError:
        raise RGBDFolderError(f"{path} is missing; see docs/rgbd-format.md") from None
    except (OSError, csv.Error, UnicodeDecodeError) as exc:
        raise RGBDFolderError(f"cannot read {path} as CSV: {exc}") from None
    if not rows:
        raise RGBDFolderError(f"{path} has no frames; expected a header frame,t and one row each")
    header = set(rows[0])
    missing = [c for c in ("frame", "t") if c not in header]
    robot_present = [c for c in ROBOT_COLUMNS if c in header]
    if missing or 0 < len(robot_present) < len(ROBOT_COLUMNS):
        raise RGBDFolderError(
            f"{path}: needs columns frame,t and either all or none of {','.join(ROBOT_COLUMNS)}; "
            f"found {','.join(c for c in rows[0] if c is not None)}"  # None: a row's extra fields
        )
    columns = ["frame", "t", *robot_present]
    values = np.array(
        [[_number(path, i + 2, c, row[c]) for c in columns] for i, row in enumerate(rows)]
    )
    numbers = values[:, 0].astype(int)
    if np.any(values[:, 0] != numbers) or np.any(np.diff(numbers) <= 0):
        raise RGBDFolderError(f"{path}: frame numbers must be increasing integers")
    robot = None
    if robot_present:
        quats = values[:, 5:9] / np.linalg.norm(values[:, 5:9], axis=1, keepdims=True)
        robot = RobotTrack(np.hstack([values[:, 2:5], quats]), values[:, 9], values[:, 10])
    return numbers.tolist(), values[:, 1].tolist(), robot


def _number(path: Path, line: int, column: str, text: str | None) -> float:
    try:
        value = float(text or "")
    except ValueError:
        raise RGBDFolderError(
            f"{path}, line {line}, column {column!r}: {text!r} is not a number"
        ) from None
    if not np.isfinite(value):
        raise RGBDFolderError(f"{path}, line {line}, column {column!r}: {text!r} is not finite")
    return value


def _read_png(path: Path) -> NDArray[Any]:
    from PIL import Image

    try:
        with Image.open(path) as image:
            return np.asarray(image)
    except FileNotFoundError:
        raise RGBDFolderError(
            f"{path} is missing; every camera needs an rgb image per frame"
        ) from None
    except OSError as exc:
        raise RGBDFolderError(f"cannot read {path} as PNG: {exc}") from None


def _read_image(folder: Path, camera: Camera, frame: int, scale: float) -> RGBDImage:
    path = frame_file(folder, "rgb", camera.name, frame)
    rgb = _read_png(path)
    if rgb.ndim == 3 and rgb.shape[2] == 4:
        rgb = rgb[..., :3]
    size = (camera.intrinsics.height, camera.intrinsics.width)
    if rgb.dtype != np.uint8 or rgb.shape != (*size, 3):
        raise RGBDFolderError(
            f"{path}: expected an 8-bit RGB image of {size[1]} x {size[0]} px (cameras.json), got "
            f"{rgb.dtype} of shape {rgb.shape}"
        )
    depth_path = frame_file(folder, "depth", camera.name, frame)
    if not depth_path.exists():
        return RGBDImage(np.ascontiguousarray(rgb), None)
    raw = _read_png(depth_path)
    if raw.shape != size or raw.dtype.kind not in "ui":
        raise RGBDFolderError(
            f"{depth_path}: expected a 16-bit single-channel depth image of {size[1]} x {size[0]} "
            f"px, got {raw.dtype} of shape {raw.shape}"
        )
    return RGBDImage(np.ascontiguousarray(rgb), (raw.astype(np.float64) * scale).astype(np.float32))


def _read_masks(
    folder: Path, cameras: list[str], frame: int
) -> dict[str, dict[str, NDArray[np.bool_]]]:
    found = {}
    for camera in cameras:
        directory = folder / "masks" / camera / f"{frame:06d}"
        if directory.is_dir():
            pngs = sorted(directory.glob("*.png"))
            found[camera] = {p.stem: _mask(_read_png(p)) for p in pngs}
    return found


def _mask(pixels: NDArray[Any]) -> NDArray[np.bool_]:
    """Non-zero pixels (in any channel) of a mask image."""
    return np.asarray(pixels.reshape(*pixels.shape[:2], -1).any(axis=2), dtype=bool)


def write_rgbd_folder(
    folder: Path, episode: RGBDEpisode, *, depth_scale: float = DEFAULT_DEPTH_SCALE
) -> None:
    """Write ``episode`` in the format :func:`read_rgbd_folder` reads (recorded masks too).

    Depth is rounded to ``depth_scale`` [m] and clipped to 16 bits; ``folder`` must not exist.
    """
    from PIL import Image

    if folder.exists():
        raise RGBDFolderError(f"{folder} exists; an episode folder is written only once")
    cameras = {
        name: {
            **{k: getattr(c.intrinsics, k) for k in _INTRINSICS},
            "pose": c.pose.as_pos_quat().tolist(),
        }
        for name, c in episode.cameras.items()
    }
    folder.mkdir(parents=True)
    (folder / "cameras.json").write_text(
        json.dumps(
            {"overview": episode.overview, "depth_scale": depth_scale, "cameras": cameras}, indent=2
        ),
        encoding="utf-8",
    )
    for frame in episode.frames:
        for camera, image in frame.images.items():
            for kind, pixels in (
                ("rgb", image.rgb),
                ("depth", _depth_units(image.depth, depth_scale)),
            ):
                if pixels is not None:
                    path = frame_file(folder, kind, camera, frame.index)
                    path.parent.mkdir(parents=True, exist_ok=True)
                    Image.fromarray(pixels).save(path)
        for camera, masks in frame.masks.items():
            directory = folder / "masks" / camera / f"{frame.index:06d}"
            directory.mkdir(parents=True, exist_ok=True)
            for name, mask in masks.items():
                Image.fromarray(np.asarray(mask, dtype=np.uint8) * 255).save(
                    directory / f"{name}.png"
                )
    _write_frames(folder / "frames.csv", episode)


def _depth_units(depth: NDArray[np.floating] | None, scale: float) -> NDArray[np.uint16] | None:
    if depth is None:
        return None
    units = np.where(np.isfinite(depth) & (depth > 0), np.round(np.nan_to_num(depth) / scale), 0)
    return np.clip(units, 0, np.iinfo(np.uint16).max).astype(np.uint16)


def _write_frames(path: Path, episode: RGBDEpisode) -> None:
    robot = episode.robot
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["frame", "t", *(ROBOT_COLUMNS if robot is not None else ())])
        for i, frame in enumerate(episode.frames):
            extra = []
            if robot is not None:
                extra = [*robot.eef_poses[i], robot.gripper_widths[i], robot.gripper_commands[i]]
            writer.writerow([frame.index, repr(frame.time), *map(repr, map(float, extra))])
