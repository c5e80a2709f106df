"""The ``Robot`` protocol a hardware driver implements, and what its cameras return.

Frames: poses are in the world frame of the task (the robot base frame, unless a driver
says otherwise), positions in metres, quaternions ``xyzw``. The end-effector pose is the
tool centre point the task's actions command. Gripper commands are in [-1, 1], -1 open,
+1 closed, as in an action's last value.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Protocol, runtime_checkable

from demoforge.core import Pose
from demoforge.perception.cameras import Camera, RGBDImage
from demoforge.perception.frames import ObjectMasks, RGBDFrame
from demoforge.robot.errors import RobotError


@dataclass(frozen=True, eq=False)
class Capture:
    """One reading of every camera: calibrated ``cameras`` and an image from each.

    ``time`` [s] is when it was taken (the driver's monotonic clock). ``masks`` (camera ->
    object -> mask) are a simulator's segmentation; real cameras give none.
    """

    cameras: Mapping[str, Camera]
    images: Mapping[str, RGBDImage]
    time: float
    masks: Mapping[str, ObjectMasks] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if set(self.images) != set(self.cameras):
            raise RobotError(
                f"a capture needs one image per camera: cameras {sorted(self.cameras)}, "
                f"images {sorted(self.images)}"
            )
        object.__setattr__(self, "cameras", MappingProxyType(dict(self.cameras)))
        object.__setattr__(self, "images", MappingProxyType(dict(self.images)))
        object.__setattr__(self, "masks", MappingProxyType(dict(self.masks)))

    def frame(self, index: int) -> RGBDFrame:
        """The capture as the perception stage's frame number ``index``."""
        return RGBDFrame(index, self.time, self.images, self.masks)


class CameraRig(Protocol):
    """Calibrated cameras read together (a driver's :meth:`Robot.capture` may delegate here)."""

    def capture(self) -> Capture:
        """An RGB-D image from every camera, with the cameras' calibration."""
        ...

    def close(self) -> None:
        """Release the cameras."""
        ...


@runtime_checkable
class Robot(Protocol):
    """A robot arm with a parallel gripper and calibrated RGB-D cameras.

    A driver implements these seven methods and nothing else; it does no safety checking
    of its own beyond its hardware's (wrap it in
    :class:`~demoforge.robot.limits.GuardedRobot`, as the hardware env does).
    """

    def move_to(self, goal: Pose, duration: float) -> None:
        """Send the end effector towards ``goal``, to arrive ``duration`` [s] from now.

        Returns when the next command is due (after about ``duration``); a newer command
        replaces a goal not yet reached.
        """
        ...

    def set_gripper(self, command: float) -> None:
        """Open (-1) or close (+1) the gripper; a repeated command changes nothing."""
        ...

    def ee_pose(self) -> Pose:
        """The measured end-effector pose."""
        ...

    def gripper_width(self) -> float:
        """The measured finger opening [m]."""
        ...

    def capture(self) -> Capture:
        """An RGB-D image from every camera, with the cameras' calibration."""
        ...

    def stop(self) -> None:
        """Stop moving now and hold the current pose."""
        ...

    def close(self) -> None:
        """Stop and release the connection to the hardware."""
        ...
