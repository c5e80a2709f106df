"""The robosuite arms, for the plan validator: reach by IK, and the solid objects' boxes.

IK runs on a copy of the episode's MuJoCo state (the episode itself is not touched):
damped least squares on the grip site's Jacobian over the arm's joints, each step clipped to
the joint limits, from the arm's pose at the first observation and then from the previous
goal's solution (a plan's goals follow one another), and again from the first pose when
that misses. A goal's miss is the site's distance
from where it must be, plus 0.1 m per radian of orientation left over (what a turn costs at
the fingertips).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Pose
from demoforge.geometry.boxes import Box

IK_ITERATIONS = 100
IK_DAMPING = 0.05  # λ of damped least squares [m, rad]
IK_STEP = 0.2  # [rad] the largest joint change of one iteration
IK_DONE = 1e-4  # [m] (and rad): close enough
LEVER = 0.1  # [m] per radian: the orientation error's share of a miss
IK_RETRY = 0.005  # [m] a miss above this is solved again from the first observation's pose


class ArmReach:
    """``reach(poses)``: how far [m] the arm's IK leaves the tool from each goal pose."""

    def __init__(self, env: Any) -> None:
        self._env = env
        robot = env._robot
        self._model = env.sim.model._model
        self._site = int(robot.eef_site_id["right"])
        self._qpos = np.asarray(robot._ref_joint_pos_indexes)
        self._dofs = np.asarray(robot._ref_joint_vel_indexes)
        joints = np.asarray(robot.joint_indexes)
        limited = self._model.jnt_limited[joints].astype(bool)
        low, high = self._model.jnt_range[joints].T
        self._low = np.where(limited, low, -np.inf)
        self._high = np.where(limited, high, np.inf)

    def __call__(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """The miss [m] of each goal ``(N, 7)`` of the tool frame."""
        model = self._model
        data = mujoco.MjData(model)
        data.qpos[:] = self._env.sim.data.qpos
        start = data.qpos[self._qpos].copy()
        q = start
        misses = np.empty(len(poses))
        for i, goal in enumerate(np.asarray(poses, dtype=np.float64)):
            solved, misses[i] = self._solve(data, goal, q)
            if misses[i] > IK_RETRY and q is not start:  # stuck where the last goal left it
                again, miss = self._solve(data, goal, start)
                if miss < misses[i]:
                    solved, misses[i] = again, miss
            q = solved
        return misses

    def _solve(
        self, data: Any, goal: NDArray[np.float64], q: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], float]:
        """Joint positions for ``goal`` from ``q``, and their miss."""
        model = self._model
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        rotation = Rotation.from_quat(goal[3:7])
        target = self._env.tool.site_goal(goal[:3], rotation)
        for _ in range(IK_ITERATIONS):
            error = self._error(data, q, target, rotation)
            if np.abs(error).max() < IK_DONE:
                break
            mujoco.mj_jacSite(model, data, jacp, jacr, self._site)
            jac = np.vstack([jacp, jacr])[:, self._dofs]
            step = jac.T @ np.linalg.solve(jac @ jac.T + IK_DAMPING**2 * np.eye(6), error)
            step *= min(1.0, IK_STEP / max(np.abs(step).max(), 1e-12))
            q = np.clip(q + step, self._low, self._high)
        else:  # out of iterations: the miss of the joint positions returned
            error = self._error(data, q, target, rotation)
        return q, float(np.linalg.norm(error[:3]) + LEVER * np.linalg.norm(error[3:]))

    def _error(
        self, data: Any, q: NDArray[np.float64], target: NDArray[np.float64], rotation: Rotation
    ) -> NDArray[np.float64]:
        """The grip site's position and orientation error at joint positions ``q``."""
        data.qpos[self._qpos] = q
        mujoco.mj_kinematics(self._model, data)
        mujoco.mj_comPos(self._model, data)
        site = Rotation.from_matrix(data.site_xmat[self._site].reshape(3, 3))
        return np.r_[target - data.site_xpos[self._site], (rotation * site.inv()).as_rotvec()]


def body_box(sim: Any, body: str) -> Box:
    """The box around all of ``body``'s colliding geoms, in the body's frame, at its pose now.

    Each geom is bounded by MuJoCo's own box for it (``geom_aabb``, in the geom's frame).
    """
    model, data = sim.model._model, sim.data._data
    index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * 3)).reshape(3, -1).T
    corners = []
    for geom in np.flatnonzero(model.geom_bodyid == index):
        if not (model.geom_contype[geom] or model.geom_conaffinity[geom]):
            continue  # drawn only: nothing collides with it
        centre, half = model.geom_aabb[geom, :3], model.geom_aabb[geom, 3:]  # in the geom's frame
        rotation = Rotation.from_quat(model.geom_quat[geom], scalar_first=True)
        corners.append(model.geom_pos[geom] + rotation.apply(centre + signs * half))
    points = np.concatenate(corners)
    low, high = points.min(axis=0), points.max(axis=0)
    frame = Pose(np.array(data.xpos[index]),
                 Rotation.from_quat(data.xquat[index], scalar_first=True))  # fmt: skip
    return Box(body, frame @ Pose.from_position((low + high) / 2), (high - low) / 2)
