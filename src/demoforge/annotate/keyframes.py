"""Key-frame detection on a recorded demo: gripper events, pauses, merging, anchors.

Pure functions on arrays; the heuristic annotator (:mod:`demoforge.annotate.heuristic`)
combines them. Steps are demo timesteps; speeds are [m/s], distances [m].
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from demoforge.core.demo import Demo


class FrameReason(StrEnum):
    """Why a step is a key frame."""

    START = "start"
    END = "end"
    GRIPPER_CLOSES = "gripper closes"
    GRIPPER_OPENS = "gripper opens"
    PAUSE = "pause"

    @property
    def priority(self) -> int:
        """Lower wins when frames merge: endpoints, then gripper events, then pauses."""
        if self in (FrameReason.START, FrameReason.END):
            return 0
        return 2 if self is FrameReason.PAUSE else 1


@dataclass(frozen=True)
class KeyFrame:
    """A key timestep, why it was chosen, and by how many steps jitter moved it."""

    timestep: int
    reason: FrameReason
    shift: int = 0


def gripper_events(commands: ArrayLike) -> list[KeyFrame]:
    """Steps whose gripper command (closed iff > 0) differs from the previous step's."""
    closed = np.asarray(commands, dtype=np.float64).reshape(-1) > 0.0
    changes = np.flatnonzero(closed[1:] != closed[:-1]) + 1
    return [
        KeyFrame(int(t), FrameReason.GRIPPER_CLOSES if closed[t] else FrameReason.GRIPPER_OPENS)
        for t in changes
    ]


def grasp_steps(commands: ArrayLike) -> list[int]:
    """The steps whose gripper command turns closed (:func:`gripper_events`' closings)."""
    return [f.timestep for f in gripper_events(commands) if f.reason is FrameReason.GRIPPER_CLOSES]


def ee_speeds(positions: ArrayLike, dt: float) -> NDArray[np.float64]:
    """EE speed [m/s] at each step ``(T,)``: ``|p[t+1] - p[t]| / dt``, the last repeated."""
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    if len(p) < 2:
        return np.zeros(len(p))
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / dt
    return np.append(speed, speed[-1])


def pause_frames(speeds: ArrayLike, threshold: float, min_steps: int) -> list[KeyFrame]:
    """One frame per run of ``>= min_steps`` steps below ``threshold``: its slowest step."""
    speed = np.asarray(speeds, dtype=np.float64).reshape(-1)
    slow = np.concatenate([[False], speed < threshold, [False]])
    edges = np.flatnonzero(slow[1:] != slow[:-1])
    frames = []
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if stop - start >= min_steps:
            frames.append(KeyFrame(int(start + np.argmin(speed[start:stop])), FrameReason.PAUSE))
    return frames


def jitter_frames(
    frames: list[KeyFrame], n_steps: int, jitter: int, rng: np.random.Generator
) -> list[KeyFrame]:
    """Shift each frame by a draw from ``[-jitter, jitter]``, kept inside ``1 .. n_steps-2``."""
    if jitter == 0:
        return list(frames)
    shifts = rng.integers(-jitter, jitter + 1, size=len(frames))
    out = []
    for frame, shift in zip(frames, shifts, strict=True):
        moved = int(np.clip(frame.timestep + shift, 1, max(1, n_steps - 2)))
        out.append(KeyFrame(moved, frame.reason, moved - frame.timestep))
    return out


def merge_key_frames(frames: list[KeyFrame], n_steps: int, merge_within: int) -> list[KeyFrame]:
    """The first and last step plus ``frames``, merged, sorted by timestep.

    Frames are taken by priority (endpoints, gripper events, pauses), earlier first; a frame
    closer than ``merge_within`` steps to one already taken is dropped. Frames outside
    ``1 .. n_steps-2`` are dropped (the endpoints stand for them).
    """
    ends = [KeyFrame(0, FrameReason.START)]
    if n_steps > 1:
        ends.append(KeyFrame(n_steps - 1, FrameReason.END))
    inner = [f for f in frames if 0 < f.timestep < n_steps - 1]
    taken = list(ends)
    for frame in sorted(inner, key=lambda f: (f.reason.priority, f.timestep)):
        if all(abs(frame.timestep - t.timestep) >= merge_within for t in taken):
            taken.append(frame)
    return sorted(taken, key=lambda f: f.timestep)


