"""Check a planned trajectory before it moves anything: reach, table, collisions.

A warped plan can be doomed before it runs: a goal the arm cannot reach (or only past a
joint limit), fingertips driven through the table, fingers or a carried object swept
through another object. :func:`check_plan` finds these from the plan's goals alone, with
simple shapes (:class:`~demoforge.geometry.boxes.PlanGeometry`, which a task env
gives: each solid object a box, the fingers a sphere around
the tool frame) and the arm's own inverse kinematics (``reach``), before a rollout spends
simulator seconds or an operator's minutes. No motion planning: a plan is accepted or not.

Reach is asked where the arm must get to (:func:`dwell_steps`) up to the plan's last
gripper change. What follows it is the retreat from the finished work: a retreat goal out
of reach only stops the arm short of it, and in simulation the rollout ends at the success
before it (the heuristic annotation's lift over a target at the table's far edge).

The object a grasp closes on is the one the fingers are in at the close command; it is
carried (its box moves with the tool) until the next open command puts it down. The fingers
may touch the object they are about to grasp, the one they carry, and one they have put
down (they may push it on, inside a drawer they close; where it went, a box cannot tell);
anything else they, or the carried object, sink into by more than a tolerance is a
collision. The carried object is checked against every other object, placed ones too.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from demoforge.core.pose import Pose
from demoforge.geometry.boxes import Box, PlanGeometry, box_depth, sphere_depth

REACH_TOLERANCE = 0.01  # [m] a goal the arm's IK misses by more is out of reach
TABLE_TOLERANCE = 0.005  # [m] fingertips this far below the table top are through it
COLLISION_TOLERANCE = 0.005  # [m] the fingers sunk deeper into an object collide with it
# [m] a carried object sunk deeper into another collides: a plan that sets a block down
# presses it a few millimetres into the one below (the source demo's goal lies below it)
CARRIED_TOLERANCE = 0.01
GRASP_REACH = 0.02  # [m] at a close command, an object this near the fingers is grasped
DWELL_SPEED = 0.002  # [m/step] a goal moving slower than this is one the arm must reach
DWELL_EVERY = 5  # of a run of standing goals, the arm's IK is asked every this many


class ValidateMode(StrEnum):
    """What a generation run does with a plan :func:`check_plan` finds fault with."""

    OFF = "off"  # no check
    WARN = "warn"  # check, journal the verdict, roll the plan out anyway
    REJECT = "reject"  # check; a faulty plan is a failed attempt, never rolled out


class ViolationKind(StrEnum):
    """What is wrong with a plan."""

    UNREACHABLE = "unreachable"  # the arm's IK misses the goal (out of reach, or past a limit)
    BELOW_TABLE = "below_table"  # the fingertips go through the table top
    COLLISION = "collision"  # the fingers or a carried object sink into another object


@dataclass(frozen=True)
class Violation:
    """One fault, at the plan step it happens first."""

    kind: ViolationKind
    step: int
    detail: str

    def __str__(self) -> str:
        return f"{self.kind.value} at step {self.step}: {self.detail}"


def check_plan(actions: NDArray[np.float64], geometry: PlanGeometry) -> tuple[Violation, ...]:
    """Every kind of fault of ``actions`` ``(T, 8)`` (absolute goals), the first of each.

    An empty result accepts the plan.
    """
    actions = np.asarray(actions, dtype=np.float64)
    if actions.ndim != 2 or actions.shape[1] != 8 or not np.all(np.isfinite(actions)):
        raise ValueError(f"actions must be finite (T, 8), got shape {actions.shape}")
    found = [
        *_unreachable(actions, geometry),
        *_below_table(actions, geometry),
        *_collisions(actions, geometry),
    ]
    return tuple(found)


def dwell_steps(actions: NDArray[np.float64]) -> NDArray[np.int64]:
    """The steps whose goal the arm must really reach.

    Those where the goal (nearly) stands (the first and every ``DWELL_EVERY``-th step of each
    such run), where the
    gripper command changes, and the last. A goal the plan sweeps past is only a direction
    the controller moves in: the arm may lag behind it, or never get there.
    """
    speed = np.linalg.norm(np.diff(actions[:, :3], axis=0), axis=1)
    standing = np.r_[speed < DWELL_SPEED, True]
    starts = np.flatnonzero(standing & ~np.r_[False, standing[:-1]])
    runs = np.cumsum(np.r_[0, np.diff(np.flatnonzero(standing)) > 1])  # run of each still step
    still = np.flatnonzero(standing)
    offset = still - starts[runs]  # steps since its run started
    still = still[offset % DWELL_EVERY == 0]
    return np.unique(np.r_[still, _grip_changes(actions), len(actions) - 1]).astype(np.int64)


def _grip_changes(actions: NDArray[np.float64]) -> NDArray[np.int64]:
    """The steps where the gripper command turns (open to close, or back)."""
    return np.flatnonzero(np.diff(np.sign(actions[:, 7])) != 0) + 1


def _unreachable(actions: NDArray[np.float64], geometry: PlanGeometry) -> list[Violation]:
    if geometry.reach is None:
        return []
    steps = dwell_steps(actions)
    changes = _grip_changes(actions)
    if len(changes):  # the goals after the last gripper change are the retreat: see above
        steps = steps[steps <= changes[-1]]
    misses = np.asarray(geometry.reach(actions[steps, :7]), dtype=np.float64)
    bad = np.flatnonzero(misses > REACH_TOLERANCE)
    if not len(bad):
        return []
    i = int(bad[0])
    return [
        Violation(
            ViolationKind.UNREACHABLE,
            int(steps[i]),
            f"the arm's IK misses the goal {np.round(actions[steps[i], :3], 3).tolist()} by "
            f"{1000 * misses[i]:.0f} mm ({len(bad)} of {len(steps)} checked goals)",
        )
    ]


def _below_table(actions: NDArray[np.float64], geometry: PlanGeometry) -> list[Violation]:
    tips = actions[:, 2] - geometry.finger_depth
    low = np.flatnonzero(tips < geometry.table_z - TABLE_TOLERANCE)
    if not len(low):
        return []
    t = int(low[0])
    return [
        Violation(
            ViolationKind.BELOW_TABLE,
            t,
            f"the fingertips go {1000 * (geometry.table_z - tips.min()):.0f} mm below the table",
        )
    ]


def _collisions(actions: NDArray[np.float64], geometry: PlanGeometry) -> list[Violation]:
    boxes = {box.name: box for box in geometry.boxes}
    closed = actions[:, 7] > 0
    closes = np.flatnonzero(closed & ~np.r_[False, closed[:-1]])  # where close commands start
    tools = [Pose.from_pos_quat(action[:7]) for action in actions]
    carried: str | None = None
    placed: set[str] = set()  # put down: the fingers may push it on (a drawer, a pot)
    grip = Pose.identity()  # the carried box's pose in the tool frame
    for t, tool in enumerate(tools):
        exempt: str | None = None
        if t and closed[t - 1] and not closed[t] and carried is not None:
            placed.add(carried)  # put down where the tool has it
            carried = None
        if t in closes:
            carried = _grasped(tool.position, boxes, geometry.finger_radius)
            if carried is not None:
                grip = tool.inv() @ boxes[carried].pose
        if carried is not None:
            boxes[carried] = boxes[carried].moved(tool @ grip)
            exempt = carried
        else:  # the fingers may touch what the next close command will grasp
            later = closes[closes >= t]
            exempt = (_grasped(tools[int(later[0])].position, boxes, geometry.finger_radius)
                      if len(later) else None)  # fmt: skip
        for name, box in boxes.items():
            if name == exempt:
                continue
            if (
                carried is not None
                and (depth := box_depth(boxes[carried], box)) > CARRIED_TOLERANCE
            ):
                detail = f"the carried {carried} sinks {1000 * depth:.0f} mm into {name}"
                return [_collision(t, detail)]
            depth = sphere_depth(tool.position, geometry.finger_radius, box)
            if depth > COLLISION_TOLERANCE and name not in placed:
                return [_collision(t, f"the fingers sink {1000 * depth:.0f} mm into {name}")]
    return []


def _collision(step: int, detail: str) -> Violation:
    return Violation(ViolationKind.COLLISION, step, detail)


def _grasped(fingers: NDArray[np.float64], boxes: dict[str, Box], radius: float) -> str | None:
    """The object the fingers are in (or nearest, within ``GRASP_REACH``), if any."""
    if not boxes:
        return None
    depth, name = max((sphere_depth(fingers, radius, box), name) for name, box in boxes.items())
    return name if depth > -GRASP_REACH else None
