"""Demonstrations, observations and scenes: plain data, no I/O.

Shapes use ``T`` for the number of steps. Step ``t`` holds the observation *before*
action ``t`` is applied (robomimic's ``obs``/``actions`` pairing).

Actions are absolute end-effector goals, 8 values per step:
position [m] (3), orientation quaternion ``xyzw`` (4), gripper command (1; -1 open, +1 closed).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.core.pose import Pose

ACTION_DIM = 8
POSE_DIM = 7
GRIPPER_OPEN = -1.0
GRIPPER_CLOSED = 1.0

ParamValue = bool | int | float | str


def _frozen_array(values: Any, dtype: type, shape_tail: tuple[int, ...], name: str) -> NDArray[Any]:
    array: NDArray[Any] = np.array(values, dtype=dtype, copy=True)
    if array.ndim != 1 + len(shape_tail) or array.shape[1:] != shape_tail:
        raise ValueError(
            f"{name} must have shape (T, {', '.join(map(str, shape_tail))}), got {array.shape}"
        )
    if np.issubdtype(array.dtype, np.floating) and not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or infinite values")
    array.setflags(write=False)
    return array


class _Picklable:
    """Pickles through the constructor: read-only mapping views are not picklable themselves.

    Demos cross process boundaries (workers return them), so they must pickle.
    """

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        values = []
        for f in fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            values.append(dict(value) if isinstance(value, MappingProxyType) else value)
        return (type(self), tuple(values))


@dataclass(frozen=True, eq=False)
class Scene(_Picklable):
    """The initial state of one episode: enough to reset a task env to it exactly.

    ``object_poses`` holds the initial pose of every named object (movable objects and the
    goal markers the task shows); ``params`` holds task-specific choices (e.g. ``flipped``).
    :meth:`storable` gives the scene whose JSON reads back to the same numbers, to the bit.
    """

    task: str
    object_poses: Mapping[str, Pose]
    params: Mapping[str, ParamValue] = field(default_factory=dict)
    seed: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "object_poses", MappingProxyType(dict(self.object_poses)))
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))

    def storable(self) -> Scene:
        """The scene with every pose :meth:`~demoforge.core.pose.Pose.storable`.

        Its ``to_json`` reads back (``from_json``) to the same numbers, to the bit, so a
        simulator reset from a stored scene starts where the run that stored it did.
        """
        poses = {name: pose.storable() for name, pose in self.object_poses.items()}
        return Scene(self.task, poses, dict(self.params), self.seed)

    def to_json(self) -> str:
        """Serialise to JSON (poses as 7-vectors, quaternions ``xyzw``)."""
        return json.dumps(
            {
                "task": self.task,
                "seed": self.seed,
                "objects": {k: p.as_pos_quat().tolist() for k, p in self.object_poses.items()},
                "params": dict(self.params),
            }
        )

    @classmethod
    def from_json(cls, text: str) -> Scene:
        """Inverse of :meth:`to_json`; raises ValueError for text that is not a scene."""
        raw = json.loads(text)
        if not isinstance(raw, dict) or not isinstance(raw.get("objects"), dict):
            raise ValueError("a scene is a JSON object with a 'task' and an 'objects' object")
        return cls(
            task=raw["task"],
            object_poses={k: Pose.from_pos_quat(v) for k, v in raw["objects"].items()},
            params=raw.get("params", {}),
            seed=raw.get("seed"),
        )


@dataclass(frozen=True, eq=False)
class Observation(_Picklable):
    """What a task env reports at one step."""

    step: int
    eef_pose: Pose
    gripper_width: float  # finger opening [m]
    object_poses: Mapping[str, Pose]
    images: Mapping[str, NDArray[np.uint8]] = field(default_factory=dict)  # camera -> (H, W, 3)

    def __post_init__(self) -> None:
        object.__setattr__(self, "object_poses", MappingProxyType(dict(self.object_poses)))
        object.__setattr__(self, "images", MappingProxyType(dict(self.images)))


@dataclass(frozen=True, eq=False)
class Demo(_Picklable):
    """One episode: observations, the actions taken, and whether the task succeeded.

    Arrays are read-only copies. ``eef_poses`` and ``object_poses`` values are ``(T, 7)``
    (position [m] + quaternion ``xyzw``), ``gripper_widths`` is ``(T,)`` [m], ``actions``
    is ``(T, 8)``, ``images`` values are ``(T, H, W, 3)`` uint8.
    """

    task: str
    scene: Scene
    eef_poses: NDArray[np.float64]
    gripper_widths: NDArray[np.float64]
    actions: NDArray[np.float64]
    object_poses: Mapping[str, NDArray[np.float64]]
    images: Mapping[str, NDArray[np.uint8]] = field(default_factory=dict)
    success: bool | None = None
    source: str = "unknown"

    def __post_init__(self) -> None:
        eef = _frozen_array(self.eef_poses, np.float64, (POSE_DIM,), "eef_poses")
        n = len(eef)
        if n == 0:
            raise ValueError("a demo needs at least one step")
        gripper = np.array(self.gripper_widths, dtype=np.float64, copy=True).reshape(-1)
        actions = _frozen_array(self.actions, np.float64, (ACTION_DIM,), "actions")
        objects = {
            k: _frozen_array(v, np.float64, (POSE_DIM,), f"object_poses[{k!r}]")
            for k, v in self.object_poses.items()
        }
        images = {}
        for cam, frames in self.images.items():
            arr = np.array(frames, dtype=np.uint8, copy=True)
            if arr.ndim != 4 or arr.shape[3] != 3:
                raise ValueError(f"images[{cam!r}] must be (T, H, W, 3) uint8, got {arr.shape}")
            arr.setflags(write=False)
            images[cam] = arr
        for name, arr in [
            ("gripper_widths", gripper),
            ("actions", actions),
            *objects.items(),
            *images.items(),
        ]:
            if len(arr) != n:
                raise ValueError(f"{name} has {len(arr)} steps but eef_poses has {n}")
        gripper.setflags(write=False)
        object.__setattr__(self, "eef_poses", eef)
        object.__setattr__(self, "gripper_widths", gripper)
        object.__setattr__(self, "actions", actions)
        object.__setattr__(self, "object_poses", MappingProxyType(objects))
        object.__setattr__(self, "images", MappingProxyType(images))

    def __len__(self) -> int:
        return len(self.eef_poses)

    @property
    def object_names(self) -> tuple[str, ...]:
        """Names of the objects whose poses the demo records."""
        return tuple(self.object_poses)

    def eef_pose(self, t: int) -> Pose:
        """End-effector pose at step ``t``."""
        return Pose.from_pos_quat(self.eef_poses[t])

    def object_pose(self, name: str, t: int) -> Pose:
        """Pose of object ``name`` at step ``t``."""
        return Pose.from_pos_quat(self.object_poses[name][t])

    def observation(self, t: int) -> Observation:
        """The observation at step ``t``."""
        return Observation(
            step=t,
            eef_pose=self.eef_pose(t),
            gripper_width=float(self.gripper_widths[t]),
            object_poses={k: self.object_pose(k, t) for k in self.object_poses},
            images={k: v[t] for k, v in self.images.items()},
        )
