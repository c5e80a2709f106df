"""The shared robosuite world: an arm on OSC_POSE, a table, and a task's primitive bodies.

robosuite 1.5 builds the robot (a Panda by default; any of
:data:`~demoforge.envs.robosuite_tasks.arms.ARMS`, whose grippers differ only in
:class:`~demoforge.envs.robosuite_tasks.arms.ArmTool`), its OSC_POSE controller (absolute
goals in the world frame, full orientation) and the table arena; a task adds its bodies as
MJCF made from primitives (:mod:`demoforge.envs.robosuite_tasks.mjcf`). An episode starts
with ``mj_resetData`` on the one compiled model, then the scene's poses: fixtures (no joint
to the world) are moved by their model ``body_pos``/``body_quat``, objects by their free
joints. Nothing of the previous episode survives a reset, so a replay reproduces its
recording exactly.

MimicGen's set-up, shared by every task: the table 0.8 x 0.8 x 0.05 m at 0.8 m, OSC_POSE at
20 Hz (the task spec's ``control_period``), and the arm's start pose its home joints plus
robosuite's default gaussian noise of 0.02 rad. The noise is drawn from the scene's seed
(stream :data:`START_STREAM`), so a scene starts the arm the same way every time it is
reset to; a scene without a seed (imported, perceived) starts it at home.

MuJoCo's quaternions are ``wxyz``; converted here, at the boundary.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import xml.etree.ElementTree as ET
from abc import abstractmethod
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Observation, Pose, Scene
from demoforge.core.camera import CameraView, check_image_size
from demoforge.core.demo import ACTION_DIM
from demoforge.core.seeding import derive_rng
from demoforge.envs.base import SceneEpisodes, TaskSpec
from demoforge.envs.quiet import c_output_silenced
from demoforge.envs.robosuite_tasks.arms import ARMS, OSC_STIFFNESS, ArmTool, mend_robot_models
from demoforge.envs.robosuite_tasks.compiled_osc import CompiledOSC
from demoforge.envs.robosuite_tasks.kinematics import ArmReach, body_box
from demoforge.errors import DependencyNotInstalled
from demoforge.geometry.boxes import PlanGeometry

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering without a display
try:
    with c_output_silenced():
        from robosuite.controllers import load_composite_controller_config
        from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
        from robosuite.models.arenas import TableArena
        from robosuite.models.tasks import ManipulationTask
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise DependencyNotInstalled(
        f"the robosuite tasks need robosuite 1.5 and MuJoCo < 3.4 ({exc}); install the "
        "'robosuite' extra: scripts/install-robosuite.sh"
    ) from exc
logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
mend_robot_models()

TABLE_TOP = 0.8  # [m] height of the table surface, world frame
TABLE_SIZE = (0.8, 0.8, 0.05)  # [m] full extents, MimicGen's; the Panda's base at x = -0.56
START_NOISE = 0.02  # [rad] std of the arm's start joints about home (robosuite's "default")
START_STREAM = 3  # the start pose's RNG stream of a scene seed (data.sources: expert 1, split 2)
DISTRIBUTIONS = ("d0", "d1")
CONTROL_LOOPS = ("compiled", "robosuite")  # who runs a control step's physics substeps
FINGER_RADIUS = 0.01  # [m] the finger pads around the tool frame, for the plan validator


@dataclass(frozen=True)
class CameraConfig:
    """The overview camera: a MuJoCo camera of the model, rendered at ``width`` x ``height``."""

    width: int = 128
    height: int = 128
    name: str = "overview"
    # The table's mirror finish makes MuJoCo draw the scene twice (55 ms a 128 x 128 frame on
    # llvmpipe, 35 ms without); at these sizes it shows as nothing (results/rendering.md)
    reflections: bool = False

    def __post_init__(self) -> None:
        check_image_size(self.width, self.height)


def yaw_pose(x: float, y: float, z: float, yaw: float) -> Pose:
    """A pose at ``(x, y, z)`` [m] rotated by ``yaw`` [rad] about world z."""
    return Pose(np.array([x, y, z]), Rotation.from_euler("z", yaw))


def _osc_pose_config(kp: float) -> dict[str, Any]:
    """The BASIC composite controller of robosuite with its arm on absolute world-frame OSC_POSE."""
    config: dict[str, Any] = load_composite_controller_config(controller="BASIC")
    arm = config["body_parts"]["right"]
    arm.update(input_type="absolute", input_ref_frame="world", kp=kp)
    config["body_parts"] = {"right": arm}
    return config


class _PrimitiveEnv(ManipulationEnv):
    """A robosuite env: an arm, table, the task's MJCF bodies, no observables, no reward."""

    def __init__(self, bodies: Sequence[str], on_reset: Callable[[], None], **kwargs: Any):
        self._bodies = list(bodies)
        self._on_reset = on_reset
        super().__init__(**kwargs)

    def _load_model(self) -> None:
        super()._load_model()
        robot = self.robots[0].robot_model
        robot.set_base_xpos(robot.base_xpos_offset["table"](TABLE_SIZE[0]))
        arena = TableArena(table_full_size=TABLE_SIZE, table_offset=(0.0, 0.0, TABLE_TOP))
        arena.set_origin([0, 0, 0])
        self.model = ManipulationTask(mujoco_arena=arena, mujoco_robots=[robot])
        for xml in self._bodies:
            self.model.worldbody.append(ET.fromstring(xml))

    def _setup_observables(self) -> OrderedDict[str, Any]:
        return OrderedDict()  # we read the state directly; observables cost time every substep

    def _reset_internal(self) -> None:
        super()._reset_internal()
        self._on_reset()

    def reward(self, action: Any = None) -> float:
        return 0.0


