"""``GuardedRobot``: a ``Robot`` that checks every command against the limits before sending.

The guard keeps the last goal it sent; a goal is checked against it (against the measured
pose when there is none yet, or after a stop). A refused command raises
:class:`~demoforge.robot.errors.UnsafeCommandError` and the driver sees nothing of it.
"""

from __future__ import annotations

from demoforge.core import Pose
from demoforge.robot.limits import SafetyLimits, check_gripper, check_move, check_path, plan_travel
from demoforge.robot.protocol import Capture, Robot


class GuardedRobot:
    """``robot`` behind ``limits``: the only way the hardware env talks to a driver."""

    def __init__(self, robot: Robot, limits: SafetyLimits) -> None:
        self.robot = robot
        self.limits = limits
        self._last_goal: Pose | None = None

    def last_goal(self) -> Pose:
        """The goal the next one is checked against: the last sent, else the measured pose."""
        return self._last_goal if self._last_goal is not None else self.robot.ee_pose()

    def send(self, goal: Pose, gripper: float, duration: float) -> None:
        """Check the goal and the gripper command, then send both (nothing if either fails)."""
        check_gripper(gripper)
        check_move(self.last_goal(), goal, duration, self.limits)
        self.robot.set_gripper(gripper)
        self.robot.move_to(goal, duration)
        self._last_goal = goal

    def move_to(self, goal: Pose, duration: float) -> None:
        """Check ``goal`` against the limits, then send it."""
        check_move(self.last_goal(), goal, duration, self.limits)
        self.robot.move_to(goal, duration)
        self._last_goal = goal

    def set_gripper(self, command: float) -> None:
        """Check the gripper command, then send it."""
        check_gripper(command)
        self.robot.set_gripper(command)

    def travel_to(self, goal: Pose) -> None:
        """Go to a far ``goal`` in steps within the limits, all checked before the first."""
        previous = self.last_goal()
        travel = plan_travel(previous, goal, self.limits)
        check_path(previous, travel.goals, travel.duration, self.limits)
        for step in travel.goals:
            self.robot.move_to(step, travel.duration)
            self._last_goal = step

    def ee_pose(self) -> Pose:
        """The measured end-effector pose."""
        return self.robot.ee_pose()

    def gripper_width(self) -> float:
        """The measured finger opening [m]."""
        return self.robot.gripper_width()

    def capture(self) -> Capture:
        """An RGB-D image from every camera."""
        return self.robot.capture()

    def stop(self) -> None:
        """Stop now; the next goal is checked against the measured pose."""
        self.robot.stop()
        self._last_goal = None

    def close(self) -> None:
        """Stop and release the hardware."""
        self._last_goal = None
        self.robot.close()
