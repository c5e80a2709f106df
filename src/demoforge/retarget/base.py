"""The retargeter extension point: G of the paper, ``(annotation, o_1^new) ↦ K'`` (§III-B).

Also the check every set of new key poses passes before anything moves:
:func:`validate_key_poses` (count, finite, unit quaternions, inside the workspace).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import StrEnum
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from demoforge.core.annotation import Annotation
from demoforge.core.demo import Demo, Observation
from demoforge.envs.base import Workspace
from demoforge.errors import DemoforgeError

UNIT_QUAT_TOL = 1e-6  # | |q| - 1 | allowed in new key poses
DEFAULT_MARGIN = 0.02  # [m] key poses may lie this far outside the workspace box


class RetargetMode(StrEnum):
    """How annotations reach a new scene.

    ``llm``: the paper's G, one LLM call per scene (it can read the image, e.g. a flipped
    goal); ``compiled``: the annotation's object rules applied geometrically, no call.
    """

    LLM = "llm"
    COMPILED = "compiled"


class RetargetError(DemoforgeError):
    """New key poses that cannot be used: wrong count, not finite, or out of reach."""


@dataclass(frozen=True, eq=False)
class RetargetResult:
    """New key poses ``K'`` and the source-demo timesteps they belong to.

    ``key_poses`` ``(K, 7)``: position [m] + quaternion ``xyzw``, world frame, one per
    annotated key pose in order; ``timesteps`` ``(K,)``: their timesteps in the source demo.
    """

    key_poses: NDArray[np.float64]
    timesteps: NDArray[np.int64]

    def __post_init__(self) -> None:
        poses = np.array(self.key_poses, dtype=np.float64, copy=True)
        steps = np.array(self.timesteps, dtype=np.int64, copy=True).reshape(-1)
        if poses.ndim != 2 or poses.shape[1] != 7 or len(poses) != len(steps):
            raise ValueError(
                f"key_poses must be (K, 7) with K = len(timesteps) = {len(steps)}, "
                f"got shape {poses.shape}"
            )
        poses.setflags(write=False)
        steps.setflags(write=False)
        object.__setattr__(self, "key_poses", poses)
        object.__setattr__(self, "timesteps", steps)


class Retargeter(ABC):
    """Maps an annotation's key poses ``K`` onto a new scene, giving ``K'``.

    A subclass provides:

    - ``name``: a class attribute naming the method (checked when the subclass is defined);
    - :meth:`retarget`: one new key pose per annotated key pose, in the annotation's order,
      from the annotation, its source ``demo`` and the new scene's first observation. It
      raises :class:`RetargetError` when it cannot; callers check the result with
      :func:`validate_key_poses` before executing anything.
    """

    name: ClassVar[str]

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        concrete = not getattr(cls.retarget, "__isabstractmethod__", False)
        if concrete and not isinstance(getattr(cls, "name", None), str):
            raise TypeError(f"retargeter {cls.__name__} must set a class attribute name: str")

    @abstractmethod
    def retarget(
        self, annotation: Annotation, demo: Demo, first_obs: Observation
    ) -> RetargetResult:
        """New key poses for the scene whose first observation is ``first_obs``."""


def _format(values: NDArray[np.float64]) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in values) + "]"


def validate_key_poses(
    new_key_poses: ArrayLike,
    annotation: Annotation,
    workspace: Workspace,
    margin: float = DEFAULT_MARGIN,
) -> NDArray[np.float64]:
    """Check ``new_key_poses`` ``(K, 7)`` against ``annotation``; return them as a float copy.

    One row per annotated key pose, every value finite, unit quaternions (within 1e-6), and
    every position inside ``workspace`` grown by ``margin`` [m]. Raises
    :class:`RetargetError` naming the first bad key pose and its value.
    """
    poses = np.array(new_key_poses, dtype=np.float64, copy=True)
    expected = len(annotation.key_poses)
    if poses.ndim != 2 or poses.shape[1] != 7:
        raise RetargetError(f"new key poses must have shape ({expected}, 7), got {poses.shape}")
    if len(poses) != expected:
        raise RetargetError(
            f"got {len(poses)} new key poses, annotation {annotation.annotation_id} has {expected}"
        )
    for i, pose in enumerate(poses):
        if not np.all(np.isfinite(pose)):
            raise RetargetError(f"new key pose {i} is not finite: {_format(pose)}")
        norm = float(np.linalg.norm(pose[3:]))
        if abs(norm - 1.0) > UNIT_QUAT_TOL:
            raise RetargetError(
                f"new key pose {i} has a quaternion of norm {norm:.6g}, not 1: {_format(pose[3:])}"
            )
        if not workspace.contains(pose[:3], margin=margin):
            raise RetargetError(
                f"new key pose {i} at {_format(pose[:3])} m is outside the workspace "
                f"{_format(np.array(workspace.low))}..{_format(np.array(workspace.high))} m "
                f"(margin {margin} m)"
            )
    return poses
