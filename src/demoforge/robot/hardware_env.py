"""``HardwareTaskEnv``: the ``TaskEnv`` that ``generate`` drives, on a real robot.

A rollout on hardware:

- ``reset``: the gripper opens, the arm travels home within the limits, the operator resets
  the scene, and the object poses are perceived from the cameras (the operator is asked
  again, with the reason, while an object cannot be posed);
- ``step``: the action goes through the :class:`~demoforge.robot.guard.GuardedRobot`; an
  unsafe one is refused before the driver sees it, the robot stops and
  :class:`~demoforge.robot.errors.UnsafeCommandError` is raised;
- ``is_success``: the operator says (asked once per episode).

A real scene cannot be restored exactly: ``reset_to`` asks the operator to place the objects
where the stored scene had them, and :attr:`scene` is the scene as perceived.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from demoforge.core import Observation, Pose, Scene
from demoforge.core.demo import GRIPPER_OPEN, ParamValue
from demoforge.envs.base import TaskSpec
from demoforge.perception.errors import PerceptionError
from demoforge.robot.errors import RobotConfigError, RobotError, UnsafeCommandError
from demoforge.robot.guard import GuardedRobot
from demoforge.robot.limits import SafetyLimits, check_goal, check_trajectory, parse_action
from demoforge.robot.object_poses import ObjectPoseSource
from demoforge.robot.operator import Operator
from demoforge.robot.protocol import Capture, Robot


@dataclass(frozen=True, eq=False)
class HardwareTaskConfig:
    """A task on hardware: its spec, the robot's limits, home pose and control rate.

    ``control_period`` [s] is the time each action is given (the rate actions were
    recorded at; 0.04 s is 25 Hz). ``perceive_every_step``: perceive the objects after every
    action (slow) instead of holding the poses perceived at reset. ``reset_attempts``: how
    often the operator is asked to fix a scene whose objects cannot be posed.
    """

    spec: TaskSpec
    limits: SafetyLimits
    home: Pose
    control_period: float = 0.04
    perceive_every_step: bool = False
    reset_attempts: int = 3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.control_period) and self.control_period > 0):
            raise RobotConfigError(
                f"HardwareTaskConfig.control_period must be positive [s], got "
                f"{self.control_period!r}"
            )
        if self.reset_attempts < 1:
            raise RobotConfigError(
                f"HardwareTaskConfig.reset_attempts must be >= 1, got {self.reset_attempts!r}"
            )
        try:
            check_goal(self.home, self.limits)
        except UnsafeCommandError as exc:
            raise RobotConfigError(f"HardwareTaskConfig.home: {exc}") from None


def _placement(scene: Scene) -> str:
    """Where a stored scene's objects go, for the operator: millimetres and yaw in degrees."""
    rows = []
    for name, pose in scene.object_poses.items():
        x, y, z = 1000.0 * pose.position
        yaw = pose.rotation.as_euler("ZYX", degrees=True)[0]
        rows.append(f"  {name}: x {x:.0f} mm, y {y:.0f} mm, z {z:.0f} mm, yaw {yaw:.0f} deg")
    return "\n".join(rows)


class HardwareTaskEnv:
    """A task run on ``robot`` with ``operator`` in the loop and poses from ``poses``."""

    def __init__(
        self,
        robot: Robot,
        operator: Operator,
        poses: ObjectPoseSource,
        config: HardwareTaskConfig,
        *,
        render_on_reset: bool = True,
    ) -> None:
        self.spec: TaskSpec = config.spec
        self.config = config
        self.robot = GuardedRobot(robot, config.limits)
        self.operator = operator
        self.poses = poses
        self.render_on_reset = render_on_reset
        self._scene: Scene | None = None
        self._objects: dict[str, Pose] = {}
        self._step = 0
        self._verdict: bool | None = None

    @property
    def scene(self) -> Scene:
        """The current episode's initial scene, as perceived."""
        return self._episode()

    def _episode(self) -> Scene:
        if self._scene is None:
            raise RobotError("no episode yet: call reset() or reset_to() first")
        return self._scene

    def reset(self, seed: int | None = None) -> Observation:
        """Go home, have the operator set up a new scene, perceive it."""
        request = (
            f"Set up a new scene for {self.spec.name!r} (episode seed {seed}): "
            f"{self.spec.description} Place {', '.join(self.spec.object_names)} anew."
        )
        return self._start(request, seed, {})

    def reset_to(self, scene: Scene) -> Observation:
        """Go home, have the operator place the objects as in ``scene``, perceive it."""
        if scene.task != self.spec.name:
            raise RobotError(f"scene is of task {scene.task!r}, this env runs {self.spec.name!r}")
        request = f"Place the objects as in the stored scene:\n{_placement(scene)}"
        return self._start(request, scene.seed, dict(scene.params))

    def _start(self, request: str, seed: int | None, params: dict[str, ParamValue]) -> Observation:
        self.robot.set_gripper(GRIPPER_OPEN)
        self.robot.travel_to(self.config.home)
        self._scene, self._verdict, self._step = None, None, 0
        for _ in range(self.config.reset_attempts):
            self.operator.reset_scene(request)
            capture = self.robot.capture()
            try:
                self._objects = self._perceive(capture)
            except PerceptionError as exc:
                request = f"The scene could not be perceived: {exc}\nPlease fix it."
                continue
            self._scene = Scene(self.spec.name, self._objects, params, seed)
            images = {n: i.rgb for n, i in capture.images.items()} if self.render_on_reset else {}
            return self._observation(images)
        raise RobotError(
            f"the scene could not be perceived after {self.config.reset_attempts} resets; "
            f"last: {request}"
        )

    def _perceive(self, capture: Capture) -> dict[str, Pose]:
        poses = self.poses.poses(capture)
        missing = sorted(set(self.spec.object_names) - set(poses))
        if missing:
            raise PerceptionError(f"no pose for {missing}")
        return {name: poses[name] for name in self.spec.object_names}

    def _observation(self, images: dict[str, NDArray[np.uint8]]) -> Observation:
        return Observation(
            self._step,
            self.robot.ee_pose(),
            self.robot.gripper_width(),
            self._objects,
            images,
        )

    def check_plan(self, actions: ArrayLike) -> None:
        """Refuse a whole action sequence from the current goal before anything moves."""
        self._episode()
        check_trajectory(
            self.robot.last_goal(),
            np.asarray(actions),
            self.config.control_period,
            self.config.limits,
        )

    def step(self, action: ArrayLike) -> Observation:
        """Send one absolute EE goal through the safety guard; refused: stop and raise."""
        self._episode()
        try:
            goal, gripper = parse_action(action)
            self.robot.send(goal, gripper, self.config.control_period)
        except UnsafeCommandError:
            self.robot.stop()
            raise
        self._step += 1
        if self.config.perceive_every_step:
            self._objects = self._perceive(self.robot.capture())
        return self._observation({})

    def is_success(self) -> bool:
        """The operator's verdict on this episode (asked once)."""
        self._episode()
        if self._verdict is None:
            self._verdict = self.operator.confirm_success(self.spec.description)
        return self._verdict

    def success_report(self) -> dict[str, bool]:
        """The single criterion on hardware: the operator's verdict."""
        return {"operator": self.is_success()}

    def render(self, camera: str = "overview") -> NDArray[np.uint8]:
        """The current RGB image of ``camera``."""
        capture = self.robot.capture()
        if camera not in capture.images:
            raise RobotError(f"no camera {camera!r}; the cameras are {sorted(capture.images)}")
        return capture.images[camera].rgb

    def close(self) -> None:
        """Stop the robot and release it."""
        self.robot.close()
