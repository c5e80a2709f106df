"""RealSense RGB-D cameras through ``pyrealsense2`` (the ``robot`` extra), as a ``CameraRig``.

Each camera streams colour (RGB8) and depth (Z16) at the same size and rate; depth is
aligned to the colour image, so one pinhole model (the colour stream's intrinsics) serves
both, and scaled to metres. A pixel without depth reads 0, which perception skips. The
lens distortion RealSense reports is ignored (it is small on the D400 colour stream).
``pose`` is each camera's extrinsic calibration ``T_camera→world`` (optical frame), measured
by the user, e.g. with a hand-eye calibration.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Pose
from demoforge.perception.cameras import Camera, CameraIntrinsics, RGBDImage
from demoforge.robot.deps import require
from demoforge.robot.errors import RobotError
from demoforge.robot.protocol import Capture


@dataclass(frozen=True, eq=False)
class RealSenseCamera:
    """One camera: its name, serial number, pose ``T_camera→world``, stream size [px] and rate."""

    name: str
    serial: str
    pose: Pose
    width: int = 640
    height: int = 480
    fps: int = 30


def intrinsics_of(stream: Any) -> CameraIntrinsics:
    """Our intrinsics from a ``pyrealsense2.intrinsics`` (``width``, ``fx``, ``ppx``, ...)."""
    return CameraIntrinsics(
        int(stream.width),
        int(stream.height),
        float(stream.fx),
        float(stream.fy),
        float(stream.ppx),
        float(stream.ppy),
    )


def to_rgbd(color: NDArray[np.uint8], depth: NDArray[np.uint16], depth_scale: float) -> RGBDImage:
    """An RGB8 image and a Z16 depth image (units of ``depth_scale`` [m]) as one RGB-D image."""
    metres = np.asarray(depth, dtype=np.float32) * np.float32(depth_scale)
    return RGBDImage(np.ascontiguousarray(color, dtype=np.uint8), metres)


class RealSenseRig:
    """The cameras ``cameras``, started now; :meth:`capture` reads one frame from each."""

    def __init__(self, cameras: Sequence[RealSenseCamera], timeout_ms: int = 2000) -> None:
        rs = require("pyrealsense2", "the RealSense cameras")
        if len({c.name for c in cameras}) != len(cameras) or not cameras:
            raise RobotError(f"cameras need distinct names, got {[c.name for c in cameras]}")
        self._rs = rs
        self._timeout_ms = timeout_ms
        self._align = rs.align(rs.stream.color)
        self._pipelines: dict[str, Any] = {}
        self._scales: dict[str, float] = {}
        self.cameras: dict[str, Camera] = {}
        try:
            for camera in cameras:
                self._start(camera)
        except Exception:
            self.close()
            raise

    def _start(self, camera: RealSenseCamera) -> None:
        rs = self._rs
        config = rs.config()
        config.enable_device(camera.serial)
        size = (camera.width, camera.height)
        config.enable_stream(rs.stream.depth, *size, rs.format.z16, camera.fps)
        config.enable_stream(rs.stream.color, *size, rs.format.rgb8, camera.fps)
        pipeline = rs.pipeline()
        try:
            profile = pipeline.start(config)
        except RuntimeError as exc:
            raise RobotError(
                f"RealSense {camera.serial} ({camera.name}) did not start: {exc}"
            ) from exc
        self._pipelines[camera.name] = pipeline
        self._scales[camera.name] = profile.get_device().first_depth_sensor().get_depth_scale()
        color = profile.get_stream(rs.stream.color).as_video_stream_profile()
        self.cameras[camera.name] = Camera(
            camera.name, intrinsics_of(color.get_intrinsics()), camera.pose
        )

    def capture(self) -> Capture:
        """A depth-aligned colour and depth image from every camera."""
        images = {}
        for name, pipeline in self._pipelines.items():
            try:
                frames = self._align.process(pipeline.wait_for_frames(self._timeout_ms))
            except RuntimeError as exc:
                raise RobotError(f"RealSense camera {name!r} sent no frame: {exc}") from None
            color = np.asanyarray(frames.get_color_frame().get_data())
            depth = np.asanyarray(frames.get_depth_frame().get_data())
            images[name] = to_rgbd(color, depth, self._scales[name])
        return Capture(self.cameras, images, time.monotonic())

    def close(self) -> None:
        """Stop every camera's pipeline."""
        for pipeline in self._pipelines.values():
            pipeline.stop()
        self._pipelines.clear()