class SuiteTask(SceneEpisodes):
    """Base of the robosuite tasks; a subclass defines its bodies, scenes and success test.

    Subclasses provide :meth:`bodies` (MJCF strings, one per top-level body, including the
    ``overview`` camera), :meth:`sample_scene`, :meth:`apply_scene`, :meth:`object_poses`
    and :meth:`success_report`; :meth:`after_step` is an optional hook (e.g. to track the
    story of a long task). ``distribution`` (``"d0"`` or ``"d1"``) says how scenes are drawn.
    ``robot``: the arm (one of ``spec.arms``), each with robosuite's default gripper;
    ``stiffness``: its OSC_POSE ``kp`` (default: the arm's, from :data:`OSC_STIFFNESS`).
    ``control_loop``: ``"compiled"`` (default) runs a control step's substeps in one compiled
    call (:mod:`~demoforge.envs.robosuite_tasks.compiled_osc`), ``"robosuite"`` in robosuite's
    own Python controller; the two give the same trajectories, bit for bit (a test holds them).
    """

    spec: ClassVar[TaskSpec]
    distribution: ClassVar[str] = "d0"
    solid_objects: ClassVar[tuple[str, ...]] = ()  # free bodies the plan validator boxes

    def __init__(
        self,
        *,
        camera: CameraConfig | None = None,
        render_every_step: bool = False,
        render_on_reset: bool = True,
        image_size: tuple[int, int] | None = None,
        robot: str = ARMS[0],
        stiffness: float | None = None,
        control_loop: Literal["compiled", "robosuite"] = "compiled",
    ) -> None:
        self.robot = self.spec.check_arm(robot)
        self.stiffness = OSC_STIFFNESS[robot] if stiffness is None else stiffness
        if control_loop not in CONTROL_LOOPS:
            raise ValueError(f"control_loop must be one of {CONTROL_LOOPS}, got {control_loop!r}")
        if self.distribution not in DISTRIBUTIONS:
            raise ValueError(
                f"distribution must be one of {DISTRIBUTIONS}, got {self.distribution!r}"
            )
        self.camera = camera or CameraConfig()
        if image_size is not None:  # (width, height) [px] of the named cameras' images
            self.camera = dataclasses.replace(
                self.camera, width=image_size[0], height=image_size[1]
            )
        self.render_every_step = render_every_step
        self.render_on_reset = render_on_reset
        self._pending: Scene | None = None
        self._scene: Scene | None = None
        self._step = 0
        with c_output_silenced():
            self._env = _PrimitiveEnv(
                self.bodies(),
                self._place_pending_scene,
                robots=self.robot,
                controller_configs=_osc_pose_config(self.stiffness),
                initialization_noise={"magnitude": 0.0, "type": "gaussian"},
                use_camera_obs=False,
                has_renderer=False,
                has_offscreen_renderer=True,
                control_freq=1.0 / self.spec.control_period,
                horizon=10**9,
                ignore_done=True,
                hard_reset=False,
            )
        self.sim = self._env.sim
        self._robot = self._env.robots[0]
        self._home_joints = np.array(self._robot.init_qpos, dtype=np.float64)
        self.control_loop = control_loop
        self._advance: Callable[[NDArray[np.float64]], Any] = (
            CompiledOSC(self._env).step if control_loop == "compiled" else self._env.step
        )
        self._tool: ArmTool | None = None  # measured at the first reset, the gripper open
        if not self.camera.reflections:
            self.sim.model.mat_reflectance[:] = 0.0

    # -- subclass hooks -----------------------------------------------------------------------
    @abstractmethod
    def bodies(self) -> list[str]:
        """The task's MJCF bodies (and camera), added to the world body of the model."""

    @abstractmethod
    def apply_scene(self, scene: Scene) -> None:
        """Set fixture and object poses (and joints) as ``scene`` says, on a reset state."""

    @abstractmethod
    def object_poses(self) -> dict[str, Pose]:
        """Current pose of every named object."""

    def after_step(self) -> None:  # noqa: B027 - an optional hook, empty by design
        """Called after each control step."""

    def after_reset(self) -> None:  # noqa: B027 - an optional hook, empty by design
        """Called once the scene is placed, before the first observation."""

    # -- TaskEnv -------------------------------------------------------------------------------
    def reset_to(self, scene: Scene) -> Observation:
        """Reset the MuJoCo state and the controller, then place everything as ``scene`` says.

        The scene is made :meth:`~demoforge.core.Scene.storable` first: contact grows a
        quaternion's last bit into another outcome, so the scene a run keeps (``env.scene``)
        must reset the simulator to the same bits once written and read back.
        """
        self.spec.check_scene(scene)
        scene = scene.storable()
        self._robot.init_qpos = self._home_joints + self.start_noise(scene)
        self._pending = scene
        try:
            self._env.reset()
        finally:
            self._pending = None
        if self._tool is None:
            self._tool = ArmTool.of(self._robot, self.sim)
        self._scene = scene
        self._step = 0
        self.after_reset()
        return self.observe(render=self.render_on_reset)

    def start_noise(self, scene: Scene) -> NDArray[np.float64]:
        """The offsets [rad] of the arm's start joints from home in ``scene`` (see the module)."""
        if scene.seed is None:
            return np.zeros_like(self._home_joints)
        rng = derive_rng(scene.seed, START_STREAM)
        return rng.normal(0.0, START_NOISE, size=self._home_joints.shape)

    def _place_pending_scene(self) -> None:
        if self._pending is not None:
            self.apply_scene(self._pending)
            self.sim.forward()

    def step(self, action: ArrayLike) -> Observation:
        """Apply one absolute EE-goal action (8 values) for one control step (50 ms)."""
        goal = np.asarray(action, dtype=np.float64).reshape(-1)
        if goal.shape != (ACTION_DIM,) or not np.all(np.isfinite(goal)):
            raise ValueError(f"action must be {ACTION_DIM} finite values, got {goal}")
        rotation = Rotation.from_quat(goal[3:7])
        position = self.tool.site_goal(self.spec.workspace.clip(goal[:3]), rotation)
        self._advance(
            np.concatenate([position, rotation.as_rotvec(), [np.clip(goal[7], -1.0, 1.0)]])
        )
        # mj_step leaves body poses one physics step behind the joints; a forward pass makes the
        # observation and the image those of the state reached (the dynamics are unchanged, and
        # a frame drawn later from the joints alone is the same, pixel for pixel)
        self.sim.forward()
        self.after_step()
        self._step += 1
        return self.observe(render=self.render_every_step)

    def is_success(self) -> bool:
        """All success criteria hold."""
        return all(self.success_report().values())

    def render(self, camera: str = "overview") -> NDArray[np.uint8]:
        """RGB image ``(H, W, 3)`` from the overview camera."""
        if camera != "overview":
            raise ValueError(f"unknown camera {camera!r}; the robosuite tasks have 'overview'")
        return self._read_camera(self.camera.width, self.camera.height)

    def render_view(self, view: CameraView) -> NDArray[np.uint8]:
        """RGB image ``(H, W, 3)`` from ``view``: the overview camera, moved there for the frame."""
        model = self.sim.model
        camera = model.camera_name2id(self.camera.name)
        kept = (model.cam_pos[camera].copy(), model.cam_quat[camera].copy(), model.cam_fovy[camera])
        # the overview camera hangs from the world body: its pose is in the world frame
        model.cam_pos[camera] = view.eye
        model.cam_quat[camera] = view.rotation().as_quat(scalar_first=True)
        model.cam_fovy[camera] = view.fov
        try:
            self.sim.forward()
            return self._read_camera(view.width, view.height)
        finally:
            model.cam_pos[camera], model.cam_quat[camera], model.cam_fovy[camera] = kept
            self.sim.forward()

    def _read_camera(self, width: int, height: int) -> NDArray[np.uint8]:
        image = self.sim.render(width=width, height=height, camera_name=self.camera.name)
        return np.ascontiguousarray(image[::-1], dtype=np.uint8)  # OpenGL rows run bottom-up

    def pose_snapshot(self) -> tuple[NDArray[np.float64], ...]:
        """Joint positions, mocap poses and geom colours (a task may colour a geom by state)."""
        data, model = self.sim.data, self.sim.model
        return (
            data.qpos.copy(),
            data.mocap_pos.copy(),
            data.mocap_quat.copy(),
            model.geom_rgba.copy(),
        )

    def show_snapshot(self, snapshot: object) -> None:
        """Set the state of ``snapshot`` (of :meth:`pose_snapshot`) and recompute the poses."""
        qpos, mocap_pos, mocap_quat, geom_rgba = cast(tuple[NDArray[np.float64], ...], snapshot)
        data, model = self.sim.data, self.sim.model
        data.qpos[:], data.mocap_pos[:], data.mocap_quat[:] = qpos, mocap_pos, mocap_quat
        model.geom_rgba[:] = geom_rgba
        self.sim.forward()

    def close(self) -> None:
        """Release the simulator and its renderer."""
        self._env.close()

    def plan_geometry(self) -> PlanGeometry:
        """The table top, :attr:`solid_objects` as boxes as they stand, and the arm's reach."""
        boxes = tuple(body_box(self.sim, name) for name in self.solid_objects)
        return PlanGeometry(
            TABLE_TOP, boxes, FINGER_RADIUS, 0.0, ArmReach(self), self.tool.opening_axis()
        )

    # -- helpers -------------------------------------------------------------------------------
    def observe(self, *, render: bool) -> Observation:
        """The current observation; images only when ``render``."""
        images = {"overview": self.render()} if render else {}
        return Observation(
            step=self._step,
            eef_pose=self.eef_pose(),
            gripper_width=self.gripper_width(),
            object_poses=self.object_poses(),
            images=images,
        )

    @property
    def tool(self) -> ArmTool:
        """The arm's tool frame and finger opening (known once an episode has started)."""
        if self._tool is None:
            raise RuntimeError("call reset() or reset_to() before stepping the arm")
        return self._tool

    def eef_pose(self) -> Pose:
        """The tool frame's world pose: the grip site, on a Panda (the frame OSC_POSE drives)."""
        return self.tool.tool_pose()

    def gripper_width(self) -> float:
        """Finger opening [m]."""
        return self.tool.opening()

    def body_pose(self, name: str) -> Pose:
        """World pose of MuJoCo body ``name``."""
        i = self.sim.model.body_name2id(name)
        return Pose.from_pos_quat(
            np.concatenate([self.sim.data.xpos[i], self.sim.data.xquat[i]]), scalar_first=True
        )

    def set_fixture_pose(self, name: str, pose: Pose) -> None:
        """Move a body welded to the world (a fixture) by editing the model."""
        i = self.sim.model.body_name2id(name)
        self.sim.model.body_pos[i] = pose.position
        self.sim.model.body_quat[i] = pose.as_quat(scalar_first=True)

    def set_free_pose(self, name: str, pose: Pose) -> None:
        """Teleport free body ``name`` (its joint is ``<name>_joint``) and stop it."""
        self.sim.data.set_joint_qpos(f"{name}_joint", pose.as_pos_quat(scalar_first=True))
        self.sim.data.set_joint_qvel(f"{name}_joint", np.zeros(6))

    def joint_position(self, name: str) -> float:
        """Position of a hinge [rad] or slide [m] joint."""
        return float(self.sim.data.get_joint_qpos(name))

    def set_joint_position(self, name: str, value: float) -> None:
        """Set a hinge [rad] or slide [m] joint, at rest."""
        self.sim.data.set_joint_qpos(name, value)
        self.sim.data.set_joint_qvel(name, 0.0)

    def touching_robot(self, body: str) -> bool:
        """Whether any geom of ``body`` touches a geom of the robot or its gripper."""
        model, data = self.sim.model, self.sim.data
        target = model.body_name2id(body)
        for contact in data.contact[: data.ncon]:
            b1, b2 = model.geom_bodyid[contact.geom1], model.geom_bodyid[contact.geom2]
            if target in (b1, b2):
                other = b2 if b1 == target else b1
                if model.body_id2name(other).startswith(("robot0", "gripper0")):
                    return True
        return False


def relative_pose(frame: Pose, pose: Pose) -> Pose:
    """``pose`` expressed in ``frame`` (``frame⁻¹ · pose``)."""
    return frame.inv() @ pose
