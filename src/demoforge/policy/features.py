"""What the policy sees and predicts, as flat vectors: the observation layout and action codec.

State (``D`` values, world frame): end-effector position [m] (3), its orientation as the
continuous 6D representation (6), gripper width [m] (1): the robot's own state; then, for a
policy that observes object poses, for every object of the task, in the task's fixed order,
position [m] (3, unless ``object_world_positions`` is off) and 6D orientation (6); with
``object_offsets``, then every object's position minus the end effector's [m] (3 each). The
goal of our tasks is an object (``goal_region``), so it is part of the state like any other.
A vision policy's state is the robot's own alone: it learns of the objects from the camera.

Actions (``A`` values): goal position [m] (3), goal orientation (:class:`RotationRepr`),
gripper command (1; -1 open). They are decoded back to the dataset's 8-value absolute goals.
In the :attr:`ActionFrame.RELATIVE` frame the network's targets hold the goal position minus
the end-effector position at the step the chunk is predicted from.

Delta actions (7 values), used to compare two policies' actions: goal position minus the
end-effector position [m] (3), the rotation vector of ``R_goal · R_eef⁻¹`` [rad] (3), the
gripper command (1).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Demo, Observation, Pose
from demoforge.envs.registry import task_spec
from demoforge.policy.config import ActionFrame, RotationRepr
from demoforge.policy.errors import PolicyError

POSE_FEATURES = 9  # position (3) + 6D orientation (6)
DELTA_DIM = 7
_EPS = 1e-9


def rot6d_from_quat(quat: ArrayLike) -> NDArray[np.float64]:
    """``(..., 4)`` quaternions ``xyzw`` -> ``(..., 6)``: the first two matrix columns."""
    q = np.asarray(quat, dtype=np.float64)
    matrices = Rotation.from_quat(q.reshape(-1, 4)).as_matrix()
    six = np.concatenate([matrices[:, :, 0], matrices[:, :, 1]], axis=1)
    return six.reshape(*q.shape[:-1], 6)


def quat_from_rot6d(six: ArrayLike) -> NDArray[np.float64]:
    """``(..., 6)`` -> ``(..., 4)`` canonical quaternions ``xyzw``, by Gram-Schmidt.

    Degenerate input (a zero first column, or parallel columns) is completed with an
    arbitrary orthogonal direction instead of giving NaN.
    """
    s = np.asarray(six, dtype=np.float64)
    flat = s.reshape(-1, 6)
    a1, a2 = flat[:, :3], flat[:, 3:]
    b1 = _unit_or(a1, np.array([1.0, 0.0, 0.0]))
    a2 = a2 - np.sum(b1 * a2, axis=1, keepdims=True) * b1
    fallback = np.cross(b1, np.array([0.0, 0.0, 1.0]))
    fallback = np.where(
        np.linalg.norm(fallback, axis=1, keepdims=True) < 1e-6,
        np.cross(b1, np.array([0.0, 1.0, 0.0])),
        fallback,
    )
    b2 = _unit_or(a2, fallback)
    b3 = np.cross(b1, b2)
    matrices = np.stack([b1, b2, b3], axis=2)
    quat = Rotation.from_matrix(matrices).as_quat(canonical=True)
    return np.asarray(quat).reshape(*s.shape[:-1], 4)


def _unit_or(v: NDArray[np.float64], fallback: NDArray[np.float64]) -> NDArray[np.float64]:
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    fallback = np.broadcast_to(fallback, v.shape)
    fb_norm = np.linalg.norm(fallback, axis=1, keepdims=True)
    return np.where(norm > 1e-6, v / np.maximum(norm, _EPS), fallback / np.maximum(fb_norm, _EPS))


def pose_features(pos_quat: ArrayLike) -> NDArray[np.float64]:
    """``(..., 7)`` position + quaternion -> ``(..., 9)`` position + 6D orientation."""
    p = np.asarray(pos_quat, dtype=np.float64)
    return np.concatenate([p[..., :3], rot6d_from_quat(p[..., 3:7])], axis=-1)


ROBOT_STATE = "the robot's own state (end-effector pose, gripper width)"


@dataclass(frozen=True)
class ObsLayout:
    """What a policy observes: the state vector's objects, in order, and the camera if any.

    ``object_names`` are the objects whose poses the state holds (none for a policy that
    sees them only in images); ``image_shape`` is ``(height, width)`` [px] of the camera's
    frames in the training data, which every observation's frame must match.
    """

    task: str
    object_names: tuple[str, ...]
    camera: str | None = None
    object_offsets: bool = False
    object_world_positions: bool = True
    image_shape: tuple[int, int] | None = None

    @classmethod
    def for_task(
        cls,
        task: str,
        camera: str | None = None,
        object_offsets: bool = False,
        object_world_positions: bool = True,
        *,
        object_poses: bool = True,
        image_shape: tuple[int, int] | None = None,
    ) -> ObsLayout:
        """The layout of ``task``: its objects in the registry's order (none without poses)."""
        names = tuple(task_spec(task).object_names) if object_poses else ()
        return cls(task, names, camera, object_offsets, object_world_positions, image_shape)

    def sees(self) -> str:
        """What the policy is given at every step, in words (stored in its checkpoint)."""
        parts, lacks = [], []
        if self.camera is not None:
            parts.append(f"camera {self.camera!r} images{self.frame_size()}")
        else:
            lacks.append("camera")
        parts.append(ROBOT_STATE)
        if self.object_names:
            names = ", ".join(self.object_names)
            parts.append(f"the ground-truth pose of every object ({names}) at every step")
        else:
            lacks.append("object poses")
        text = ", ".join(parts[:-1]) + " and " + parts[-1] if len(parts) > 1 else parts[0]
        return text + ("; no " + ", no ".join(lacks) if lacks else "")

    @property
    def state_dim(self) -> int:
        """``D``: values per state vector."""
        per_object = (
            POSE_FEATURES - (0 if self.object_world_positions else 3)
            + (3 if self.object_offsets else 0)
        )  # fmt: skip
        return POSE_FEATURES + 1 + per_object * len(self.object_names)

    def describe(self) -> str:
        """``'37 values (eef, gripper, blue_block, ...)'``, for messages."""
        world = "" if self.object_world_positions else ", no object world positions"
        offsets = ", object offsets" if self.object_offsets else ""
        names = "".join(f", {name}" for name in self.object_names)
        return f"{self.state_dim} values (eef, gripper{names}{world}{offsets})"

    def frame_size(self) -> str:
        """``' (84x84 px)'``: the training frames' width and height, for messages ('' unknown)."""
        if self.image_shape is None:
            return ""
        return f" ({self.image_shape[1]}x{self.image_shape[0]} px)"

    def eef_position_columns(self) -> tuple[int, int, int]:
        """The state's columns of the end-effector position (x, y, z)."""
        return (0, 1, 2)

    def offset_columns(self) -> tuple[list[int], list[int], list[int]]:
        """Per axis (x, y, z), the state's columns of the object offsets (none without)."""
        if not self.object_offsets:
            return ([], [], [])
        start = self.state_dim - 3 * len(self.object_names)
        columns = [start + 3 * i for i in range(len(self.object_names))]
        return (list(columns), [c + 1 for c in columns], [c + 2 for c in columns])

    def observation_state(self, obs: Observation) -> NDArray[np.float64]:
        """The state vector ``(D,)`` of one observation."""
        self._check_objects(obs.object_poses, "the observation")
        eef = obs.eef_pose.as_pos_quat()[None]
        objects = {n: obs.object_poses[n].as_pos_quat()[None] for n in self.object_names}
        return self._states(eef, np.array([[obs.gripper_width]]), objects)[0]

    def demo_states(self, demo: Demo) -> NDArray[np.float64]:
        """The state vectors ``(T, D)`` of every step of ``demo``."""
        self._check_objects(demo.object_poses, f"a demo of {demo.task!r}")
        objects = {n: np.asarray(demo.object_poses[n]) for n in self.object_names}
        return self._states(np.asarray(demo.eef_poses), demo.gripper_widths[:, None], objects)

    def _states(
        self,
        eef: NDArray[np.float64],
        gripper: NDArray[np.float64],
        objects: Mapping[str, NDArray[np.float64]],
    ) -> NDArray[np.float64]:
        """States ``(T, D)`` from EE poses ``(T, 7)``, widths ``(T, 1)``, object poses."""
        parts = [pose_features(eef), gripper]
        for name in self.object_names:
            features = pose_features(objects[name])
            parts.append(features if self.object_world_positions else features[:, 3:])
        if self.object_offsets:
            parts += [objects[n][:, :3] - eef[:, :3] for n in self.object_names]
        return np.concatenate(parts, axis=1)

    def _check_objects(self, poses: Mapping[str, Any], where: str) -> None:
        missing = [n for n in self.object_names if n not in poses]
        if missing:
            raise PolicyError(
                f"{where} lacks objects {missing}; the policy's observation layout needs "
                f"{list(self.object_names)}"
            )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (stored in checkpoints)."""
        return {
            "task": self.task,
            "object_names": list(self.object_names),
            "camera": self.camera,
            "object_offsets": self.object_offsets,
            "object_world_positions": self.object_world_positions,
            "image_shape": None if self.image_shape is None else list(self.image_shape),
            "state_dim": self.state_dim,
        }

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ObsLayout:
        """Inverse of :meth:`to_dict` (a layout stored without ``image_shape`` has none)."""
        shape = values.get("image_shape")
        return cls(
            str(values["task"]),
            tuple(values["object_names"]),
            values.get("camera"),
            bool(values["object_offsets"]),
            bool(values["object_world_positions"]),
            None if shape is None else (int(shape[0]), int(shape[1])),
        )


@dataclass(frozen=True)
class ActionCodec:
    """Dataset actions ``(.., 8)`` <-> the policy's action vectors ``(.., A)``.

    With :attr:`RotationRepr.QUAT`, quaternions are put on the hemisphere of
    ``quat_reference`` (a quaternion and its negative are one rotation; regressing both would
    average to nonsense), so the reference travels with the checkpoint. ``frame`` is the
    frame of the network's targets (:meth:`to_frame`, :meth:`from_frame`).
    """

    rotation: RotationRepr = RotationRepr.ROT6D
    quat_reference: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    frame: ActionFrame = ActionFrame.ABSOLUTE

    @classmethod
    def fitted(
        cls,
        rotation: RotationRepr,
        actions: NDArray[np.float64],
        frame: ActionFrame = ActionFrame.ABSOLUTE,
    ) -> ActionCodec:
        """A codec whose quaternion reference is the first action's orientation."""
        q = np.asarray(actions, dtype=np.float64)[0, 3:7]
        q = q / max(float(np.linalg.norm(q)), _EPS)
        return cls(rotation, (float(q[0]), float(q[1]), float(q[2]), float(q[3])), frame)

    def to_frame(self, encoded: ArrayLike, eef_position: ArrayLike) -> NDArray[np.float64]:
        """Encoded absolute actions ``(..., A)`` -> targets in :attr:`frame`.

        ``eef_position`` ``(..., 3)`` (broadcast over the action axes) is the end effector's
        position at the step the actions are predicted from.
        """
        v = np.array(encoded, dtype=np.float64, copy=True)
        if self.frame is ActionFrame.RELATIVE:
            v[..., :3] -= np.asarray(eef_position, dtype=np.float64)
        return v

    def from_frame(self, targets: ArrayLike, eef_position: ArrayLike) -> NDArray[np.float64]:
        """Inverse of :meth:`to_frame`: targets in :attr:`frame` -> encoded absolute actions."""
        v = np.array(targets, dtype=np.float64, copy=True)
        if self.frame is ActionFrame.RELATIVE:
            v[..., :3] += np.asarray(eef_position, dtype=np.float64)
        return v

    @property
    def dim(self) -> int:
        """``A``: values per action vector."""
        return 3 + self.rotation.dim + 1

    def encode(self, actions: ArrayLike) -> NDArray[np.float64]:
        """``(..., 8)`` absolute goals -> ``(..., A)``."""
        a = np.asarray(actions, dtype=np.float64)
        if self.rotation is RotationRepr.ROT6D:
            rot = rot6d_from_quat(a[..., 3:7])
        else:
            q = a[..., 3:7] / np.maximum(np.linalg.norm(a[..., 3:7], axis=-1, keepdims=True), _EPS)
            sign = np.where(q @ np.asarray(self.quat_reference) < 0.0, -1.0, 1.0)
            rot = q * sign[..., None]
        return np.concatenate([a[..., :3], rot, a[..., 7:8]], axis=-1)

    def decode(self, vectors: ArrayLike) -> NDArray[np.float64]:
        """``(..., A)`` -> ``(..., 8)``: unit quaternion ``xyzw``, gripper clipped to [-1, 1]."""
        v = np.asarray(vectors, dtype=np.float64)
        rot = v[..., 3:-1]
        if self.rotation is RotationRepr.ROT6D:
            quat = quat_from_rot6d(rot)
        else:
            norm = np.linalg.norm(rot, axis=-1, keepdims=True)
            identity = np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), rot.shape)
            quat = np.where(norm > 1e-6, rot / np.maximum(norm, _EPS), identity)
        gripper = np.clip(v[..., -1:], -1.0, 1.0)
        return np.concatenate([v[..., :3], quat, gripper], axis=-1)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (stored in checkpoints)."""
        return {
            "rotation": self.rotation.value,
            "quat_reference": list(self.quat_reference),
            "frame": self.frame.value,
        }

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ActionCodec:
        """Inverse of :meth:`to_dict`."""
        ref = [float(x) for x in values["quat_reference"]]
        frame = ActionFrame(values["frame"])
        return cls(RotationRepr(values["rotation"]), (ref[0], ref[1], ref[2], ref[3]), frame)


def delta_actions(goals: ArrayLike, eef_poses: ArrayLike) -> NDArray[np.float64]:
    """Delta actions ``(N, 7)`` of absolute goals ``(N, 8)`` from EE poses ``(N, 7)`` or ``(7,)``.

    Position: goal minus EE [m]; rotation: rotation vector of ``R_goal · R_eef⁻¹`` [rad];
    gripper: the goal's command.
    """
    g = np.atleast_2d(np.asarray(goals, dtype=np.float64))
    e = np.asarray(eef_poses, dtype=np.float64)
    e = np.broadcast_to(e, (len(g), 7)) if e.ndim == 1 else e
    if e.shape != (len(g), 7):
        raise ValueError(f"eef_poses must be (7,) or ({len(g)}, 7), got {e.shape}")
    rotvec = (Rotation.from_quat(g[:, 3:7]) * Rotation.from_quat(e[:, 3:7]).inv()).as_rotvec()
    return np.concatenate([g[:, :3] - e[:, :3], rotvec, g[:, 7:8]], axis=1)


def delta_action(goal: ArrayLike, eef: Pose) -> NDArray[np.float64]:
    """The delta action ``(7,)`` of one absolute goal ``(8,)`` from the EE pose ``eef``."""
    return delta_actions(np.asarray(goal)[None], eef.as_pos_quat())[0]
