"""Check a planned trajectory before it moves anything: reach, table, collisions.

A warped plan can be doomed before it runs: a goal the arm cannot reach (or only past a
joint limit), fingertips driven through the table, fingers or a carried object swept
through another object. :func:`check_plan` finds these from the plan's goals alone, with
simple shapes (:class:`~demoforge.geometry.boxes.PlanGeometry`, which a task env
gives: each solid object a box, the fingers a sphere around
the tool frame) and the arm's own inverse kinematics (``reach``), before a rollout spends
simulator seconds or an operator's minutes. No motion planning: a plan is accepted or not.

Reach is asked where the arm must get to (:func:`reach_steps`): where the plan stands
still, in a plan that never works the gripper; in one that does, where the gripper opens or
closes and where a standing goal is at an object, up to the last gripper change. A standing
goal in free air (a lift's via point) out of reach only bends the path: the arm heads for
it, then for the next (the heuristic annotation's lift toward a far-edge target). What
follows the last gripper change is the retreat from the finished work: out of reach it only
stops the arm short, and in simulation the rollout ends at the success before it.

The object a grasp closes on is the one the fingers are in at the close command; it is
carried (its box moves with the tool) until the next open command puts it down. The fingers
may touch the object they are about to grasp, the one they carry, and one they have put
down (they may push it on, inside a drawer they close; where it went, a box cannot tell),
but they must not leave what they put down sideways along their opening axis: one finger
then pushes it along (MimicGen's straight bridge at table height, off a placed block to the
next one). Anything else they, or the carried object, sink into by more than a tolerance is
a collision, except the carried object set down from above onto another: the one below
stops it. The carried object is checked against every other object, placed ones too.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from demoforge.core.pose import Pose
from demoforge.geometry.boxes import Box, PlanGeometry, box_overlap, sphere_depth, way_out

REACH_TOLERANCE = 0.01  # [m] a goal the arm's IK misses by more is out of reach
TABLE_TOLERANCE = 0.005  # [m] fingertips this far below the table top are through it
COLLISION_TOLERANCE = 0.005  # [m] the fingers or a carried object sunk deeper collide
# A carried object entering another through its top face (least overlap within 45° of
# vertical) is being set down on it: a plan presses it into the one below (the source
# demo's goal lies below it, MimicGen's noise deeper); up to this deep [m] it only stops.
SET_DOWN_COS = np.cos(np.pi / 4)
SET_DOWN_DEPTH = 0.02
# Open fingers leaving what they put down by a face within 45° of their opening axis push
# it with one finger; up, or along the fingers' plane, they slide off it.
PUSH_COS = np.cos(np.pi / 4)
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


def reach_steps(actions: NDArray[np.float64], geometry: PlanGeometry) -> NDArray[np.int64]:
    """The steps whose goal the arm must get to for the plan to work (see the module's note).

    A plan that never works the gripper: every one of its :func:`dwell_steps`. One that
    does: up to its last gripper change, those where the gripper changes and the standing
    goals near an object (where the fingers act on it).
    """
    steps = dwell_steps(actions)
    changes = _grip_changes(actions)
    if not len(changes):
        return steps
    near = np.array([
        any(sphere_depth(actions[t, :3], geometry.finger_radius, box) > -GRASP_REACH
            for box in geometry.boxes)
        for t in steps
    ], dtype=bool)  # fmt: skip
    acts = np.isin(steps, changes) | near
    return steps[acts & (steps <= changes[-1])]


def _grip_changes(actions: NDArray[np.float64]) -> NDArray[np.int64]:
    """The steps where the gripper command turns (open to close, or back)."""
    return np.flatnonzero(np.diff(np.sign(actions[:, 7])) != 0) + 1


def _unreachable(actions: NDArray[np.float64], geometry: PlanGeometry) -> list[Violation]:
    if geometry.reach is None:
        return []
    steps = reach_steps(actions, geometry)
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
    leaving: set[str] = set()  # put down, and the fingers not out of it yet
    grip = Pose.identity()  # the carried box's pose in the tool frame
    upcoming: dict[int, str | None] = {}  # a close command's step: what it will grasp
    for t, tool in enumerate(tools):
        exempt: str | None = None
        if t and closed[t - 1] and not closed[t] and carried is not None:
            placed.add(carried)  # put down where the tool has it
            leaving.add(carried)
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
            if len(later):
                close = int(later[0])
                if close not in upcoming:  # the boxes stand still till then
                    upcoming[close] = _grasped(tools[close].position, boxes, geometry.finger_radius)
                exempt = upcoming[close]
        for name, box in boxes.items():
            if name == exempt:
                continue
            if carried is not None and (detail := _carried_into(boxes[carried], box)):
                return [_collision(t, detail)]
            depth = sphere_depth(tool.position, geometry.finger_radius, box)
            if name in leaving and depth <= COLLISION_TOLERANCE:
                leaving.discard(name)  # out of it: from now on the fingers may push it on
                out = tool.rotation.inv().apply(way_out(tool.position, box))
                if abs(out @ geometry.opening_axis) > PUSH_COS:
                    detail = f"the open fingers slide off the put-down {name} and push it"
                    return [_collision(t, detail)]
            elif depth > COLLISION_TOLERANCE and name not in placed:
                return [_collision(t, f"the fingers sink {1000 * depth:.0f} mm into {name}")]
    return []


def _carried_into(carried: Box, other: Box) -> str:
    """What is wrong with where the carried box is against ``other`` ("": nothing)."""
    depth, axis = box_overlap(carried, other)
    if depth <= COLLISION_TOLERANCE:
        return ""
    if axis[2] < -SET_DOWN_COS and depth <= SET_DOWN_DEPTH:
        return ""  # set down onto it from above: the one below stops it
    return f"the carried {carried.name} sinks {1000 * depth:.0f} mm into {other.name}"


def _collision(step: int, detail: str) -> Violation:
    return Violation(ViolationKind.COLLISION, step, detail)


def _grasped(fingers: NDArray[np.float64], boxes: dict[str, Box], radius: float) -> str | None:
    """The object the fingers are in (or nearest, within ``GRASP_REACH``), if any."""
    if not boxes:
        return None
    depth, name = max((sphere_depth(fingers, radius, box), name) for name, box in boxes.items())
    return name if depth > -GRASP_REACH else None
