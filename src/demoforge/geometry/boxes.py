"""Oriented boxes, how deep a sphere or another box sinks into one, and a scene's shapes.

The plan validator's shapes: an object is its box, the fingers a sphere around the tool
frame. Depths are signed: positive is how far the shapes overlap [m], negative how far
apart they are (exactly for a sphere; for two boxes, along the separating axis that parts
them most, a lower bound of their distance).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from demoforge.core import Pose

_PARALLEL = 1e-9  # |a x b|² below this: the edges are parallel


@dataclass(frozen=True)
class Box:
    """An oriented box: its centre's pose and its half extents ``(3,)`` [m] along its axes."""

    name: str
    pose: Pose
    half_extents: NDArray[np.float64]

    def __post_init__(self) -> None:
        half = np.array(self.half_extents, dtype=np.float64, copy=True).reshape(-1)
        if half.shape != (3,) or not np.all(np.isfinite(half)) or np.any(half < 0):
            raise ValueError(f"half_extents must be 3 finite values >= 0, got {half}")
        half.setflags(write=False)
        object.__setattr__(self, "half_extents", half)

    @cached_property
    def axes(self) -> NDArray[np.float64]:
        """The box's axes in the world, one a row (its rotation's matrix, transposed)."""
        return np.asarray(self.pose.rotation.as_matrix().T)

    def moved(self, pose: Pose) -> Box:
        """The same box at ``pose``."""
        return Box(self.name, pose, self.half_extents)


def _outside(centre: ArrayLike, box: Box) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A point in ``box``'s frame, and how far beyond each pair of faces it lies (< 0: in)."""
    local = box.axes @ (np.asarray(centre, dtype=np.float64) - box.pose.position)
    return local, np.abs(local) - box.half_extents


def sphere_depth(centre: ArrayLike, radius: float, box: Box) -> float:
    """How deep a sphere sinks into ``box`` [m]; negative: the gap between them."""
    _, outside = _outside(centre, box)
    gap = float(np.linalg.norm(np.maximum(outside, 0.0)))
    if gap > 0.0:
        return radius - gap
    return radius - float(outside.max())  # inside: the way out is through the nearest face


def way_out(centre: ArrayLike, box: Box) -> NDArray[np.float64]:
    """The unit direction (world) from ``box`` out to the point ``centre``.

    Through the face it lies outside of (or, inside, the face it would leave by soonest).
    """
    local, outside = _outside(centre, box)
    if np.any(outside > 0.0):
        step = np.where(outside > 0.0, np.sign(local) * outside, 0.0)
    else:
        step = np.where(np.arange(3) == outside.argmax(), np.sign(local), 0.0)
    direction = step @ box.axes
    return np.asarray(direction / np.linalg.norm(direction), dtype=np.float64)


def box_depth(a: Box, b: Box) -> float:
    """How deep two boxes overlap [m] (separating axis theorem); negative: apart."""
    return box_overlap(a, b)[0]


def box_overlap(a: Box, b: Box) -> tuple[float, NDArray[np.float64]]:
    """:func:`box_depth`, and the unit axis (world) the boxes overlap least along.

    The axis points from ``a`` to ``b``: the way they would part soonest, so the face by
    which one entered the other.
    """
    axes_a, axes_b = a.axes, b.axes
    crosses = np.cross(axes_a[:, None, :], axes_b[None, :, :]).reshape(9, 3)
    lengths = np.linalg.norm(crosses, axis=1)
    apart = lengths**2 > _PARALLEL  # parallel edges' cross gives no axis
    candidates = np.concatenate([axes_a, axes_b, crosses[apart] / lengths[apart, None]])
    reach_a = np.abs(candidates @ axes_a.T) @ a.half_extents  # each box's extent along each
    reach = reach_a + np.abs(candidates @ axes_b.T) @ b.half_extents
    along = candidates @ (b.pose.position - a.pose.position)
    depths = reach - np.abs(along)
    least = int(np.argmin(depths))
    axis = candidates[least] if along[least] >= 0 else -candidates[least]
    return float(depths[least]), np.asarray(axis, dtype=np.float64)


Reach = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""Goal poses ``(N, 7)`` -> how far [m] the arm's best IK solution within its joint limits
leaves the tool from each."""


@dataclass(frozen=True)
class PlanGeometry:
    """What the validator knows of a scene, at its first observation.

    ``table_z`` [m]: the table top. ``boxes``: the solid objects (furniture with a drawer or
    a holder is left out: a box would fill its opening). ``finger_radius`` [m]: a sphere
    around the tool frame that the fingertips fill; ``finger_depth`` [m]: how far below the
    tool frame they reach. ``reach``: the arm's inverse kinematics (``None``: not checked).
    ``opening_axis``: the unit direction, in the tool frame, the fingers open along.
    """

    table_z: float
    boxes: tuple[Box, ...]
    finger_radius: float
    finger_depth: float
    reach: Reach | None = field(default=None, compare=False)
    opening_axis: NDArray[np.float64] = field(
        default_factory=lambda: np.array([0.0, 1.0, 0.0]), compare=False
    )
