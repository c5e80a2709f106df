"""The block tasks' Panda, for the plan validator: where its IK can put the gripper.

A pybullet client of its own (no GUI, nothing of an episode's world) loads the same URDF as
the task and asks pybullet's IK what panda-gym's controller asks it: the end-effector link
at a position, pointing down. The solution is clipped to the arm's joint limits and its
forward kinematics says how far the gripper ends from the goal.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from demoforge.envs.quiet import ctrl_c_deferred

EE_LINK = 11  # panda-gym's end-effector link (between the fingertips)
ARM_JOINTS = 7  # the first seven joints move the arm; the fingers follow
DOWN = (1.0, 0.0, 0.0, 0.0)  # xyzw: the gripper pointing down, as panda-gym commands it
NEUTRAL = (0.00, 0.41, 0.00, -1.85, 0.00, 2.26, 0.79)  # panda-gym's rest pose


class PandaReach:
    """``reach(poses)``: how far [m] the Panda's gripper ends from each goal position."""

    def __init__(self, urdf: str, base_position: NDArray[np.float64]) -> None:
        import pybullet as p
        from pybullet_utils.bullet_client import BulletClient

        with ctrl_c_deferred():  # a half-made client complains when it is collected
            self._client = BulletClient(connection_mode=p.DIRECT)
        self._robot = self._client.loadURDF(
            urdf, basePosition=base_position.tolist(), useFixedBase=True
        )
        info = [self._client.getJointInfo(self._robot, j) for j in range(ARM_JOINTS)]
        self._low = np.array([i[8] for i in info])
        self._high = np.array([i[9] for i in info])

    def __call__(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """The miss [m] of each goal ``(N, 7)`` (its position; the gripper points down)."""
        client, robot = self._client, self._robot
        misses = np.empty(len(poses))
        for i, goal in enumerate(np.asarray(poses, dtype=np.float64)[:, :3]):
            for j, q in enumerate(NEUTRAL):  # each goal from the rest pose, as a fresh episode
                client.resetJointState(robot, j, q)
            solution = client.calculateInverseKinematics(
                robot, EE_LINK, goal.tolist(), DOWN, maxNumIterations=200, residualThreshold=1e-5
            )
            arm = np.clip(np.asarray(solution[:ARM_JOINTS]), self._low, self._high)
            for j, q in enumerate(arm):
                client.resetJointState(robot, j, float(q))
            reached = np.asarray(
                client.getLinkState(robot, EE_LINK, computeForwardKinematics=True)[0]
            )
            misses[i] = float(np.linalg.norm(reached - goal))
        return misses

    def close(self) -> None:
        """Disconnect its pybullet client."""
        self._client.disconnect()
