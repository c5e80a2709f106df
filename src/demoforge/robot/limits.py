"""Hard safety limits, and the pure checks that every command passes before it is sent.

A goal must lie inside the workspace box; consecutive goals may differ by at most
``max_step`` [m] and ``max_rotation_step`` [rad]; and the speed a goal implies (its step over
the time allowed to reach it) may not exceed ``max_linear_speed`` [m/s] or
``max_angular_speed`` [rad/s]. A refused command raises :class:`UnsafeCommandError` with
the limit and the value received.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation, Slerp

from demoforge.core import Pose
from demoforge.core.demo import ACTION_DIM
from demoforge.envs.base import Workspace
from demoforge.robot.errors import RobotConfigError, UnsafeCommandError

TRAVEL_MARGIN = 1.25  # a long move (see plan_travel) runs at 1 / TRAVEL_MARGIN of the limits

# The Franka Panda's own maxima (its datasheet and libfranka's Cartesian limits): no limit
# may allow more than the arm can do. A workspace wider than the arm's reach on both sides
# of its base is a typing error, not a workspace.
ROBOT_MAXIMA = {
    "max_linear_speed": 1.7,  # [m/s] end-effector translation
    "max_angular_speed": 2.5,  # [rad/s] end-effector rotation
    "max_step": 0.2,  # [m] between consecutive goals (0.12 s at full speed)
    "max_rotation_step": math.pi,  # [rad]
}
PANDA_REACH = 0.855  # [m]


@dataclass(frozen=True)
class SafetyLimits:
    """The hard limits of a robot; every value must be positive and finite.

    ``workspace``: box [m] every end-effector goal must stay inside. ``max_linear_speed``
    [m/s], ``max_angular_speed`` [rad/s]: the highest speed a command may ask for.
    ``max_step`` [m], ``max_rotation_step`` [rad]: the largest change from one goal to the
    next (from the measured pose for the first goal).
    """

    workspace: Workspace
    max_linear_speed: float = 0.25
    max_angular_speed: float = 1.0
    max_step: float = 0.03
    max_rotation_step: float = 0.25

    def __post_init__(self) -> None:
        for name, most in ROBOT_MAXIMA.items():
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise RobotConfigError(f"SafetyLimits.{name} must be positive, got {value!r}")
            if value > most:
                raise RobotConfigError(
                    f"SafetyLimits.{name} is {value:g}, over the robot's own maximum {most:g}"
                )
        extent = np.asarray(self.workspace.high) - np.asarray(self.workspace.low)
        if np.any(extent > 2 * PANDA_REACH):
            raise RobotConfigError(
                f"the workspace spans {_vec(extent)} m, more than the arm reaches "
                f"({2 * PANDA_REACH:.2f} m across its base) on some axis"
            )


def _vec(values: ArrayLike) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in np.asarray(values, dtype=np.float64)) + ")"


def check_goal(goal: Pose, limits: SafetyLimits) -> None:
    """Refuse a goal outside the workspace box."""
    box = limits.workspace
    if not box.contains(goal.position):
        low, high, p = np.asarray(box.low), np.asarray(box.high), goal.position
        axes = [
            f"{axis} = {p[i]:.3f} m (limits {low[i]:.3f} to {high[i]:.3f})"
            for i, axis in enumerate("xyz")
            if not low[i] <= p[i] <= high[i]
        ]
        raise UnsafeCommandError(
            f"goal {_vec(p)} m is outside the workspace {_vec(low)} to {_vec(high)} m: "
            + "; ".join(axes)
        )


def check_move(previous: Pose, goal: Pose, duration: float, limits: SafetyLimits) -> None:
    """Refuse ``goal`` after ``previous`` if it leaves the box, jumps, or is too fast."""
    if not (math.isfinite(duration) and duration > 0):
        raise UnsafeCommandError(f"a move needs a positive duration [s], got {duration!r}")
    check_goal(goal, limits)
    step = float(np.linalg.norm(goal.position - previous.position))
    angle = float((previous.rotation.inv() * goal.rotation).magnitude())
    if step > limits.max_step:
        raise UnsafeCommandError(
            f"goal {_vec(goal.position)} m is {step:.3f} m from the previous goal "
            f"{_vec(previous.position)} m; the largest step allowed is max_step = "
            f"{limits.max_step:.3f} m"
        )
    if angle > limits.max_rotation_step:
        raise UnsafeCommandError(
            f"goal turns {math.degrees(angle):.1f} deg from the previous goal; the largest "
            f"turn allowed is max_rotation_step = {math.degrees(limits.max_rotation_step):.1f} deg"
        )
    if step / duration > limits.max_linear_speed:
        raise UnsafeCommandError(
            f"moving {step:.3f} m in {duration:.3f} s is {step / duration:.3f} m/s; the "
            f"limit is max_linear_speed = {limits.max_linear_speed:.3f} m/s"
        )
    if angle / duration > limits.max_angular_speed:
        raise UnsafeCommandError(
            f"turning {angle:.3f} rad in {duration:.3f} s is {angle / duration:.3f} rad/s; the "
            f"limit is max_angular_speed = {limits.max_angular_speed:.3f} rad/s"
        )


def check_gripper(command: float) -> None:
    """Refuse a gripper command that is not a finite number in [-1, 1]."""
    if not (math.isfinite(command) and -1.0 <= command <= 1.0):
        raise UnsafeCommandError(f"gripper command must lie in [-1, 1], got {command!r}")


def parse_action(action: ArrayLike) -> tuple[Pose, float]:
    """An 8-value action as (EE goal, gripper command); a malformed one is refused."""
    values: NDArray[np.float64] = np.asarray(action, dtype=np.float64).reshape(-1)
    if values.shape != (ACTION_DIM,) or not np.all(np.isfinite(values)):
        raise UnsafeCommandError(
            f"an action is {ACTION_DIM} finite values (position, quaternion xyzw, gripper), "
            f"got {values.tolist()}"
        )
    try:
        goal = Pose.from_pos_quat(values[:7])
    except ValueError as exc:
        raise UnsafeCommandError(f"action {values.tolist()} has no valid pose: {exc}") from None
    check_gripper(float(values[7]))
    return goal, float(values[7])


def check_path(start: Pose, goals: Sequence[Pose], period: float, limits: SafetyLimits) -> None:
    """Check goals sent one per ``period`` [s] from ``start``; the message names the first bad one.

    Lets a caller refuse a whole plan before its first goal moves anything.
    """
    previous = start
    for t, goal in enumerate(goals):
        try:
            check_move(previous, goal, period, limits)
        except UnsafeCommandError as exc:
            raise UnsafeCommandError(
                f"step {t} of {len(goals)} (from {_vec(start.position)} m): {exc}"
            ) from None
        previous = goal


def check_trajectory(
    start: Pose, actions: Iterable[ArrayLike], period: float, limits: SafetyLimits
) -> None:
    """Check a whole action sequence from ``start``, one action per ``period`` [s]."""
    goals = []
    for t, action in enumerate(actions):
        try:
            goals.append(parse_action(action)[0])
        except UnsafeCommandError as exc:
            raise UnsafeCommandError(f"step {t}: {exc}") from None
    check_path(start, goals, period, limits)


@dataclass(frozen=True, eq=False)
class Travel:
    """A long move as goals sent one per ``duration`` [s]."""

    goals: tuple[Pose, ...]
    duration: float


def plan_travel(start: Pose, goal: Pose, limits: SafetyLimits) -> Travel:
    """A long move (e.g. home) as goals that each respect the step and speed limits.

    The path is a straight line and a slerp; each step takes long enough to stay at
    ``1 / TRAVEL_MARGIN`` of the speed limits. The workspace is a box, so a path between two
    goals inside it stays inside.
    """
    check_goal(goal, limits)
    distance = float(np.linalg.norm(goal.position - start.position))
    angle = float((start.rotation.inv() * goal.rotation).magnitude())
    n = max(
        1,
        math.ceil(TRAVEL_MARGIN * distance / limits.max_step),
        math.ceil(TRAVEL_MARGIN * angle / limits.max_rotation_step),
    )
    duration = TRAVEL_MARGIN * max(
        distance / n / limits.max_linear_speed, angle / n / limits.max_angular_speed, 1e-3
    )
    slerp = Slerp([0.0, 1.0], Rotation.concatenate([start.rotation, goal.rotation]))
    fractions = np.arange(1, n + 1) / n
    rotations = slerp(fractions)
    goals = tuple(
        Pose((1.0 - s) * start.position + s * goal.position, rotations[i])
        for i, s in enumerate(fractions)
    )
    return Travel(goals, duration)
