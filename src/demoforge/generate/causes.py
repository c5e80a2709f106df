"""Why a rollout failed, from what it recorded: whether the scene moved on its own.

A plan is made from the first observation. An object that then moves before the arm has
come near it (a walking block, a block knocked over by the one carried, a drawer that
slid) fails the plan through no fault of its shape: no check before the rollout could have
caught it. :func:`moved_before_touched` names such objects, among the solid free ones
(a drawer or a lid moved by its handle is far from its own origin when it is pushed).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from demoforge.core import Demo

NEAR = 0.05  # [m] the tool this near an object may be what moved it
MOVED = 0.01  # [m] an object displaced this far from where it started has moved


def moved_before_touched(demo: Demo, objects: Iterable[str]) -> tuple[str, ...]:
    """Those of ``objects`` that moved from their first pose while the tool was not yet near."""
    tool = demo.eef_poses[:, :3]
    moved = []
    for name in objects:
        positions = np.asarray(demo.object_poses[name])[:, :3]
        gone = np.linalg.norm(positions - positions[0], axis=1) > MOVED
        near = np.linalg.norm(positions - tool, axis=1) < NEAR
        first_near = int(np.argmax(near)) if near.any() else len(positions)
        if gone[:first_near].any():
            moved.append(name)
    return tuple(moved)
