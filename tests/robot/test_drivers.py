from __future__ import annotations

import importlib.util
from types import SimpleNamespace

import numpy as np
import pytest

from demoforge.core import Pose
from demoforge.envs.base import Workspace
from demoforge.errors import DependencyNotInstalled
from demoforge.robot.errors import RobotConfigError
from demoforge.robot.franky import FrankaConfig, FrankaPanda, dynamics_factor
from demoforge.robot.limits import SafetyLimits
from demoforge.robot.realsense import RealSenseCamera, RealSenseRig, intrinsics_of, to_rgbd
from demoforge.robot.simulated import SimulatedRobot

LIMITS = SafetyLimits(Workspace((0.2, -0.3, 0.0), (0.7, 0.3, 0.5)), max_linear_speed=0.17)


@pytest.mark.skipif(importlib.util.find_spec("franky") is not None, reason="franky installed")
def test_the_franka_driver_names_the_robot_extra_when_franky_is_missing() -> None:
    cameras = SimulatedRobot(Pose.identity())  # anything with capture() and close()
    with pytest.raises(DependencyNotInstalled, match=r"needs franky.*pip install -e '\.\[robot\]'"):
        FrankaPanda(FrankaConfig("172.16.0.2"), LIMITS, cameras)


@pytest.mark.skipif(
    importlib.util.find_spec("pyrealsense2") is not None, reason="pyrealsense2 installed"
)
def test_the_realsense_rig_names_the_robot_extra_when_pyrealsense2_is_missing() -> None:
    camera = RealSenseCamera("overview", "123456", Pose.identity())
    with pytest.raises(DependencyNotInstalled, match=r"needs pyrealsense2.*\[robot\]"):
        RealSenseRig([camera])


def test_the_arm_dynamics_are_capped_at_the_speed_limits() -> None:
    assert dynamics_factor(LIMITS) == pytest.approx(0.1)  # 0.17 of the Panda's 1.7 m/s
    fast = SafetyLimits(LIMITS.workspace, max_linear_speed=1.7, max_angular_speed=0.5)
    assert dynamics_factor(fast) == pytest.approx(0.2)  # 0.5 of its 2.5 rad/s


def test_franka_config_names_a_bad_field() -> None:
    with pytest.raises(RobotConfigError, match=r"grasp_force in \(0, 70\] N, got 0.05 and 100"):
        FrankaConfig("172.16.0.2", grasp_force=100.0)


def test_realsense_readings_become_rgbd_images_in_metres() -> None:
    stream = SimpleNamespace(width=4, height=2, fx=600.0, fy=601.0, ppx=1.5, ppy=0.5)
    intrinsics = intrinsics_of(stream)
    assert (intrinsics.width, intrinsics.height, intrinsics.fy, intrinsics.cx) == (4, 2, 601.0, 1.5)
    depth = np.array([[0, 1000, 2000, 65535], [1, 2, 3, 4]], dtype=np.uint16)
    image = to_rgbd(np.zeros((2, 4, 3), np.uint8), depth, 0.001)
    assert image.depth is not None and image.depth.dtype == np.float32
    assert image.depth[0, :3].tolist() == pytest.approx([0.0, 1.0, 2.0])
