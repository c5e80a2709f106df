"""A hardware set-up file (YAML): the arm's address, the cameras, the limits, home, perception.

Example::

    driver: franka                                   # the default (simulated: see below)
    host: 172.16.0.2
    home: [0.45, 0.0, 0.35, 1.0, 0.0, 0.0, 0.0]     # position [m] + quaternion xyzw
    control_period: 0.04                             # [s] per action (25 Hz)
    limits:
      workspace: {low: [0.25, -0.35, 0.01], high: [0.75, 0.35, 0.6]}
      max_linear_speed: 0.2                          # [m/s]
      max_angular_speed: 0.8                         # [rad/s]
      max_step: 0.02                                 # [m] between consecutive goals
      max_rotation_step: 0.2                         # [rad]
    cameras:
      - {name: overview, serial: "123622270123", pose: [1.2, 0.0, 0.8, 0.61, 0.61, -0.36, -0.36]}
    perception:
      reference: demo-rgbd/            # the RGB-D episode recorded with the source demo
      objects: {green_block: green cube, blue_block: blue cube}   # task object: detector prompt
      fixed: {goal_region: [0.5, 0.1, 0.02]}                     # not perceived: held here

Camera poses are ``T_camera→world`` of the optical frame (x right, y down, z forward), from
the user's extrinsic calibration. :func:`connect` opens the arm and the cameras.

``perception`` says how a new scene's object poses are measured: against the reference
clouds of the first ``reference_frames`` frames of ``reference`` (the folder the source demo
was recorded from with ``record --from-rgbd``; a path relative to this file), by Grounding
DINO (``detector``) and SAM (``segmenter``), Hugging Face names or local folders. A task
object missing from ``objects`` is searched for by its name in words; one in ``fixed``
(position, or position + quaternion) is not searched for.

``driver: simulated`` (default ``franka``) is a STAND-IN for tests: a kinematic
:class:`~demoforge.robot.simulated.SimulatedRobot` whose cameras show the frames of the RGB-D
folder ``scenes`` in turn, one per scene the operator sets up; it needs no ``host`` or
``cameras``, and ``masks: recorded`` uses the scenes' and the reference's recorded masks.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from demoforge.core import Pose
from demoforge.perception.models.grounding_dino import DEFAULT_DETECTOR
from demoforge.perception.models.sam import DEFAULT_SEGMENTER
from demoforge.perception.perceive import MaskSource
from demoforge.robot.errors import RobotConfigError
from demoforge.robot.franky import FrankaConfig, FrankaPanda
from demoforge.robot.limits import SafetyLimits
from demoforge.robot.realsense import RealSenseCamera, RealSenseRig

PoseValues = tuple[float, float, float, float, float, float, float]
PositionValues = tuple[float, float, float]


class CameraSetup(BaseModel):
    """One RealSense camera: name, serial number, pose, stream size [px] and rate [Hz]."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    serial: str
    pose: PoseValues
    width: int = Field(default=640, ge=1)
    height: int = Field(default=480, ge=1)
    fps: int = Field(default=30, ge=1)


class DriverKind(StrEnum):
    """The robot a set-up drives: a Franka Panda, or the simulated STAND-IN for tests."""

    FRANKA = "franka"
    SIMULATED = "simulated"


def _relative_to_file(value: Path, info: ValidationInfo) -> Path:
    """A relative path in the set-up file names a place beside the file."""
    base = (info.context or {}).get("base")
    return value if value.is_absolute() or base is None else Path(base) / value


class PerceptionSetup(BaseModel):
    """How object poses are measured on the robot (see the module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    reference: Path
    reference_frames: int = Field(default=1, ge=1)
    objects: dict[str, str] = Field(default_factory=dict)
    fixed: dict[str, PositionValues | PoseValues] = Field(default_factory=dict)
    masks: MaskSource = MaskSource.MODELS
    detector: str = DEFAULT_DETECTOR
    segmenter: str = DEFAULT_SEGMENTER
    box_threshold: float = Field(default=0.35, ge=0.0, le=1.0)
    device: str = "cpu"

    _reference = field_validator("reference")(_relative_to_file)

    def fixed_poses(self) -> dict[str, Pose]:
        """``fixed`` as poses (identity rotation where only a position is given)."""
        return {
            name: Pose.from_pos_quat(v) if len(v) == 7 else Pose.from_position(v)
            for name, v in self.fixed.items()
        }


class SimulatedSetup(BaseModel):
    """The simulated STAND-IN's scenes: an RGB-D folder, one frame per scene."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    scenes: Path

    _scenes = field_validator("scenes")(_relative_to_file)


class HardwareSetup(BaseModel):
    """Everything needed to connect to the robot, drive it safely and perceive its scene."""

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True)

    driver: DriverKind = DriverKind.FRANKA
    host: str | None = Field(default=None, min_length=1)
    home: PoseValues
    limits: SafetyLimits
    cameras: list[CameraSetup] = Field(default_factory=list)
    control_period: float = Field(default=0.04, gt=0.0)
    gripper_speed: float = Field(default=0.05, gt=0.0)
    grasp_force: float = Field(default=20.0, gt=0.0)
    perception: PerceptionSetup | None = None
    simulated: SimulatedSetup | None = None

    @model_validator(mode="after")
    def _driver_needs(self) -> HardwareSetup:
        if self.driver is DriverKind.FRANKA:
            if self.host is None or not self.cameras:
                raise ValueError("the franka driver needs host (the FCI address) and cameras")
            if self.simulated is not None:
                raise ValueError("simulated: is only for driver: simulated")
            if self.perception is not None and self.perception.masks is MaskSource.RECORDED:
                raise ValueError(
                    "perception.masks: recorded stands in for the detector on the simulated "
                    "driver only; real cameras record no masks"
                )
        elif self.simulated is None:
            raise ValueError("driver: simulated needs simulated: {scenes: FOLDER}")
        return self

    def home_pose(self) -> Pose:
        """``home`` as a pose."""
        return Pose.from_pos_quat(self.home)


def load_setup(path: Path) -> HardwareSetup:
    """Read and validate a set-up file; any problem is one error naming the field."""
    try:
        raw = yaml.safe_load(path.read_text())
        return HardwareSetup.model_validate(raw, context={"base": path.parent})
    except (OSError, yaml.YAMLError) as exc:
        raise RobotConfigError(f"cannot read the hardware set-up {path}: {exc}") from None
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(map(str, e['loc'])) or 'setup'}: {e['msg']}"
            for e in exc.errors(include_url=False)
        )
        raise RobotConfigError(f"hardware set-up {path}: {problems}") from None


def connect(setup: HardwareSetup) -> FrankaPanda:
    """Open the cameras and the arm of a ``franka`` set-up (needs the ``robot`` extra)."""
    if setup.host is None:
        raise RobotConfigError("connect() opens a franka set-up, which names its host")
    rig = RealSenseRig(
        [
            RealSenseCamera(c.name, c.serial, Pose.from_pos_quat(c.pose), c.width, c.height, c.fps)
            for c in setup.cameras
        ]
    )
    try:
        config = FrankaConfig(setup.host, setup.gripper_speed, setup.grasp_force)
        return FrankaPanda(config, setup.limits, rig)
    except BaseException:
        rig.close()
        raise
