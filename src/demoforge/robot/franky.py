"""A Franka Panda through ``franky-control`` (the ``robot`` extra), as a ``Robot``.

Thin by design: it sends what it is told and reads what the arm reports. The safety
checks happen before it, in :class:`~demoforge.robot.guard.GuardedRobot`; the arm's own
dynamics are also capped at the limits' speeds (franky's ``relative_dynamics_factor``), and
libfranka's reflexes stay on. The world frame is the robot's base frame; the end-effector
pose is franky's ``end_effector_pose`` (the TCP set in Desk, the Franka Hand's by default).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from demoforge.core import Pose
from demoforge.robot.deps import require
from demoforge.robot.errors import RobotConfigError, RobotError
from demoforge.robot.limits import SafetyLimits
from demoforge.robot.protocol import CameraRig, Capture

FRANKA_MAX_LINEAR_SPEED = 1.7  # [m/s] the Panda's Cartesian translation velocity limit
FRANKA_MAX_ANGULAR_SPEED = 2.5  # [rad/s] its rotation velocity limit


@dataclass(frozen=True)
class FrankaConfig:
    """The arm's address and the gripper's speed [m/s] and grasp force [N]."""

    host: str
    gripper_speed: float = 0.05
    grasp_force: float = 20.0

    def __post_init__(self) -> None:
        if not self.host:
            raise RobotConfigError("FrankaConfig.host must name the robot (its FCI address)")
        if not (0 < self.gripper_speed <= 0.1 and 0 < self.grasp_force <= 70.0):
            raise RobotConfigError(
                f"FrankaConfig.gripper_speed must be in (0, 0.1] m/s and grasp_force in "
                f"(0, 70] N, got {self.gripper_speed!r} and {self.grasp_force!r}"
            )


def dynamics_factor(limits: SafetyLimits) -> float:
    """The share of the Panda's velocity limits that keeps it within ``limits``' speeds."""
    return min(
        1.0,
        limits.max_linear_speed / FRANKA_MAX_LINEAR_SPEED,
        limits.max_angular_speed / FRANKA_MAX_ANGULAR_SPEED,
    )


class FrankaPanda:
    """The arm and hand at ``config.host``, with ``cameras`` for :meth:`capture`."""

    def __init__(self, config: FrankaConfig, limits: SafetyLimits, cameras: CameraRig) -> None:
        franky = require("franky", "the Franka Panda driver")
        self._franky = franky
        self.config = config
        self.cameras = cameras
        self._arm: Any = franky.Robot(config.host)
        self._arm.recover_from_errors()
        self._arm.relative_dynamics_factor = dynamics_factor(limits)
        self._hand: Any = franky.Gripper(config.host)
        self._closed: bool | None = None

    def move_to(self, goal: Pose, duration: float) -> None:
        """Start an absolute Cartesian motion to ``goal`` (replacing any); wait ``duration``."""
        franky = self._franky
        due = time.monotonic() + duration
        target = franky.Affine(goal.position.tolist(), goal.as_quat().tolist())  # xyzw
        try:
            self._arm.move(
                franky.CartesianMotion(target, franky.ReferenceType.Absolute), asynchronous=True
            )
        except franky.ControlException as exc:
            raise RobotError(
                f"the Panda refused the motion ({exc}); clear the cause, then restart the run"
            ) from exc
        time.sleep(max(0.0, due - time.monotonic()))

    def set_gripper(self, command: float) -> None:
        """Grasp (command > 0) or open fully; only a change of state is sent."""
        closed = command > 0.0
        if closed == self._closed:
            return
        speed = self.config.gripper_speed
        if closed:
            self._hand.grasp_async(0.0, speed, self.config.grasp_force, epsilon_outer=1.0)
        else:
            self._hand.move_async(self._hand.max_width, speed)
        self._closed = closed

    def ee_pose(self) -> Pose:
        """The measured end-effector pose in the base frame."""
        pose = self._arm.current_cartesian_state.pose.end_effector_pose
        return Pose.from_pos_quat([*pose.translation, *pose.quaternion])

    def gripper_width(self) -> float:
        """The measured finger opening [m]."""
        return float(self._hand.width)

    def capture(self) -> Capture:
        """One reading of the cameras."""
        return self.cameras.capture()

    def stop(self) -> None:
        """Decelerate to a stop in Cartesian mode and hold."""
        self._arm.move(self._franky.CartesianStopMotion(), asynchronous=False)

    def close(self) -> None:
        """Stop the arm and release the cameras."""
        try:
            self.stop()
        finally:
            self.cameras.close()
