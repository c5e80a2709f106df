"""The MimicGen baseline (Mandlekar et al. 2023), re-implemented on our engine.

Each source segment (a MimicGen annotation: the task's hand subtask spec placed on the demo,
see :func:`demoforge.annotate.expert_specs.mimicgen_annotation`) ends at its key pose's
timestep plus an offset drawn for this attempt from its range, and is moved rigidly with
its key pose's object, ``T_obj_now · T_obj_src⁻¹``: ``T_obj_src`` is the object's pose in the
source demo at the segment's first step, ``T_obj_now`` its pose in the rollout when the
subtask starts (MimicGen's ``DataGenerator.generate`` reads the object's pose at each
subtask's start, not at the scene's first observation). A :class:`MimicGenPlan` is therefore
made a subtask at a time (:func:`~demoforge.envs.rollout.execute_stages`).

As MimicGen's ``generate`` with its defaults (``transform_first_robot_pose`` off,
``interpolate_from_last_target_pose`` on) and its task configs (``num_interpolation_steps``
5, ``num_fixed_steps`` 0, ``apply_noise_during_interpolation`` off, ``action_noise`` 0.05):

- the first segment begins with the source's EE pose at its first step, then the source's
  goals; later segments are the source's goals only;
- a segment is reached by ``interpolation_steps`` poses (linear in position, slerp in
  rotation) strictly between the last goal (the first subtask: the EE's pose) and the
  segment's first pose, with the segment's first gripper command and no noise;
- every pose of a segment gets Gaussian noise of ``action_noise`` in normalised delta-action
  units on all six arm dimensions, a unit :data:`POSITION_SCALE` [m] of position and
  :data:`ROTATION_SCALE` [rad] of rotation (robosuite OSC_POSE's ``output_max``;
  ``MimicGenConfig.noise_units``).

Left out of MimicGen's: its delta actions' per-step clip to one unit (our actions are
absolute goals, and the env's controller takes them as they are), and the one-step lag of
its gripper commands after the first segment (``generate`` pairs each target pose with the
gripper command one step before it).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from demoforge.annotate.expert_specs import OFFSETS
from demoforge.core.annotation import Annotation, AnnotationError
from demoforge.core.demo import Demo, Observation
from demoforge.core.pose import Pose
from demoforge.geometry.poses import matrices_to_poses, poses_to_matrices
from demoforge.retarget.base import RetargetError

POSITION_SCALE = 0.05  # [m] one unit of normalised delta action: OSC_POSE's position output_max
ROTATION_SCALE = 0.5  # [rad] one unit of normalised delta action: its rotation output_max


@dataclass(frozen=True)
class MimicGenConfig:
    """MimicGen's generation settings, at its published defaults."""

    interpolation_steps: int = 5
    action_noise: float = 0.05  # std in normalised delta-action units (see the module)
    # one unit of normalised delta action: [m] of position, [rad] of rotation
    noise_units: tuple[float, float] = (POSITION_SCALE, ROTATION_SCALE)

    def __post_init__(self) -> None:
        if self.interpolation_steps < 0:
            raise ValueError(f"interpolation_steps must be >= 0, got {self.interpolation_steps}")
        if not self.action_noise >= 0:
            raise ValueError(f"action_noise must be >= 0, got {self.action_noise}")
        if len(self.noise_units) != 2 or not all(u >= 0 for u in self.noise_units):
            raise ValueError(f"noise_units must be two values >= 0, got {self.noise_units}")


@dataclass(frozen=True)
class Subtask:
    """Source steps ``start..end`` (inclusive), moved with object ``object``."""

    start: int
    end: int
    object: str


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


def subtasks_of(annotation: Annotation, demo: Demo, rng: np.random.Generator) -> list[Subtask]:
    """The attempt's source segments: ends drawn (:func:`subtask_ends`), each after the last."""
    ends = subtask_ends(annotation, demo, rng)
    starts = [0, *[t + 1 for t in ends[:-1]]]
    objects = [key.rule.object or "" for key in annotation.key_poses[1:]]
    for start, end in zip(starts, ends, strict=True):
        if end < start:
            raise RetargetError(f"the subtask ending at step {end} is empty in the source demo")
    return [Subtask(s, e, o) for s, e, o in zip(starts, ends, objects, strict=True)]


