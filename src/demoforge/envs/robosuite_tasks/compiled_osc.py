"""robosuite's OSC_POSE control step, its physics substeps run in compiled code.

robosuite runs its controller stack in Python at each of a control step's 20 physics
substeps, which made a control step several times MuJoCo's own cost
(benchmarks/results/env-speed.md). This module runs the same substeps in one numba-compiled
call: MuJoCo's ``mj_step1`` / ``mj_step2`` / ``mj_jacSite`` / ``mj_fullM`` from its C library,
and between them the equations of robosuite 1.5's ``OperationalSpaceController`` in
robosuite's order, with robosuite's own compiled ``opspace_matrices`` and
``orientation_error``. The trajectories are robosuite's, bit for bit.

What happens once a control step stays robosuite's Python: the composite controller sets its
goals (the OSC goal, the gripper's ramped command), skipping the refresh of the controllers'
Python copies of the state that absolute goals never read; the gripper controller's output,
which does not depend on the state, is clipped as ``Robot.control`` clips it. Only what our
tasks configure is supported (absolute world-frame goals, fixed impedance, no interpolators,
``lite_physics``, one arm); anything else is refused at its first step. What robosuite keeps
only for observers (its recent-torque and end-effector buffers) is not updated.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from numpy.typing import NDArray
from robosuite.utils.control_utils import opspace_matrices, orientation_error

from demoforge.errors import DependencyNotInstalled

NULLSPACE_KP = 10.0  # robosuite's nullspace_torques default joint_kp

# MuJoCo's C library as its Python package ships it (Linux, macOS, Windows)
_LIBRARY_NAMES = ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")
_LIBRARY = next(
    (path for name in _LIBRARY_NAMES for path in Path(mujoco.__file__).parent.glob(name)), None
)
# Its functions, bound by symbol name so that numba can cache the compiled loop. Pointers pass
# as 64-bit integers (numba's intp), which the x86-64 and AArch64 calling conventions pass as
# they pass pointers.
if _LIBRARY is not None:
    llvm.load_library_permanently(str(_LIBRARY))
_POINTER = numba.types.intp
_mj_step1: Any = numba.types.ExternalFunction("mj_step1", numba.types.void(_POINTER, _POINTER))
_mj_step2: Any = numba.types.ExternalFunction("mj_step2", numba.types.void(_POINTER, _POINTER))
_mj_jac_site: Any = numba.types.ExternalFunction(
    "mj_jacSite", numba.types.void(_POINTER, _POINTER, _POINTER, _POINTER, numba.types.int32)
)
_mj_full_m: Any = numba.types.ExternalFunction(
    "mj_fullM", numba.types.void(_POINTER, _POINTER, _POINTER)
)


@numba.njit(cache=True)
def _run_substeps(  # noqa: PLR0913 - one flat call, so that nothing of it runs in Python
    model: int,
    data: int,
    substeps: int,
    qpos: NDArray[np.float64],
    qvel: NDArray[np.float64],
    site_xpos: NDArray[np.float64],
    site_xmat: NDArray[np.float64],
    qm: NDArray[np.float64],
    qfrc_bias: NDArray[np.float64],
    ctrl: NDArray[np.float64],
    ref_site: int,
    base_site: int,
    qpos_index: NDArray[np.int64],
    qvel_index: NDArray[np.int64],
    actuators: NDArray[np.int64],
    ctrl_low: NDArray[np.float64],
    ctrl_high: NDArray[np.float64],
    goal_pos: NDArray[np.float64],
    goal_ori: NDArray[np.float64],
    kp: NDArray[np.float64],
    kd: NDArray[np.float64],
    initial_joint: NDArray[np.float64],
) -> None:
    nv = qvel.shape[0]
    dof = qvel_index.shape[0]
    jacp = np.zeros((3, nv))
    jacr = np.zeros((3, nv))
    base_jacp = np.zeros((3, nv))
    base_jacr = np.zeros((3, nv))
    full_mass = np.zeros((nv, nv))
    j_pos = np.empty((3, dof))  # overwritten whole at every substep
    j_ori = np.empty((3, dof))
    # Fortran order, as robosuite's ``M[idx, :][:, idx]`` comes out: BLAS then sums in its order
    mass = np.empty((dof, dof)).T
    joint_kv = math.sqrt(NULLSPACE_KP) * 2
    for _ in range(substeps):
        _mj_step1(model, data)
        # Controller.update / _update_single_reference: the reference site and the mass matrix
        _mj_jac_site(model, data, jacp.ctypes.data, jacr.ctypes.data, ref_site)
        ref_pos = site_xpos[ref_site].copy()
        ref_ori = site_xmat[ref_site].copy().reshape((3, 3))
        ref_pos_vel = np.dot(jacp, qvel)
        ref_ori_vel = np.dot(jacr, qvel)
        for column in range(dof):
            for row in range(3):
                j_pos[row, column] = jacp[row, qvel_index[column]]
                j_ori[row, column] = jacr[row, qvel_index[column]]
        j_full = np.vstack((j_pos, j_ori))
        joint_pos = qpos[qpos_index]
        joint_vel = qvel[qvel_index]
        _mj_full_m(model, full_mass.ctypes.data, qm.ctypes.data)
        for row in range(dof):
            for column in range(dof):
                mass[row, column] = full_mass[qvel_index[row], qvel_index[column]]
        # OperationalSpaceController.run_controller, absolute world-frame goal, uncoupled
        ori_error = orientation_error(goal_ori, ref_ori)
        position_error = goal_pos - ref_pos
        _mj_jac_site(model, data, base_jacp.ctypes.data, base_jacr.ctypes.data, base_site)
        vel_pos_error = -(ref_pos_vel - np.dot(base_jacp, qvel))
        desired_force = position_error * kp[0:3] + vel_pos_error * kd[0:3]
        vel_ori_error = -(ref_ori_vel - np.dot(base_jacr, qvel))
        desired_torque = ori_error * kp[3:6] + vel_ori_error * kd[3:6]
        _, lambda_pos, lambda_ori, nullspace_matrix = opspace_matrices(mass, j_full, j_pos, j_ori)
        wrench = np.concatenate(
            (np.dot(lambda_pos, desired_force), np.dot(lambda_ori, desired_torque))
        )
        torques = np.dot(j_full.T, wrench) + qfrc_bias[qvel_index]
        # control_utils.nullspace_torques
        pose_torques = np.dot(
            mass, NULLSPACE_KP * (initial_joint - joint_pos) - joint_kv * joint_vel
        )
        torques += np.dot(nullspace_matrix.T, pose_torques)
        for i in range(actuators.shape[0]):  # Robot.control clips to the actuators' ranges
            ctrl[actuators[i]] = min(max(torques[i], ctrl_low[i]), ctrl_high[i])
        _mj_step2(model, data)


class CompiledOSC:
    """Steps ``env`` (a robosuite single-arm env on OSC_POSE) one control step at a time.

    ``step(action)`` does to the simulation what robosuite's ``MujocoEnv.step`` does, and
    nothing of its observation or reward bookkeeping (our tasks read the state directly).
    robosuite builds new controllers at every reset, so they are looked up at every step.
    """

    def __init__(self, env: Any) -> None:
        if _LIBRARY is None:
            raise DependencyNotInstalled(
                f"the compiled control loop needs MuJoCo's C library ({' or '.join(_LIBRARY_NAMES)}"
                f" beside {mujoco.__file__}), which this MuJoCo install lacks; "
                "make the task with control_loop='robosuite'"
            )
        robot = env.robots[0]
        self._env = env
        self._checked: Any = None  # the arm controller last checked by _check_supported
        model = env.sim.model
        self._substeps = round(env.control_timestep / env.model_timestep)
        self._qpos_index = np.asarray(robot._ref_joint_pos_indexes, dtype=np.int64)
        self._qvel_index = np.asarray(robot._ref_joint_vel_indexes, dtype=np.int64)
        self._arm_actuators = np.asarray(robot._ref_actuators_indexes_dict["right"], np.int64)
        self._gripper_actuators = np.asarray(
            robot._ref_actuators_indexes_dict["right_gripper"], np.int64
        )
        ranges = model.actuator_ctrlrange
        self._arm_low = np.ascontiguousarray(ranges[self._arm_actuators, 0])
        self._arm_high = np.ascontiguousarray(ranges[self._arm_actuators, 1])
        self._gripper_range = ranges[self._gripper_actuators]
        arm = robot.part_controllers["right"]  # its sites are the robot model's, every reset
        self._ref_site = model.site_name2id(arm.ref_name)
        self._base_site = model.site_name2id(f"{arm.naming_prefix}{arm.part_name}_center")

    def step(self, action: NDArray[np.float64]) -> None:
        """One control step of ``action`` (robosuite's: goal position, rotation vector, gripper)."""
        env = self._env
        robot = env.robots[0]
        arm, gripper = robot.part_controllers["right"], robot.part_controllers["right_gripper"]
        if not arm.new_update:
            # Just reset: robosuite's first substep then runs on the state its controller cached
            # at the reset, before the scene was placed; its own step reproduces that exactly
            env.step(action)
            return
        if arm is not self._checked:
            self._check_supported(arm)
        robot.composite_controller.update_state()
        # set_goal would first refresh the controllers' Python copies of the state (Jacobians,
        # mass matrix); nothing of our goals reads them (absolute goals), so they are skipped
        arm.new_update = gripper.new_update = False
        robot.composite_controller.set_goal(action)
        data = env.sim.data
        data.ctrl[self._gripper_actuators] = np.clip(
            gripper.run_controller(), self._gripper_range[:, 0], self._gripper_range[:, 1]
        )
        raw = data._data
        _run_substeps(
            env.sim.model._model._address,
            raw._address,
            self._substeps,
            raw.qpos,
            raw.qvel,
            raw.site_xpos,
            raw.site_xmat,
            raw.qM,
            raw.qfrc_bias,
            raw.ctrl,
            self._ref_site,
            self._base_site,
            self._qpos_index,
            self._qvel_index,
            self._arm_actuators,
            self._arm_low,
            self._arm_high,
            np.ascontiguousarray(arm.goal_pos, dtype=np.float64),
            np.ascontiguousarray(arm.goal_ori, dtype=np.float64),
            np.ascontiguousarray(arm.kp, dtype=np.float64),
            np.ascontiguousarray(arm.kd, dtype=np.float64),
            np.ascontiguousarray(arm.initial_joint, dtype=np.float64),
        )
        arm.new_update = gripper.new_update = True  # as their run_controller leaves them
        env.timestep += 1
        env.cur_time += env.control_timestep

    def _check_supported(self, arm: Any) -> None:
        """Refuse a configuration whose equations :func:`_run_substeps` does not have."""
        env = self._env
        found = {
            "controller": type(arm).__name__,
            "input_type": arm.input_type,
            "input_ref_frame": arm.input_ref_frame,
            "impedance_mode": arm.impedance_mode,
            "control_ori": arm.use_ori,
            "uncouple_pos_ori": arm.uncoupling,
            "interpolators": (arm.interpolator_pos, arm.interpolator_ori),
            "lite_physics": env.lite_physics and arm.lite_physics,
            "robots": len(env.robots),
            "joints": (list(arm.qpos_index), list(arm.qvel_index)),
        }
        wanted = {
            **SUPPORTED,
            "robots": 1,
            "joints": (self._qpos_index.tolist(), self._qvel_index.tolist()),
        }
        differ = [f"{key}={found[key]!r}" for key in wanted if found[key] != wanted[key]]
        if differ:
            raise ValueError(
                "the compiled OSC step has the equations of one absolute world-frame OSC_POSE "
                f"arm with fixed impedance and lite physics; this env has {', '.join(differ)}"
            )
        self._checked = arm


SUPPORTED: dict[str, Any] = {  # the configuration _run_substeps has the equations of
    "controller": "OperationalSpaceController",
    "input_type": "absolute",
    "input_ref_frame": "world",
    "impedance_mode": "fixed",
    "control_ori": True,
    "uncouple_pos_ori": True,
    "interpolators": (None, None),
    "lite_physics": True,
}
