"""Human-looking motion for scripted experts: uneven speed, small noise, pauses.

A :class:`ScriptedExpert` plays a list of :class:`Segment` s. Each segment moves the
end-effector goal from where the previous one ended toward a target that is re-read from
every observation (so a moving block is tracked), along a minimum-jerk profile whose speed
and time warp are drawn per segment; a segment with no motion is a pause. A target of 3
values is a position [m] (the orientation is held); one of 7 adds a quaternion ``xyzw``,
reached by slerp on the same profile.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from demoforge.core import Observation
from demoforge.core.demo import GRIPPER_OPEN

Target = Callable[[Observation], NDArray[np.float64]]
CONTROL_DT = 0.04  # [s] one control step of the block tasks (a task's spec says its own)
TURN_SPEED = 1.2  # [rad/s] the fastest a segment turns the gripper on average (its default)


@dataclass(frozen=True)
class HumanStyle:
    """How uneven a scripted demo looks.

    Speeds in [m/s], noise in [m], pauses in control steps.
    """

    speed_range: tuple[float, float] = (0.22, 0.4)
    time_warp: float = 0.35  # amplitude of the per-segment speed bump, < 1 keeps time monotone
    noise: float = 0.0015
    pause_range: tuple[int, int] = (2, 7)

    def __post_init__(self) -> None:
        if not 0 <= self.time_warp < 1:
            raise ValueError(f"time_warp must be in [0, 1), got {self.time_warp}")
        if not 0 < self.speed_range[0] <= self.speed_range[1]:
            raise ValueError(f"speed_range must be positive and ordered, got {self.speed_range}")


@dataclass(frozen=True)
class Segment:
    """Move toward ``target(obs)`` with the gripper commanded to ``gripper``.

    ``target=None`` holds the current goal for a pause of ``hold_steps`` (drawn from the
    style's pause range when ``None``). ``turn_speed`` [rad/s]: the segment turns the gripper
    no faster than this on average (:data:`TURN_SPEED` when ``None``).
    """

    target: Target | None
    gripper: float = GRIPPER_OPEN
    hold_steps: int | None = None
    turn_speed: float | None = None


def min_jerk(s: NDArray[np.float64] | float) -> NDArray[np.float64]:
    """Minimum-jerk progress 10s³ − 15s⁴ + 6s⁵ on [0, 1]."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return np.asarray(s**3 * (10.0 - 15.0 * s + 6.0 * s**2))


def warped_progress(tau: float, warp: float) -> float:
    """Minimum-jerk progress at normalised time ``tau`` with a speed bump of size ``warp``."""
    bent = tau + warp * np.sin(2.0 * np.pi * tau) / (2.0 * np.pi)
    return float(min_jerk(bent))


class ScriptedExpert:
    """A closed-loop policy that plays segments with human-looking timing.

    ``control_dt`` [s]: how long one action lasts (the task's ``TaskSpec.control_period``);
    a segment's duration in seconds becomes that many control steps.
    """

    def __init__(
        self,
        segments: Sequence[Segment],
        quat: NDArray[np.float64],
        rng: np.random.Generator,
        style: HumanStyle | None = None,
        control_dt: float = CONTROL_DT,
    ) -> None:
        if not control_dt > 0:
            raise ValueError(f"control_dt must be positive, got {control_dt}")
        self.control_dt = control_dt
        self.segments = list(segments)
        self._rotation = Rotation.from_quat(np.asarray(quat, dtype=np.float64))
        self.rng = rng
        self.style = style or HumanStyle()
        self._index = -1
        self._goal: NDArray[np.float64] | None = None
        self._gripper = GRIPPER_OPEN

    @property
    def quat(self) -> NDArray[np.float64]:
        """The commanded orientation now, quaternion ``xyzw``."""
        return np.asarray(self._rotation.as_quat())

    @property
    def done(self) -> bool:
        """All segments played."""
        return self._index >= len(self.segments)

    def _start_segment(self, obs: Observation) -> None:
        self._index += 1
        self._tick = 0
        if self.done:
            return
        seg = self.segments[self._index]
        self._start = self._goal.copy() if self._goal is not None else obs.eef_pose.position.copy()
        self._start_rotation = self._rotation
        if seg.target is None:
            lo, hi = self.style.pause_range
            self._steps = (
                seg.hold_steps if seg.hold_steps is not None else int(self.rng.integers(lo, hi + 1))
            )
        else:
            target = seg.target(obs)
            distance = float(np.linalg.norm(target[:3] - self._start))
            speed = self.rng.uniform(*self.style.speed_range)
            turn = 0.0
            if len(target) == 7:
                turn = (Rotation.from_quat(target[3:7]) * self._start_rotation.inv()).magnitude()
            turn_speed = TURN_SPEED if seg.turn_speed is None else seg.turn_speed
            duration = max(distance / speed, turn / turn_speed)
            self._steps = max(3, int(np.ceil(duration / self.control_dt)))
        self._warp = self.rng.uniform(-self.style.time_warp, self.style.time_warp)
        self._wobble = self.rng.normal(0.0, self.style.noise, size=3)

    def act(self, obs: Observation) -> NDArray[np.float64]:
        """The next absolute EE-goal action (8 values) for ``obs``; holds once done."""
        if self._index < 0 or (not self.done and self._tick >= self._steps):
            self._start_segment(obs)
        if not self.done:
            seg = self.segments[self._index]
            self._tick += 1
            tau = self._tick / self._steps
            if seg.target is None:
                goal = self._start
            else:
                target = seg.target(obs)
                progress = warped_progress(tau, self._warp)
                # A small wobble that vanishes at both ends keeps key poses exact.
                wobble = self._wobble * np.sin(np.pi * tau)
                goal = self._start + progress * (target[:3] - self._start) + wobble
                if len(target) == 7:
                    ends = Rotation.from_quat(
                        np.stack([self._start_rotation.as_quat(), target[3:7]])
                    )
                    self._rotation = Slerp([0.0, 1.0], ends)(progress)
            self._goal = np.asarray(goal, dtype=np.float64)
            self._gripper = seg.gripper
        assert self._goal is not None
        return np.concatenate([self._goal, self.quat, [self._gripper]])
