from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from demoforge.core import Pose
from demoforge.perception.cameras import (
    Camera,
    CameraIntrinsics,
    RGBDImage,
    depth_to_points,
    masked_world_cloud,
)
from demoforge.perception.errors import PerceptionError
from demoforge.perception.sim.blocks import look_at

K = CameraIntrinsics.from_fov(64, 48, 60.0)


def project(points: np.ndarray, k: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    u = k.fx * points[:, 0] / points[:, 2] + k.cx
    v = k.fy * points[:, 1] / points[:, 2] + k.cy
    return u, v


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 63), st.integers(0, 47), st.floats(0.1, 3.0, allow_nan=False))
def test_a_pixel_back_projects_onto_its_ray(u: int, v: int, z: float) -> None:
    depth = np.zeros((48, 64), dtype=np.float32)
    depth[v, u] = z
    mask = np.zeros_like(depth, dtype=bool)
    mask[v, u] = True
    points = depth_to_points(depth, mask, K)
    assert points.shape == (1, 3)
    pu, pv = project(points, K)
    assert pu[0] == pytest.approx(u, abs=1e-4) and pv[0] == pytest.approx(v, abs=1e-4)
    assert points[0, 2] == pytest.approx(z, rel=1e-6)


def test_pixels_without_depth_are_left_out() -> None:
    depth = np.full((48, 64), 0.5, dtype=np.float32)
    depth[0, :] = 0.0
    depth[1, :] = np.nan
    depth[2, :] = np.inf
    points = depth_to_points(depth, np.ones((48, 64), dtype=bool), K)
    assert len(points) == (48 - 3) * 64


def test_the_principal_point_is_the_image_centre() -> None:
    assert (K.cx, K.cy) == (31.5, 23.5)
    assert K.as_matrix()[0, 0] == pytest.approx(24.0 / np.tan(np.radians(30.0)))


def test_clouds_of_two_cameras_meet_in_the_world_frame() -> None:
    target = np.array([0.1, -0.05, 0.02])
    cameras = {
        "a": Camera("a", K, look_at([0.6, 0.0, 0.4], target)),
        "b": Camera("b", K, look_at([-0.3, 0.5, 0.5], target)),
    }
    images, masks = {}, {}
    for name, cam in cameras.items():
        distance = np.linalg.norm(target - cam.pose.position)
        depth = np.zeros((48, 64), dtype=np.float32)
        depth[24, 32] = distance  # the look-at target sits on the optical axis...
        mask = np.zeros((48, 64), dtype=bool)
        mask[24, 32] = True
        images[name] = RGBDImage(np.zeros((48, 64, 3), np.uint8), depth)
        masks[name] = mask
    cloud = masked_world_cloud(images, masks, cameras)
    # ...up to half a pixel, since the axis passes through (31.5, 23.5)
    half_pixel = 0.5 * np.linalg.norm(target - cameras["a"].pose.position) / K.fx
    assert np.all(np.linalg.norm(cloud - target, axis=1) < 2 * half_pixel)


def test_a_camera_without_depth_adds_nothing() -> None:
    cam = Camera("a", K, Pose.identity())
    image = RGBDImage(np.zeros((48, 64, 3), np.uint8), None)
    cloud = masked_world_cloud({"a": image}, {"a": np.ones((48, 64), bool)}, {"a": cam})
    assert cloud.shape == (0, 3)


def test_bad_camera_parameters_are_refused() -> None:
    with pytest.raises(PerceptionError, match="focal lengths must be positive"):
        CameraIntrinsics(64, 48, 0.0, 10.0, 32, 24)
    with pytest.raises(PerceptionError, match=r"depth must be \(H, W\) = \(48, 64\)"):
        RGBDImage(np.zeros((48, 64, 3), np.uint8), np.zeros((10, 10), np.float32))
