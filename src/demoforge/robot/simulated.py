"""``SimulatedRobot``: a kinematic STAND-IN for hardware, for tests; never a command's default.

The end effector is wherever it was last told to go, the gripper is open or closed at
once, and the cameras show whatever images the test gave them. Every command it receives is
recorded, so a test can assert what reached the "driver" and what did not.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from demoforge.core import Pose
from demoforge.perception.cameras import Camera, CameraIntrinsics, RGBDImage
from demoforge.perception.frames import ObjectMasks, RGBDFrame
from demoforge.robot.errors import RobotError
from demoforge.robot.operator import Operator
from demoforge.robot.protocol import Capture

OPEN_WIDTH = 0.08  # [m] the Franka hand's full opening


@dataclass(frozen=True, eq=False)
class Move:
    """A ``move_to`` the simulated robot received."""

    goal: Pose
    duration: float


def blank_camera(name: str = "overview") -> tuple[Camera, RGBDImage]:
    """A 64x48 camera 1 m above the origin looking down, and a grey image of a flat table."""
    intrinsics = CameraIntrinsics.from_fov(64, 48, 45.0)
    down = Pose(np.array([0.0, 0.0, 1.0]), Rotation.from_euler("x", 180.0, degrees=True))
    image = RGBDImage(np.full((48, 64, 3), 128, np.uint8), np.ones((48, 64), np.float32))
    return Camera(name, intrinsics, down), image


class SimulatedRobot:
    """A kinematic arm (a STAND-IN implementing :class:`~demoforge.robot.protocol.Robot`).

    ``images`` are what each camera in ``cameras`` shows (:meth:`show` changes them);
    without either it has one :func:`blank_camera`. ``closed_width`` [m] is the finger
    opening when closed (e.g. the width of a grasped object).
    """

    def __init__(
        self,
        pose: Pose,
        *,
        cameras: Mapping[str, Camera] | None = None,
        images: Mapping[str, RGBDImage] | None = None,
        closed_width: float = 0.0,
    ) -> None:
        if cameras is None or images is None:
            camera, image = blank_camera()
            cameras, images = {camera.name: camera}, {camera.name: image}
        self.cameras = dict(cameras)
        self.images = dict(images)
        self.masks: dict[str, ObjectMasks] = {}
        self.closed_width = closed_width
        self.moves: list[Move] = []
        self.gripper_commands: list[float] = []
        self.stops = 0
        self.closed = False
        self._pose = pose
        self._gripper = -1.0
        self._time = 0.0

    def show(
        self, images: Mapping[str, RGBDImage], masks: Mapping[str, ObjectMasks] | None = None
    ) -> None:
        """What the cameras see from now on (and, optionally, the scene's segmentation)."""
        self.images = dict(images)
        self.masks = dict(masks or {})

    def _check_open(self) -> None:
        if self.closed:
            raise RobotError("the simulated robot was closed")

    def move_to(self, goal: Pose, duration: float) -> None:
        """Record the move and put the end effector at ``goal`` (``duration`` passes)."""
        self._check_open()
        self.moves.append(Move(goal, duration))
        self._pose = goal
        self._time += duration

    def set_gripper(self, command: float) -> None:
        """Record the command; the gripper opens (< 0) or closes at once."""
        self._check_open()
        self.gripper_commands.append(command)
        self._gripper = command

    def ee_pose(self) -> Pose:
        """Where the end effector was last sent."""
        return self._pose

    def gripper_width(self) -> float:
        """The full opening when open, ``closed_width`` when closed [m]."""
        return OPEN_WIDTH if self._gripper < 0 else self.closed_width

    def capture(self) -> Capture:
        """The images the cameras show."""
        self._check_open()
        return Capture(self.cameras, self.images, self._time, self.masks)

    def stop(self) -> None:
        """Record the stop."""
        self.stops += 1

    def close(self) -> None:
        """Refuse further commands."""
        self.closed = True


class ScenePlayback:
    """The STAND-IN for a world around a :class:`SimulatedRobot`: recorded scenes in turn.

    Each time ``operator`` resets the scene, ``robot``'s cameras show the next of ``scenes``
    (their images and recorded masks), so perception sees a new arrangement of the objects.
    The scenes are a rendered RGB-D episode with one frame per scene; running out of them is
    an error. Success is still the operator's to say.
    """

    def __init__(self, operator: Operator, robot: SimulatedRobot, scenes: Sequence[RGBDFrame]):
        if not scenes:
            raise RobotError("the simulated robot needs at least one scene to show")
        self.operator = operator
        self.robot = robot
        self.scenes = list(scenes)
        self.shown = 0

    def reset_scene(self, request: str) -> None:
        """The operator's reset, then the next scene on the cameras."""
        self.operator.reset_scene(request)
        if self.shown >= len(self.scenes):
            raise RobotError(
                f"the simulated robot has shown all {len(self.scenes)} of its recorded scenes"
            )
        scene = self.scenes[self.shown]
        self.robot.show(scene.images, scene.masks)
        self.shown += 1

    def confirm_success(self, task: str) -> bool:
        """The operator's verdict."""
        return self.operator.confirm_success(task)
