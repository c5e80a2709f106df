"""Errors of the robot layer."""

from __future__ import annotations

from demoforge.errors import DemoforgeError


class RobotError(DemoforgeError):
    """A robot, camera or operator problem the user must act on."""


class RobotConfigError(RobotError, ValueError):
    """A robot-layer setting out of range; the message names the field and the value."""


class UnsafeCommandError(RobotError):
    """A command refused by the safety limits; nothing of it reached the driver."""


class OperatorAbort(RobotError):
    """The operator asked to stop the run."""
