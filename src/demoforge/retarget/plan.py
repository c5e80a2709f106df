"""Plan a new scene: retarget the key poses, check them, warp the demo through them (§III-B,C).

:func:`plan_scene` is the one place this is done, for generation and for the feed-forward
agent alike; :func:`planner` names how an annotation kind is planned (``warp``: this;
``segments``: MimicGen's, :mod:`demoforge.retarget.mimicgen`, a plan made a subtask at a time
as the rollout reaches each). Pure: no simulator.

The demo's actions are absolute EE goals, ``actions[:, :7]`` (position
[m] + quaternion ``xyzw``) and ``actions[:, 7]`` the gripper command. At key timestep
``t_i`` the new goal is ``(K'_i · K_i⁻¹) · A[t_i]``, with ``K_i`` the annotated (recorded EE)
key pose, ``K'_i`` its retargeted pose and ``A[t_i]`` the demo's goal there: the world-frame
change that moves the EE key pose is applied to the goal, so the goal's offset from the EE
(controller lag, a goal pressed into the table) is kept. The goal trajectory is warped
through these new goals segment by segment (:func:`~demoforge.geometry.warp_trajectory_segments`);
the gripper column is the demo's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from demoforge.core.annotation import Annotation, validate_against
from demoforge.core.demo import Demo, Observation
from demoforge.core.pose import Pose
from demoforge.envs.base import Workspace
from demoforge.envs.rollout import StagedPlan
from demoforge.geometry.poses import apply_object_frame_change
from demoforge.geometry.segment_warp import SegmentWarp, WarpKind
from demoforge.geometry.warp import warp_trajectory_segments
from demoforge.retarget.base import Retargeter, RetargetError, validate_key_poses


@dataclass(frozen=True, eq=False)
class PlannedTrajectory:
    """Planned actions ``(T, 8)`` (absolute EE goals + gripper) and each segment's warp.

    ``key_goals`` ``(K, 7)`` are the new action goals at the key timesteps ``timesteps``, and
    ``key_poses`` ``(K, 7)`` the new EE key poses they were made from.
    """

    actions: NDArray[np.float64]
    warps: tuple[SegmentWarp, ...]
    key_goals: NDArray[np.float64]
    timesteps: NDArray[np.int64]
    key_poses: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name in ("actions", "key_goals", "timesteps", "key_poses"):
            value = np.array(getattr(self, name), copy=True)
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def warp_kinds(self) -> tuple[WarpKind, ...]:
        """Which case of the segment warp each key segment used, in order."""
        return tuple(w.kind for w in self.warps)


def key_goal_poses(
    demo: Demo, annotation: Annotation, new_key_poses: NDArray[np.float64]
) -> NDArray[np.float64]:
    """New action goals at the key timesteps ``(K, 7)``: ``(K'_i · K_i⁻¹) · A[t_i]``."""
    goals = [
        apply_object_frame_change(
            Pose.from_pos_quat(demo.actions[key.timestep, :7]),
            Pose.from_pos_quat(key.pose),
            Pose.from_pos_quat(new),
        ).as_pos_quat()
        for key, new in zip(annotation.key_poses, new_key_poses, strict=True)
    ]
    return np.stack(goals)


def _checked_key_poses(annotation: Annotation, new_key_poses: ArrayLike) -> NDArray[np.float64]:
    poses = np.array(new_key_poses, dtype=np.float64, copy=True)
    expected = (len(annotation.key_poses), 7)
    if poses.shape != expected:
        raise RetargetError(
            f"new key poses must have shape {expected} (one per key pose of annotation "
            f"{annotation.annotation_id}), got {poses.shape}"
        )
    if not np.all(np.isfinite(poses)):
        row = int(np.argwhere(~np.isfinite(poses))[0, 0])
        raise RetargetError(f"new key pose {row} is not finite: {poses[row].tolist()}")
    return poses


def plan_actions(demo: Demo, annotation: Annotation, new_key_poses: ArrayLike) -> PlannedTrajectory:
    """Warp ``demo``'s action goals through ``new_key_poses`` ``(K, 7)`` (one per key pose).

    Raises :class:`~demoforge.core.annotation.AnnotationError` if ``annotation`` does not
    describe ``demo`` and :class:`~demoforge.retarget.base.RetargetError` if the new key
    poses do not fit it.
    """
    validate_against(annotation, demo)
    new = _checked_key_poses(annotation, new_key_poses)
    timesteps = np.array(annotation.timesteps, dtype=np.int64)
    goals = key_goal_poses(demo, annotation, new)
    warped = warp_trajectory_segments(demo.actions[:, :7], timesteps, goals)
    actions = np.concatenate([warped.poses, demo.actions[:, 7:]], axis=1)
    return PlannedTrajectory(actions, warped.warps, goals, timesteps, new)


def plan_scene(
    annotation: Annotation,
    demo: Demo,
    first: Observation,
    retargeter: Retargeter,
    workspace: Workspace,
) -> PlannedTrajectory:
    """The plan of the new scene whose first observation is ``first``.

    ``retargeter`` places the key poses (G, or the annotation's rules applied geometrically),
    :func:`~demoforge.retarget.base.validate_key_poses` checks them before anything moves,
    and the demo is warped through them. Raises ``RetargetError`` or ``AnnotationError``.
    """
    result = retargeter.retarget(annotation, demo, first)
    key_poses = validate_key_poses(result.key_poses, annotation, workspace)
    return plan_actions(demo, annotation, key_poses)


@dataclass(frozen=True)
class PlanContext:
    """What a planner may use besides the annotation, the demo and the first observation.

    ``rng`` is the attempt's own generator (MimicGen draws its offsets and noise from it).
    """

    retargeter: Retargeter
    workspace: Workspace
    rng: np.random.Generator


Plan = NDArray[np.float64] | StagedPlan
"""Actions ``(T, 8)`` made from the first observation, or a plan made stage by stage."""

Planner = Callable[[Annotation, Demo, Observation, PlanContext], Plan]
"""A new scene's plan; raises ``RetargetError`` or ``AnnotationError``."""


def preview(plan: Plan, first: Observation) -> NDArray[np.float64]:
    """The actions of ``plan`` as made from ``first`` (a staged plan's every stage from it)."""
    return plan if isinstance(plan, np.ndarray) else plan.preview(first)


def _warp(
    annotation: Annotation, demo: Demo, first: Observation, context: PlanContext
) -> NDArray[np.float64]:
    return plan_scene(annotation, demo, first, context.retargeter, context.workspace).actions


def _segments(
    annotation: Annotation, demo: Demo, first: Observation, context: PlanContext
) -> StagedPlan:
    from demoforge.retarget.mimicgen import MimicGenPlan

    return MimicGenPlan(demo, annotation, context.rng)


PLANNERS: dict[str, Planner] = {"warp": _warp, "segments": _segments}


def planner(name: str) -> Planner:
    """The planner an annotator entry names (``AnnotatorEntry.planner``)."""
    try:
        return PLANNERS[name]
    except KeyError:
        raise RetargetError(f"unknown planner {name!r}; planners: {', '.join(PLANNERS)}") from None
