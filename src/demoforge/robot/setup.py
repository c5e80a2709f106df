"""A hardware set-up file (YAML): the arm's address, the cameras, the limits, home.

Example::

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

Camera poses are ``T_camera→world`` of the optical frame (x right, y down, z forward), from
the user's extrinsic calibration. :func:`connect` opens the arm and the cameras.
"""

from __future__ import annotations

from pathlib import Path

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from demoforge.core import Pose
from demoforge.robot.errors import RobotConfigError
from demoforge.robot.franky import FrankaConfig, FrankaPanda
from demoforge.robot.limits import SafetyLimits
from demoforge.robot.realsense import RealSenseCamera, RealSenseRig

PoseValues = tuple[float, float, float, float, float, float, float]


class CameraSetup(BaseModel):
    """One RealSense camera: name, serial number, pose, stream size [px] and rate [Hz]."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    serial: str
    pose: PoseValues
    width: int = Field(default=640, ge=1)
    height: int = Field(default=480, ge=1)
    fps: int = Field(default=30, ge=1)


class HardwareSetup(BaseModel):
    """Everything needed to connect to the robot and drive it safely."""

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True)

    host: str = Field(min_length=1)
    home: PoseValues
    limits: SafetyLimits
    cameras: list[CameraSetup] = Field(min_length=1)
    control_period: float = Field(default=0.04, gt=0.0)
    gripper_speed: float = Field(default=0.05, gt=0.0)
    grasp_force: float = Field(default=20.0, gt=0.0)

    def home_pose(self) -> Pose:
        """``home`` as a pose."""
        return Pose.from_pos_quat(self.home)


def load_setup(path: Path) -> HardwareSetup:
    """Read and validate a set-up file; any problem is one error naming the field."""
    try:
        raw = yaml.safe_load(path.read_text())
        return HardwareSetup.model_validate(raw)
    except (OSError, yaml.YAMLError) as exc:
        raise RobotConfigError(f"cannot read the hardware set-up {path}: {exc}") from None
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors(include_url=False)
        )
        raise RobotConfigError(f"hardware set-up {path}: {problems}") from None


def connect(setup: HardwareSetup) -> FrankaPanda:
    """Open the cameras and the arm of ``setup`` (needs the ``robot`` extra)."""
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
