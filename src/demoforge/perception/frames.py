"""An RGB-D episode in memory: calibrated cameras, frames of images, and the robot's track.

This is what :mod:`demoforge.perception.rgbd_folder` reads from disk, what the simulated
renders (:mod:`demoforge.perception.sim.blocks`, :mod:`demoforge.perception.sim.mug`)
produce, and what :func:`demoforge.perception.pipeline.perceive_episode` consumes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from demoforge.perception.cameras import Camera, RGBDImage
from demoforge.perception.errors import PerceptionError

ObjectMasks = Mapping[str, NDArray[np.bool_]]  # object name -> (H, W) mask


@dataclass(frozen=True, eq=False)
class RGBDFrame:
    """One time step: an image per camera and, optionally, known masks per camera.

    ``masks`` (camera -> object -> mask) are recorded masks, e.g. a simulator's segmentation;
    they stand in for the detector and segmenter only when a command is asked to use them.
    """

    index: int
    time: float
    images: Mapping[str, RGBDImage]
    masks: Mapping[str, ObjectMasks] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "images", MappingProxyType(dict(self.images)))
        object.__setattr__(self, "masks", MappingProxyType(dict(self.masks)))


@dataclass(frozen=True, eq=False)
class RobotTrack:
    """The robot at each frame.

    EE poses ``(T, 7)`` (position [m], quaternion ``xyzw``), finger opening ``(T,)`` [m] and
    gripper command ``(T,)`` in [-1, 1] (-1 open).
    """

    eef_poses: NDArray[np.float64]
    gripper_widths: NDArray[np.float64]
    gripper_commands: NDArray[np.float64]

    def __post_init__(self) -> None:
        n = len(self.eef_poses)
        if np.shape(self.eef_poses) != (n, 7) or np.shape(self.gripper_widths) != (n,):
            raise PerceptionError(
                f"robot track must be eef_poses (T, 7) and gripper_widths (T,), got "
                f"{np.shape(self.eef_poses)} and {np.shape(self.gripper_widths)}"
            )
        if np.shape(self.gripper_commands) != (n,):
            raise PerceptionError(
                f"gripper_commands must be (T,) = ({n},), got {np.shape(self.gripper_commands)}"
            )


@dataclass(frozen=True, eq=False)
class RGBDEpisode:
    """Calibrated cameras, frames in time order, and what else was recorded.

    ``cameras`` maps names to :class:`Camera`; ``overview`` names the camera whose image the
    LLM sees; ``robot`` is the robot's track, one row per frame, when it was recorded.
    """

    cameras: Mapping[str, Camera]
    frames: Sequence[RGBDFrame]
    overview: str
    robot: RobotTrack | None = None

    def __post_init__(self) -> None:
        if self.overview not in self.cameras:
            raise PerceptionError(
                f"overview camera {self.overview!r} is not among the cameras {sorted(self.cameras)}"
            )
        if self.robot is not None and len(self.robot.eef_poses) != len(self.frames):
            raise PerceptionError(
                f"the robot track has {len(self.robot.eef_poses)} rows but the episode has "
                f"{len(self.frames)} frames; expected one row per frame"
            )
        for frame in self.frames:
            unknown = sorted(set(frame.images) - set(self.cameras))
            if unknown:
                raise PerceptionError(
                    f"frame {frame.index} has images of unknown cameras {unknown}; "
                    f"the cameras are {sorted(self.cameras)}"
                )