DRIFT_ALLOWANCE = 3.0
"""How far a drifting object may wander on its own, in units of ``median step x sqrt(t)``: a
planar random walk leaves that circle in about 0.2% of its steps."""


def free_drift(demo: Demo, name: str) -> float:
    """The step [m] object ``name`` takes on its own: its median step before the first grasp.

    Zero for a resting object; for a block on a random walk (``stack-walking``), its typical
    step. Before the gripper first closes the robot has moved nothing yet, and the median
    shrugs off a nudge on the way in.
    """
    closes = grasp_steps(demo.actions[:, 7])
    until = closes[0] if closes else len(demo)
    steps = np.linalg.norm(np.diff(demo.object_poses[name][:until, :3], axis=0), axis=1)
    return float(np.median(steps)) if len(steps) else 0.0


def unmoved_objects(demo: Demo, t: int, tolerance: float) -> list[str]:
    """Objects the robot has not moved by step ``t``.

    Those within ``tolerance`` [m] of their step-0 position, widened for an object that moves
    on its own by the drift it shows before the first grasp (:func:`free_drift`,
    :data:`DRIFT_ALLOWANCE`).
    """
    return [
        name
        for name, poses in demo.object_poses.items()
        if float(np.linalg.norm(poses[t, :3] - poses[0, :3]))
        < tolerance + DRIFT_ALLOWANCE * free_drift(demo, name) * np.sqrt(t)
    ]


def nearest_anchor(
    demo: Demo, t: int, tolerance: float, near: ArrayLike | None = None
) -> str | None:
    """The unmoved object (see :func:`unmoved_objects`) nearest ``near`` ``(3,)`` at step ``t``.

    ``near`` defaults to the EE's position at ``t``.
    """
    candidates = unmoved_objects(demo, t, tolerance)
    if not candidates:
        return None
    point = demo.eef_poses[t, :3] if near is None else np.asarray(near, dtype=np.float64)
    distances = [float(np.linalg.norm(demo.object_poses[n][t, :3] - point)) for n in candidates]
    return candidates[int(np.argmin(distances))]


AT_HAND = 0.05
"""[m] an object whose origin is this near the EE is at the hand: held, pushed, or just let go
(the hand may be what moved it)."""
BESIDE = 0.06
"""[m] two objects' origins this near may touch (4 cm blocks, corner to corner)."""


def moved_object_at_hand(demo: Demo, t: int, tolerance: float) -> str | None:
    """The object the robot has moved that is at the hand at step ``t``, alone.

    The moved object (not :func:`unmoved_objects`) nearest the EE, within :data:`AT_HAND`,
    when no unmoved object lies within :data:`BESIDE` of it; ``None`` otherwise. A block set
    down on another has that one beside it; a drawer's handle pulled out has nothing.
    """
    unmoved = set(unmoved_objects(demo, t, tolerance))
    ee = demo.eef_poses[t, :3]
    distances = {
        name: float(np.linalg.norm(poses[t, :3] - ee))
        for name, poses in demo.object_poses.items()
        if name not in unmoved
    }
    at = {name: d for name, d in distances.items() if d <= AT_HAND}
    if not at:
        return None
    held = min(at, key=at.__getitem__)
    here = demo.object_poses[held][t, :3]
    if any(np.linalg.norm(demo.object_poses[n][t, :3] - here) <= BESIDE for n in unmoved):
        return None
    return held


def last_grasp(commands: ArrayLike, t: int) -> int | None:
    """The last step at or before ``t`` where the gripper command turned closed, if any."""
    head = np.asarray(commands, dtype=np.float64).reshape(-1)[: t + 1]
    closes = grasp_steps(head)
    if closes:
        return closes[-1]
    return 0 if len(head) and head[0] > 0.0 else None  # closed from the start
