"""Why a rollout failed, from what it recorded: whether the scene moved on its own.

A plan is made from the first observation. An object that then moves before the arm has
come near it (a walking block, a drawer that slid) fails the plan through no fault of its
shape: no check before the rollout could have caught it. :func:`moved_before_touched`
names such objects, among the solid free ones (a drawer or a lid moved by its handle is far
from its own origin when it is pushed). An object knocked by one the arm holds or pushes
has been touched: the plan moved it.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from demoforge.annotate.keyframes import AT_HAND, BESIDE
from demoforge.core import Demo

MOVED = 0.01  # [m] an object displaced this far from where it started has moved


def moved_before_touched(demo: Demo, objects: Iterable[str]) -> tuple[str, ...]:
    """Those of ``objects`` that moved before the arm came near them.

    Near: the tool, or an object at the tool (held or pushed), close to it.
    """
    tool = demo.eef_poses[:, :3]
    positions = {name: np.asarray(demo.object_poses[name])[:, :3] for name in objects}
    at_tool = {name: np.linalg.norm(p - tool, axis=1) < AT_HAND for name, p in positions.items()}
    moved = []
    for name, p in positions.items():
        near = at_tool[name].copy()
        for other, q in positions.items():
            if other != name:
                near |= at_tool[other] & (np.linalg.norm(p - q, axis=1) < BESIDE)
        gone = np.linalg.norm(p - p[0], axis=1) > MOVED
        first_near = int(np.argmax(near)) if near.any() else len(p)
        if gone[:first_near].any():
            moved.append(name)
    return tuple(moved)