def moved_segment(
    demo: Demo, subtask: Subtask, object_now: Pose, *, first: bool
) -> NDArray[np.float64]:
    """The segment's rows ``(n, 8)``: its source goals moved with its object now at ``object_now``.

    ``first``: the episode's first segment, which begins with the source's EE pose at its
    first step (and that step's gripper command), as MimicGen's does.
    """
    s, e = subtask.start, subtask.end
    goals, gripper = demo.actions[s : e + 1, :7], demo.actions[s : e + 1, 7:8]
    if first:
        goals = np.vstack([demo.eef_poses[s], goals])
        gripper = np.vstack([gripper[:1], gripper])
    object_src = demo.object_pose(subtask.object, s)
    change = object_now.as_matrix() @ np.linalg.inv(object_src.as_matrix())
    return np.hstack([matrices_to_poses(change @ poses_to_matrices(goals)), gripper])


def bridge(
    last_goal: NDArray[np.float64], segment: NDArray[np.float64], steps: int
) -> NDArray[np.float64]:
    """``steps`` rows from ``last_goal`` (7) toward the segment's first pose, with its gripper."""
    poses = _interpolate(np.asarray(last_goal, dtype=np.float64), segment[0, :7], steps)
    return np.hstack([poses, np.full((len(poses), 1), segment[0, 7])])


def with_noise(
    rows: NDArray[np.float64],
    noise: float,
    rng: np.random.Generator,
    units: tuple[float, float] = (POSITION_SCALE, ROTATION_SCALE),
) -> NDArray[np.float64]:
    """``rows`` with MimicGen's action noise on their positions and rotations (a copy).

    Position: ``N(0, (noise · units[0])²)`` [m] per axis; rotation: turned by a world-frame
    rotation vector drawn ``N(0, (noise · units[1])²)`` [rad] per axis (MimicGen adds its noise
    to the delta action, whose rotation is the world-frame turn to the target).
    """
    noisy = np.array(rows, dtype=np.float64, copy=True)
    n = len(noisy)
    noisy[:, :3] += rng.normal(0.0, noise * units[0], size=(n, 3))
    turn = Rotation.from_rotvec(rng.normal(0.0, noise * units[1], size=(n, 3)))
    noisy[:, 3:7] = (turn * Rotation.from_quat(noisy[:, 3:7])).as_quat()
    return noisy


class MimicGenPlan:
    """One attempt's MimicGen trajectory, made a subtask at a time (a staged plan).

    The subtask ends are drawn from ``rng`` when the plan is made, the noise as each stage is;
    stage ``i`` (made in order) is subtask ``i``'s bridge and noisy segment, from the
    observation at its start (see the module).
    """

    def __init__(
        self,
        demo: Demo,
        annotation: Annotation,
        rng: np.random.Generator,
        config: MimicGenConfig | None = None,
    ) -> None:
        self.demo = demo
        self.config = config or MimicGenConfig()
        self.subtasks = subtasks_of(annotation, demo, rng)
        self._rng = rng
        self._last: NDArray[np.float64] | None = None  # the last stage's last goal (7)
        self._made = -1  # the last stage made

    @property
    def stages(self) -> int:
        """How many stages (subtasks) the plan has."""
        return len(self.subtasks)

    def stage(self, index: int, obs: Observation) -> NDArray[np.float64]:
        """Stage ``index``'s actions ``(T_i, 8)``, from ``obs``, the observation at its start."""
        expected = self._made + 1
        if index != expected:
            raise ValueError(f"stages are made in order: expected stage {expected}, got {index}")
        subtask = self.subtasks[index]
        if subtask.object not in obs.object_poses:
            raise RetargetError(f"subtask object {subtask.object!r} is not in the new scene")
        segment = moved_segment(
            self.demo, subtask, obs.object_poses[subtask.object], first=index == 0
        )
        start = obs.eef_pose.as_pos_quat() if self._last is None else self._last
        rows = np.vstack(
            [
                bridge(start, segment, self.config.interpolation_steps),
                with_noise(segment, self.config.action_noise, self._rng, self.config.noise_units),
            ]
        )
        self._last, self._made = segment[-1, :7], index
        return rows

    def preview(self, first: Observation) -> NDArray[np.float64]:
        """Every stage made from ``first`` (as if no object moved), the plan itself untouched.

        What the validator and a robot's safety check see before anything moves; made before
        the plan's own stages, it draws the noise they will draw.
        """
        ahead = copy.copy(self)
        ahead._rng, ahead._last, ahead._made = copy.deepcopy(self._rng), None, -1
        return np.vstack([ahead.stage(i, first) for i in range(self.stages)])


def plan_mimicgen(
    demo: Demo,
    annotation: Annotation,
    first_obs: Observation,
    rng: np.random.Generator,
    config: MimicGenConfig | None = None,
) -> NDArray[np.float64]:
    """The MimicGen trajectory (T', 8 absolute goals) made open loop from ``first_obs``.

    Every subtask from the first observation: the staged plan's actions when no object moves
    before its subtask starts.
    """
    return MimicGenPlan(demo, annotation, rng, config).preview(first_obs)
