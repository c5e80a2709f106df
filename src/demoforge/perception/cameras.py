"""Pinhole cameras and RGB-D images; masked depth to a point cloud in the world frame.

A camera's frame is the optical (OpenCV) frame: x right, y down, z forward along the view
direction. ``Camera.pose`` is ``T_camera→world``. Depth is metric distance along the camera's
z axis [m]; a pixel whose depth is 0, negative or not finite has no depth (RealSense writes 0
there), and :func:`depth_to_points` leaves it out.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Pose
from demoforge.perception.errors import PerceptionError


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics: focal lengths and principal point [px], image size [px]."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise PerceptionError(
                f"image size must be positive, got {self.width} x {self.height} px"
            )
        if not (self.fx > 0 and self.fy > 0 and math.isfinite(self.fx * self.fy)):
            raise PerceptionError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")

    @classmethod
    def from_fov(cls, width: int, height: int, fov_y_deg: float) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre, vertical field of view [deg].

        Pixel ``(u, v)`` has its centre at integer coordinates (OpenCV's convention), so the
        centre of a ``W``-pixel-wide image is ``(W - 1) / 2``.
        """
        if not 0.0 < fov_y_deg < 180.0:
            raise PerceptionError(
                f"vertical field of view must be in (0, 180) deg, got {fov_y_deg}"
            )
        f = 0.5 * height / math.tan(math.radians(fov_y_deg) / 2.0)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    def as_matrix(self) -> NDArray[np.float64]:
        """The 3x3 camera matrix ``K``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, eq=False)
class Camera:
    """A calibrated camera: its name, intrinsics and ``pose`` (``T_camera→world``)."""

    name: str
    intrinsics: CameraIntrinsics
    pose: Pose


@dataclass(frozen=True, eq=False)
class RGBDImage:
    """One camera's image: ``rgb`` (H, W, 3) uint8 and ``depth`` (H, W) [m] (None: no depth)."""

    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32] | None

    def __post_init__(self) -> None:
        rgb = np.asarray(self.rgb)
        if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise PerceptionError(f"rgb must be (H, W, 3) uint8, got {rgb.dtype} {rgb.shape}")
        if self.depth is not None and np.shape(self.depth) != rgb.shape[:2]:
            raise PerceptionError(
                f"depth must be (H, W) = {rgb.shape[:2]} like the rgb image, "
                f"got {np.shape(self.depth)}"
            )


def depth_to_points(
    depth: NDArray[np.floating], mask: NDArray[np.bool_], intrinsics: CameraIntrinsics
) -> NDArray[np.float64]:
    """The camera-frame points ``(n, 3)`` [m] of the masked pixels that have depth."""
    if depth.shape != (intrinsics.height, intrinsics.width) or mask.shape != depth.shape:
        raise PerceptionError(
            f"depth and mask must be (H, W) = ({intrinsics.height}, {intrinsics.width}) as the "
            f"intrinsics say, got depth {depth.shape} and mask {mask.shape}"
        )
    z = np.asarray(depth, dtype=np.float64)
    keep = mask & np.isfinite(z) & (z > 0.0)
    v, u = np.nonzero(keep)
    zs = z[v, u]
    x = (u - intrinsics.cx) * zs / intrinsics.fx
    y = (v - intrinsics.cy) * zs / intrinsics.fy
    return np.stack([x, y, zs], axis=1)


def masked_world_cloud(
    images: Mapping[str, RGBDImage],
    masks: Mapping[str, NDArray[np.bool_]],
    cameras: Mapping[str, Camera],
) -> NDArray[np.float64]:
    """The masked points of every camera that has a mask, merged in the world frame ``(n, 3)``.

    Cameras whose image has no depth contribute nothing.
    """
    clouds = [np.zeros((0, 3))]
    for name, mask in masks.items():
        image = images[name]
        if image.depth is None:
            continue
        camera = cameras[name]
        points = depth_to_points(image.depth, mask, camera.intrinsics)
        clouds.append(camera.pose.transform_points(points))
    return np.concatenate(clouds, axis=0)
