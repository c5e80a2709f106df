"""Warp a demo's end-effector trajectory through new key poses (paper §III-C).

The plan for one segment (:func:`plan_segment_warp`, re-exported here) is pure geometry on
the segment's endpoints; this module executes it on a ``(n, 7)`` pose array (position [m] +
quaternion ``xyzw``):

- positions go through the planned map, ``x_i ↦ scale · R x_i + t + s_i · end_correction``
  with the segment's normalised time ``s_i = i / (n - 1)`` (the correction is rounding noise
  except in the translation-only case, see :mod:`demoforge.geometry.segment_warp`);
- rotations: ``ΔR_0 = R_new,0 R_demo,0^-1``, ``ΔR_T = R_new,T R_demo,T^-1``, ``ΔR_s`` the
  slerp between them at ``s_i``, and ``R_new,i = ΔR_s R_demo,i``.

:func:`warp_trajectory` does this for every pair of consecutive key timesteps; a shared key
timestep ends one segment and starts the next, and both put the same key pose there.
Gripper commands follow the demo and are not handled here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from demoforge.geometry.poses import (
    make_quaternions_continuous,
    pose_array,
    validate_pose_array,
    validate_pose_vector,
)
from demoforge.geometry.segment_warp import (
    MIN_SEGMENT_LENGTH,
    SegmentWarp,
    WarpKind,
    base_rotation,
    optimal_roll,
    plan_segment_warp,
    roll_objective_coefficients,
)

__all__ = [
    "MIN_SEGMENT_LENGTH",
    "SegmentWarp",
    "WarpKind",
    "WarpedSegment",
    "WarpedTrajectory",
    "base_rotation",
    "optimal_roll",
    "plan_segment_warp",
    "roll_objective_coefficients",
    "warp_trajectory",
    "warp_trajectory_segment",
    "warp_trajectory_segments",
]

_SINGLE_STEP_ATOL = 1e-9  # [m] and [rad]: a one-step segment's two endpoints must agree


@dataclass(frozen=True, eq=False)
class WarpedSegment:
    """One warped segment: ``poses`` ``(n, 7)`` and the ``warp`` its positions went through."""

    poses: NDArray[np.float64]
    warp: SegmentWarp


@dataclass(frozen=True, eq=False)
class WarpedTrajectory:
    """A warped trajectory ``poses`` ``(T, 7)`` and the warp of each key segment, in order."""

    poses: NDArray[np.float64]
    warps: tuple[SegmentWarp, ...]


def _single_step(
    demo: NDArray[np.float64], start: NDArray[np.float64], end: NDArray[np.float64]
) -> WarpedSegment:
    """Warp a one-step segment: its one row becomes ``new_start`` (== ``new_end``)."""
    gap_m = float(np.linalg.norm(end[:3] - start[:3]))
    gap_rad = float((Rotation.from_quat(start[3:]).inv() * Rotation.from_quat(end[3:])).magnitude())
    if gap_m > _SINGLE_STEP_ATOL or gap_rad > _SINGLE_STEP_ATOL:
        raise ValueError(
            "a single-step segment (demo_poses of shape (1, 7)) needs new_start == new_end, "
            f"got them {gap_m:.3g} m and {gap_rad:.3g} rad apart"
        )
    warp = plan_segment_warp(demo[0, :3], demo[0, :3], start[:3], start[:3])
    return WarpedSegment(pose_array(start[None, :3], Rotation.from_quat(start[None, 3:])), warp)


def _warp_segments(
    demo: NDArray[np.float64], keys: NDArray[np.int64], new_keys: NDArray[np.float64]
) -> tuple[NDArray[np.float64], tuple[SegmentWarp, ...]]:
    """Warp every segment ``[keys[i], keys[i+1]]`` of ``demo`` at once (segments of >= 2 rows).

    Row ``keys[i]`` belongs to segment ``i`` at ``s = 0`` (so it is ``new_keys[i]``) and the
    last row to the last segment at ``s = 1``. ``ΔR_s`` is the slerp
    ``ΔR_0 · exp(s · log(ΔR_0^-1 ΔR_T))``, for all rows in one scipy call.
    """
    n = len(demo)
    segment = np.minimum(np.searchsorted(keys, np.arange(n), side="right") - 1, len(keys) - 2)
    start, end = keys[segment], keys[segment + 1]
    s = (np.arange(n) - start) / (end - start)  # normalised time within the row's segment
    warps = tuple(
        plan_segment_warp(demo[k0, :3], demo[k1, :3], new_keys[i, :3], new_keys[i + 1, :3])
        for i, (k0, k1) in enumerate(zip(keys[:-1], keys[1:], strict=True))
    )
    positions = np.empty((n, 3))
    for i, warp in enumerate(warps):
        rows = segment == i
        positions[rows] = warp.apply(demo[rows, :3]) + s[rows, None] * warp.end_correction
    demo_rotations = Rotation.from_quat(demo[:, 3:])
    new_rotations = Rotation.from_quat(new_keys[:, 3:])
    delta_start = new_rotations[:-1] * demo_rotations[keys[:-1]].inv()  # ΔR_0 per segment
    delta_end = new_rotations[1:] * demo_rotations[keys[1:]].inv()  # ΔR_T per segment
    turn = (delta_start.inv() * delta_end).as_rotvec()  # the slerp's shortest arc
    delta = delta_start[segment] * Rotation.from_rotvec(s[:, None] * turn[segment])
    return pose_array(positions, delta * demo_rotations), warps


def warp_trajectory_segment(
    demo_poses: ArrayLike, new_start: ArrayLike, new_end: ArrayLike
) -> WarpedSegment:
    """Warp a demo segment ``(n, 7)`` so it starts at ``new_start`` and ends at ``new_end`` (7,).

    Row 0 of the result is ``new_start`` and row ``n - 1`` is ``new_end`` (to rounding);
    the rows between follow the demo through the planned warp. For ``n == 1`` the single
    row is ``new_start``, which must then equal ``new_end``. Quaternions are canonical
    (non-negative scalar part).
    """
    demo = validate_pose_array(demo_poses, name="demo_poses")
    start = validate_pose_vector(new_start, name="new_start")
    end = validate_pose_vector(new_end, name="new_end")
    if len(demo) == 1:
        return _single_step(demo, start, end)
    keys = np.array([0, len(demo) - 1])
    poses, (warp,) = _warp_segments(demo, keys, np.stack([start, end]))
    return WarpedSegment(poses, warp)


def _check_key_timesteps(key_timesteps: ArrayLike, n_steps: int) -> NDArray[np.int64]:
    keys = np.asarray(key_timesteps)
    if keys.ndim != 1 or keys.size == 0:
        raise ValueError(f"key_timesteps must be a non-empty 1-D sequence, got shape {keys.shape}")
    if not np.issubdtype(keys.dtype, np.integer):
        raise ValueError(f"key_timesteps must be integers, got dtype {keys.dtype}: {keys.tolist()}")
    if keys[0] != 0 or keys[-1] != n_steps - 1:
        raise ValueError(
            f"key_timesteps must start at 0 and end at the demo's last step {n_steps - 1}, "
            f"got {keys.tolist()}"
        )
    if np.any(np.diff(keys) <= 0):
        raise ValueError(f"key_timesteps must be strictly increasing, got {keys.tolist()}")
    return keys.astype(np.int64)


def warp_trajectory_segments(
    demo_poses: ArrayLike, key_timesteps: ArrayLike, new_key_poses: ArrayLike
) -> WarpedTrajectory:
    """Warp ``demo_poses`` ``(T, 7)`` through ``new_key_poses`` ``(K, 7)``, keeping the warps.

    ``key_timesteps`` ``(K,)`` are strictly increasing ints from ``0`` to ``T - 1``; key pose
    ``k`` lands on step ``key_timesteps[k]``. Each segment ``[k_i, k_{i+1}]`` is warped by
    :func:`warp_trajectory_segment`. Quaternions of the result are made sign-continuous
    along the trajectory, starting from a canonical first quaternion.
    """
    demo = validate_pose_array(demo_poses, name="demo_poses")
    keys = _check_key_timesteps(key_timesteps, len(demo))
    new_keys = validate_pose_array(new_key_poses, name="new_key_poses")
    if len(new_keys) != len(keys):
        raise ValueError(
            f"new_key_poses must have one row per key timestep ({len(keys)}), "
            f"got shape {new_keys.shape}"
        )
    if len(keys) == 1:  # a one-step demo: its only key pose is the whole trajectory
        segment = warp_trajectory_segment(demo, new_keys[0], new_keys[0])
        return WarpedTrajectory(segment.poses, (segment.warp,))
    poses, warps = _warp_segments(demo, keys, new_keys)
    return WarpedTrajectory(make_quaternions_continuous(poses), warps)


def warp_trajectory(
    demo_poses: ArrayLike, key_timesteps: ArrayLike, new_key_poses: ArrayLike
) -> NDArray[np.float64]:
    """Return the poses ``(T, 7)`` of :func:`warp_trajectory_segments`, without the warps."""
    return warp_trajectory_segments(demo_poses, key_timesteps, new_key_poses).poses
