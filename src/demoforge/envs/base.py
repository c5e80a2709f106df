"""The ``TaskEnv`` protocol every task implements, and the static facts of a task."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from demoforge.core import Observation, Scene
from demoforge.core.camera import CameraView
from demoforge.core.hand_spec import ExpertSpec
from demoforge.core.seeding import np_random
from demoforge.errors import SceneError, UnknownArmError
from demoforge.geometry.boxes import PlanGeometry
from demoforge.text import did_you_mean


@dataclass(frozen=True)
class Workspace:
    """Axis-aligned box [m], world frame, that every end-effector goal must stay inside."""

    low: tuple[float, float, float]
    high: tuple[float, float, float]

    def __post_init__(self) -> None:
        if not np.all(np.isfinite([*self.low, *self.high])):
            raise ValueError(f"workspace bounds must be finite, got {self.low} to {self.high}")
        if not all(lo < hi for lo, hi in zip(self.low, self.high, strict=True)):
            raise ValueError(
                f"workspace low {self.low} must be below high {self.high} on every axis"
            )

    def contains(self, position: ArrayLike, *, margin: float = 0.0) -> bool:
        """Whether ``position`` [m] lies inside the box grown by ``margin`` [m]."""
        p = np.asarray(position, dtype=np.float64)
        return bool(
            np.all(p >= np.asarray(self.low) - margin)
            and np.all(p <= np.asarray(self.high) + margin)
        )

    def clip(self, position: ArrayLike) -> NDArray[np.float64]:
        """The nearest point of the box to ``position``."""
        return np.clip(np.asarray(position, dtype=np.float64), self.low, self.high)


@dataclass(frozen=True)
class TaskSpec:
    """What is known about a task without building its simulator: the one record of a task.

    ``entry_point`` is ``"module:Class"``, imported only when an env is made, so listing tasks
    loads no simulator. ``arms``: the robot arms it runs on (the first is its default).
    ``expert``: ``"module:function"`` of its scripted expert, a
    ``(scene, first_obs, rng) -> ScriptedExpert`` (``None``: the task has none, record its
    source from a trajectory or a robot). ``hand_spec``: the hand annotation the MimicGen
    and One ACT Play baselines need (``None``: those baselines cannot run on it).
    ``control_period`` [s]: the time one action lasts (the block tasks' 25 Hz; the robosuite
    tasks' 20 Hz, MimicGen's). ``role_swap``: two objects that trade roles in a scene whose
    params say ``flipped`` (the stack tasks' bottom and top block; ``None``: roles are fixed).
    """

    name: str
    description: str
    object_names: tuple[str, ...]
    step_budget: int
    workspace: Workspace
    entry_point: str
    cameras: tuple[str, ...] = ("overview",)
    simulator: str = "pybullet"
    notes: str = ""
    extra: dict[str, str] = field(default_factory=dict)
    expert: str | None = None
    hand_spec: ExpertSpec | None = None
    arms: tuple[str, ...] = ("Panda",)
    control_period: float = 0.04
    role_swap: tuple[str, str] | None = None

    def objects_by_role(self, params: Mapping[str, Any]) -> tuple[str, ...]:
        """``object_names`` in their roles in a scene with ``params``.

        The task's own order, with ``role_swap``'s two exchanged in a flipped scene.
        """
        if self.role_swap is None or not params.get("flipped", False):
            return self.object_names
        first, second = self.role_swap
        trade = {first: second, second: first}
        return tuple(trade.get(name, name) for name in self.object_names)

    def check_arm(self, arm: str | None) -> str:
        """``arm`` if the task runs on it (``None``: its own arm); else an ``UnknownArmError``."""
        if arm is None:
            return self.arms[0]
        if arm not in self.arms:
            raise UnknownArmError(
                f"task {self.name!r} does not run on arm {arm!r}"
                f"{did_you_mean(arm, self.arms, ' ({})')}; it runs on {', '.join(self.arms)}"
            )
        return arm

    def check_scene(self, scene: Scene) -> None:
        """Raise :class:`SceneError` unless ``scene`` is of this task and places every object."""
        if scene.task != self.name:
            raise SceneError(f"scene is for task {scene.task!r}, this env is {self.name!r}")
        missing = [n for n in self.object_names if n not in scene.object_poses]
        if missing:
            raise SceneError(
                f"scene for {self.name!r} lacks objects {missing}; "
                f"it needs {list(self.object_names)}"
            )


@runtime_checkable
class TaskEnv(Protocol):
    """A task a demo can be recorded, replayed and generated in.

    Actions are absolute end-effector goals (8 values: position [m], quaternion ``xyzw``,
    gripper command in [-1, 1], -1 open); each env turns them into its own controller's
    command. ``reset`` samples a scene from ``seed``; ``reset_to`` restores a stored one exactly.
    Constructors take ``render_on_reset`` (default true): whether the first observation of an
    episode carries the camera images (planning that doesn't look at them can skip them), and
    a simulated task's take ``image_size``: ``(width, height)`` of its cameras' images [px].
    """

    spec: TaskSpec

    @property
    def scene(self) -> Scene:
        """The initial scene of the current episode."""
        ...

    def reset(self, seed: int | None = None) -> Observation:
        """Sample a new scene from ``seed`` and return the first observation."""
        ...

    def reset_to(self, scene: Scene) -> Observation:
        """Restore ``scene`` exactly and return the first observation."""
        ...

    def step(self, action: ArrayLike) -> Observation:
        """Apply one absolute EE-goal action and return the next observation."""
        ...

    def is_success(self) -> bool:
        """Whether the task is solved in the current state."""
        ...

    def success_report(self) -> dict[str, bool]:
        """Each success criterion by name (e.g. one per block), for diagnostics."""
        ...

    def render(self, camera: str = "overview") -> NDArray[np.uint8]:
        """An RGB image ``(H, W, 3)`` from ``camera``."""
        ...

    def close(self) -> None:
        """Release the simulator."""
        ...


@runtime_checkable
class Displaceable(Protocol):
    """A simulated env whose loose objects can be moved by hand mid-episode: a disturbance.

    ``demoforge evaluate --disturb`` slides one of them across the table before the robot has
    reached it, the case a feed-forward plan cannot answer.
    """

    def displaceable_objects(self) -> tuple[str, ...]:
        """The objects a disturbance may move: solid, loose ones (no fixtures, no goals)."""
        ...

    def displace(self, name: str, offset_xy: ArrayLike) -> Observation | None:
        """Slide ``name`` by ``offset_xy`` [m] on the table; the new observation, or ``None``.

        ``None``, with nothing moved, when the robot has touched the object this episode,
        when it does not rest on the table, or when the spot is off the table or too near
        another object or the fingers.
        """
        ...


@runtime_checkable
class Redrawable(Protocol):
    """A simulated env that can draw any moment of an episode again, after it is over.

    A rollout keeps a :meth:`pose_snapshot` each step (the pose of every joint and body: a few
    microseconds) instead of an image, and only the episodes worth keeping are drawn, from their
    snapshots, by the same renderer and camera as a live :meth:`TaskEnv.render`. A robot's
    cameras see the world only once, so hardware envs are not redrawable and render live.
    """

    def pose_snapshot(self) -> object:
        """What the renderer needs to draw the current state again."""
        ...

    def show_snapshot(self, snapshot: object) -> None:
        """Put the world in the state of ``snapshot`` for drawing (physics is not stepped)."""
        ...

    def render(self, camera: str = "overview") -> NDArray[np.uint8]:
        """An RGB image ``(H, W, 3)`` from the named ``camera``."""
        ...

    def render_view(self, view: CameraView) -> NDArray[np.uint8]:
        """An RGB image ``(view.height, view.width, 3)`` from a camera the task does not name."""
        ...


@runtime_checkable
class PlanShaped(Protocol):
    """An env that gives the plan validator its shapes: optional, as a plugin task may lack it.

    A task without it is generated all the same; ``--validate`` says once that its plans go
    unchecked.
    """

    def plan_geometry(self) -> PlanGeometry:
        """The current scene's table, solid objects and fingers [m], and the arm's reach."""
        ...


class SceneEpisodes(ABC):
    """What the simulated tasks share: an episode starts from a scene, sampled or stored.

    Subclasses provide :meth:`sample_scene`, :meth:`reset_to` (which sets ``_scene``) and
    :meth:`success_report`.
    """

    _scene: Scene | None = None

    @abstractmethod
    def sample_scene(self, rng: np.random.Generator, seed: int | None) -> Scene:
        """Draw an initial scene that is not already solved."""

    @abstractmethod
    def reset_to(self, scene: Scene) -> Observation:
        """Restore ``scene`` exactly and return the first observation."""

    @abstractmethod
    def success_report(self) -> dict[str, bool]:
        """Each success criterion by name."""

    @property
    def scene(self) -> Scene:
        """The initial scene of the current episode."""
        if self._scene is None:
            raise RuntimeError("call reset() or reset_to() before reading the scene")
        return self._scene

    def reset(self, seed: int | None = None) -> Observation:
        """Sample a scene from ``seed`` and start an episode in it."""
        return self.reset_to(self.sample_scene(np_random(seed), seed))
