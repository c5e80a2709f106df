"""The MimicGen baseline (Mandlekar et al. 2023), re-implemented on our engine.

Each source segment (a MimicGen annotation: the task's hand subtask spec placed on the demo,
see :func:`demoforge.annotate.expert_specs.mimicgen_annotation`) ends at its key pose's
timestep plus an offset drawn for this attempt from its range, and is moved rigidly with
its key pose's object,
``T_obj_new · T_obj_src⁻¹``, where ``T_obj_src`` is the object's pose in the source demo at
the segment's first step; consecutive segments are joined by ``interpolation_steps`` linear
(position) / slerp (rotation) steps from the last goal; Gaussian action noise is added.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from demoforge.annotate.expert_specs import OFFSETS
from demoforge.core.annotation import Annotation, AnnotationError
from demoforge.core.demo import Demo, Observation
from demoforge.geometry.poses import matrices_to_poses, poses_to_matrices
from demoforge.retarget.base import RetargetError

MAX_STEP = 0.05  # [m] one unit of normalised delta action (robosuite OSC / panda-gym)


@dataclass(frozen=True)
class MimicGenConfig:
    """MimicGen's generation settings, at its published defaults."""

    interpolation_steps: int = 5
    action_noise: float = 0.05  # std in normalised delta-action units (× MAX_STEP metres)

    def __post_init__(self) -> None:
        if self.interpolation_steps < 0:
            raise ValueError(f"interpolation_steps must be >= 0, got {self.interpolation_steps}")
        if not self.action_noise >= 0:
            raise ValueError(f"action_noise must be >= 0, got {self.action_noise}")


def _interpolate(
    start: NDArray[np.float64], end: NDArray[np.float64], steps: int
) -> NDArray[np.float64]:
    """``steps`` poses strictly between ``start`` and ``end`` (7-vectors)."""
    if steps == 0:
        return np.zeros((0, 7))
    s = np.arange(1, steps + 1) / (steps + 1)
    positions = start[:3] + s[:, None] * (end[:3] - start[:3])
    slerp = Slerp([0.0, 1.0], Rotation.from_quat(np.stack([start[3:], end[3:]])))
    return np.hstack([positions, slerp(s).as_quat()])


def subtask_ends(annotation: Annotation, demo: Demo, rng: np.random.Generator) -> list[int]:
    """Each subtask's last step: its key pose's timestep, moved by an offset drawn from its range.

    A range of ``None`` (the end of the demo) draws nothing.
    """
    offsets = annotation.provenance.options.get(OFFSETS)
    subtasks = annotation.key_poses[1:]  # after the start pose
    if not isinstance(offsets, list) or len(offsets) != len(subtasks):
        raise AnnotationError(
            f"annotation {annotation.annotation_id} is not a MimicGen subtask spec: its "
            f"options need {OFFSETS!r}, one range per subtask"
        )
    ends = []
    for key, offset in zip(subtasks, offsets, strict=True):
        if offset is None:
            ends.append(key.timestep)
            continue
        if not (isinstance(offset, list) and len(offset) == 2):
            raise AnnotationError(f"{OFFSETS} of {annotation.annotation_id}: {offset!r}")
        low, high = (int(v) for v in offset)  # type: ignore[arg-type]
        ends.append(min(key.timestep + int(rng.integers(low, high + 1)), len(demo) - 1))
    return ends


def plan_mimicgen(
    demo: Demo,
    annotation: Annotation,
    first_obs: Observation,
    rng: np.random.Generator,
    config: MimicGenConfig | None = None,
) -> NDArray[np.float64]:
    """The MimicGen trajectory (T', 8 absolute goals) for the new scene of ``first_obs``."""
    config = config or MimicGenConfig()
    ends = subtask_ends(annotation, demo, rng)
    objects = [key.rule.object or "" for key in annotation.key_poses[1:]]
    starts = [0, *[t + 1 for t in ends[:-1]]]
    goals = demo.actions[:, :7]
    current = first_obs.eef_pose.as_pos_quat()
    gripper = float(demo.actions[0, 7])
    rows: list[NDArray[np.float64]] = []
    for start, end, name in zip(starts, ends, objects, strict=True):
        if end < start:
            raise RetargetError(f"the subtask ending at step {end} is empty in the source demo")
        if name not in first_obs.object_poses:
            raise RetargetError(f"subtask object {name!r} is not in the new scene")
        change = first_obs.object_poses[name] @ demo.object_pose(name, start).inv()
        segment = matrices_to_poses(change.as_matrix() @ poses_to_matrices(goals[start : end + 1]))
        bridge = _interpolate(current, segment[0], config.interpolation_steps)
        rows.append(np.hstack([bridge, np.full((len(bridge), 1), gripper)]))
        rows.append(np.hstack([segment, demo.actions[start : end + 1, 7:8]]))
        current, gripper = segment[-1], float(demo.actions[end, 7])
    actions = np.vstack(rows)
    actions[:, :3] += rng.normal(0.0, config.action_noise * MAX_STEP, size=(len(actions), 3))
    return actions
