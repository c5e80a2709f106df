"""Hand-built demos for the annotator tests."""

from __future__ import annotations

import numpy as np

from demoforge.core import Pose
from demoforge.core.demo import Demo, Scene

QUAT = (0.0, 0.0, 0.0, 1.0)


def drawer_pull_demo() -> Demo:
    """A hand that grasps a drawer's handle at step 4, pulls it 13 cm out and lets go at 9.

    The cabinet's origin lies 32 cm from the pulled-out handle, the mug's 24 cm: by the hand,
    the mug is the nearer.
    """
    handle_y = [0.13] * 5 + [0.10, 0.06, 0.02] + [0.0] * 6
    hand = np.array([[0.0, y, 0.92, *QUAT] for y in handle_y])
    objects = {
        "cabinet": np.tile([0.0, 0.3, 0.805, *QUAT], (14, 1)),
        "drawer_handle": hand.copy(),
        "mug": np.tile([0.04, -0.21, 0.83, *QUAT], (14, 1)),
    }
    gripper = np.array([-1.0] * 4 + [1.0] * 5 + [-1.0] * 5)[:, None]
    scene = Scene("mug-cleanup", {k: Pose.from_pos_quat(v[0]) for k, v in objects.items()})
    return Demo("mug-cleanup", scene, hand, np.full(14, 0.04), np.hstack([hand, gripper]),
                objects)  # fmt: skip
