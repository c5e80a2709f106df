"""The shared pybullet world of the block tasks: Panda, table, blocks, goal ghosts, camera.

Geometry follows panda-gym 3.0.7: a 4 cm cube, a table whose top is z = 0, the Panda's
base at x = -0.6 m, panda-gym's end-effector IK with the gripper pointing down.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import re
import tempfile
from abc import abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from demoforge.core import Observation, Pose, Scene
from demoforge.core.camera import CameraView, check_image_size
from demoforge.core.demo import ACTION_DIM
from demoforge.envs.base import SceneEpisodes, TaskSpec
from demoforge.envs.blocks.kinematics import PandaReach
from demoforge.envs.controller import PGainConfig, goal_to_displacement_action
from demoforge.envs.quiet import c_output_silenced, ctrl_c_deferred
from demoforge.geometry.boxes import Box, PlanGeometry

BLOCK_SIZE = 0.04  # [m] edge of every cube
# [m] a displaced block's least distance, centre to centre in xy, from every other object
# and from fingers low over the table: a block's diagonal and a little, so it lands clear
DISPLACE_CLEARANCE = 0.06
BASE_POSITION = (-0.6, 0.0, 0.0)  # [m] the Panda's base, as panda-gym places it
FINGER_RADIUS = 0.01  # [m] the fingertips around the end-effector point, for the validator
GREEN = (0.1, 0.9, 0.1)
BLUE = (0.1, 0.1, 0.9)
GHOST_ALPHA = 0.3
TABLE = (1.1, 0.7, 0.4)  # [m] length (x), width (y), height: panda-gym's table, top at z = 0
TABLE_RGB = (0.95, 0.95, 0.95)  # panda-gym's table colour
# The table's faces as (outward normal, corners counter-clockwise seen from outside), in units
# of its half extents; the bottom is left out
_BOX_FACES_BUT_THE_BOTTOM = (
    ((0, 0, 1), ((-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1))),
    ((1, 0, 0), ((1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1))),
    ((-1, 0, 0), ((-1, 1, -1), (-1, -1, -1), (-1, -1, 1), (-1, 1, 1))),
    ((0, 1, 0), ((1, 1, -1), (-1, 1, -1), (-1, 1, 1), (1, 1, 1))),
    ((0, -1, 0), ((-1, -1, -1), (1, -1, -1), (1, -1, 1), (-1, -1, 1))),
)
# The floor as the Tiny renderer draws panda-gym's dark plane (rgba 0.15) under its light. The
# plane itself is not drawn: a 6 m box costs the renderer more than the whole arm, and the
# pixels nothing covers (segmentation -1) get this colour instead, which looks the same.
FLOOR_RGB = (35, 35, 35)
_FLOOR_RGBA = np.array([*FLOOR_RGB, 255], dtype=np.uint8).view(np.uint32)[0]


@dataclass(frozen=True)
class CameraConfig:
    """A pybullet yaw/pitch camera aimed at ``target`` [m]; angles in degrees."""

    width: int = 128
    height: int = 128
    target: tuple[float, float, float] = (-0.05, 0.0, 0.0)
    distance: float = 0.9
    yaw: float = 90.0
    pitch: float = -50.0
    fov: float = 60.0

    def __post_init__(self) -> None:
        check_image_size(self.width, self.height)


CAMERAS: dict[str, CameraConfig] = {
    "overview": CameraConfig(),
    # From the table's side, away from the arm, its view two objects' widths past the square
    # the blocks and goals are drawn from: a block is 5-6 px of an 84 px image, not 3 as in
    # the overview's, and the arm comes down from its top edge rather than across the table
    "workspace": CameraConfig(target=(0.0, 0.0, 0.08), distance=0.85, yaw=0.0, fov=42.0),
}
"""The block tasks' named cameras: ``overview`` (what a person, G and the vision policy are
shown) and ``workspace`` (a closer view; the vision policy did worse on it:
benchmarks/results/il-ablation.md)."""


# Of every body: its id, base position, orientation (xyzw), linear and angular velocity, and
# the position and velocity of each joint
BodyState = tuple[int, tuple[float, ...], tuple[float, ...], tuple[float, ...], tuple[float, ...]]
BodyPoses = tuple[tuple[BodyState, tuple[tuple[float, float], ...]], ...]


def simply_drawn_panda_urdf() -> Path:
    """panda-gym's Panda URDF with its collision meshes as the visual ones.

    The visual meshes have 100,000 triangles, which the Tiny renderer draws in about 25 ms a
    frame; the collision meshes have 3,500. Inertia and collision shapes are untouched, so the
    physics is the same to the last bit (tests/envs/test_rendering.py).
    """
    return Path(_urdf_folder(os.getpid()).name) / "panda.urdf"


@functools.cache
def _urdf_folder(pid: int) -> tempfile.TemporaryDirectory[str]:
    """The folder of the URDF for process ``pid`` (a forked worker writes its own)."""
    import pybullet_data

    robot_dir = Path(pybullet_data.getDataPath()) / "franka_panda"
    urdf = (robot_dir / "panda.urdf").read_text()
    urdf = re.sub(r"package://meshes/visual/(\w+)\.obj", r"package://meshes/collision/\1.obj", urdf)
    folder = tempfile.TemporaryDirectory(prefix="demoforge-panda-")
    (Path(folder.name) / "panda.urdf").write_text(urdf.replace("package://", f"{robot_dir}/"))
    return folder


@functools.cache
def _simply_drawn_panda() -> type:
    """panda-gym's Panda, loaded from :func:`simply_drawn_panda_urdf`."""
    from panda_gym.envs.robots.panda import Panda

    class SimplyDrawnPanda(Panda):
        def _load_robot(self, file_name: str, base_position: NDArray[np.float64]) -> None:
            super()._load_robot(str(simply_drawn_panda_urdf()), base_position)

    return SimplyDrawnPanda


class BlockWorld(SceneEpisodes):
    """Base of the block tasks; a subclass defines its bodies, scenes and success test.

    Subclasses provide :meth:`_build_bodies`, :meth:`sample_scene`, :meth:`_apply_scene`,
    :meth:`_object_poses` and :meth:`success_report`; :meth:`_after_step` is an optional hook.
    """

    spec: TaskSpec

    def __init__(
        self,
        *,
        gains: PGainConfig | None = None,
        camera: CameraConfig | None = None,
        render_every_step: bool = False,
        render_on_reset: bool = True,
        image_size: tuple[int, int] | None = None,
        cameras: Sequence[str] = ("overview",),
    ) -> None:
        self.gains = gains or PGainConfig()
        unknown = [name for name in cameras if name not in CAMERAS]
        if unknown or not cameras:
            raise ValueError(
                f"unknown cameras {unknown or list(cameras)}; the block tasks have "
                f"{', '.join(CAMERAS)}"
            )
        self.cameras = {**CAMERAS, "overview": camera or CAMERAS["overview"]}
        if image_size is not None:  # (width, height) [px] of the named cameras' images
            self.cameras = {
                name: dataclasses.replace(c, width=image_size[0], height=image_size[1])
                for name, c in self.cameras.items()
            }
        self.observed_cameras = tuple(cameras)
        self.render_every_step = render_every_step
        self.render_on_reset = render_on_reset
        self._solids: list[str] = []
        self._backgrounds: dict[tuple[object, ...], NDArray[np.uint32]] = {}  # per camera
        self._build_world()
        self._scene: Scene | None = None
        self._step = 0
        self._touched: set[str] = set()  # solids the robot has touched this episode
        self._reach: PandaReach | None = None  # made when a plan is first checked

    def _build_world(self) -> None:
        """Connect a fresh pybullet world and build the robot, table and task bodies.

        Every episode gets a fresh world: ``restoreState`` leaves solver and contact caches
        from the previous episode behind, so a replay would drift from its recording.
        """
        with c_output_silenced(), ctrl_c_deferred():
            from panda_gym.pybullet import PyBullet

            self.sim = PyBullet(render_mode="rgb_array", renderer="Tiny")
            panda = _simply_drawn_panda()
        self.robot = panda(
            self.sim,
            block_gripper=False,
            base_position=np.array(BASE_POSITION),
            control_type="ee",
        )
        self._solids = []
        with self.sim.no_rendering():
            self.sim.create_plane(z_offset=-0.4)
            self.sim.create_table(length=TABLE[0], width=TABLE[1], height=TABLE[2], x_offset=-0.3)
            self._build_bodies()
            self._draw_fewer_triangles()
        self.robot.reset()
        self._fresh = True

    def _draw_fewer_triangles(self) -> None:
        """Draw the floor as background and the table without its bottom, once per camera.

        No camera above the floor sees the bottom, but the Tiny renderer culls no faces: it
        cost 0.5 ms a frame. The table drawn is a body with no collision shape, and the box
        that collides is hidden: the physics is as built. The table drawn is hidden too: a
        camera above its top sees it only where nothing else is (see :meth:`_draw`).
        """
        client = self.sim.physics_client
        for body in ("plane", "table"):
            client.changeVisualShape(self.sim._bodies_idx[body], -1, rgbaColor=[0.0, 0.0, 0.0, 0.0])
        self._table_drawn = _add_drawn_table(client, alpha=0.0)

    # -- subclass hooks -----------------------------------------------------------------------
    @abstractmethod
    def _build_bodies(self) -> None:
        """Create the task's blocks and ghosts in ``self.sim``."""

    @abstractmethod
    def _apply_scene(self, scene: Scene) -> None:
        """Place bodies as ``scene`` says (called on a freshly restored world)."""

    @abstractmethod
    def _object_poses(self) -> dict[str, Pose]:
        """Current pose of every named object."""

    def _after_step(self) -> None:  # noqa: B027 - an optional hook, empty by design
        """Called after each control step (e.g. to move walking blocks)."""

    # -- TaskEnv -------------------------------------------------------------------------------
    def reset_to(self, scene: Scene) -> Observation:
        """Restore the world as built, then place everything as ``scene`` says."""
        self.spec.check_scene(scene)
        if not self._fresh:
            self.sim.close()
            self._build_world()
        self._fresh = False
        self._apply_scene(scene)
        self._scene = scene
        self._step = 0
        self._touched = set()
        return self.observe(render=self.render_on_reset)

    def step(self, action: ArrayLike) -> Observation:
        """Apply one absolute EE-goal action (8 values) for one control step (40 ms)."""
        goal = np.asarray(action, dtype=np.float64).reshape(-1)
        if goal.shape != (ACTION_DIM,) or not np.all(np.isfinite(goal)):
            raise ValueError(f"action must be {ACTION_DIM} finite values, got {goal}")
        goal = goal.copy()
        goal[:3] = self.spec.workspace.clip(goal[:3])
        self.robot.set_action(goal_to_displacement_action(goal, self.ee_position(), self.gains))
        self.sim.step()
        self._touched.update(s for s in self._solids if s not in self._touched
                             and self.touching_robot(s))  # fmt: skip
        self._after_step()
        self._step += 1
        return self.observe(render=self.render_every_step)

    def is_success(self) -> bool:
        """All success criteria hold."""
        return all(self.success_report().values())

    @property
    def camera(self) -> CameraConfig:
        """The overview camera's settings."""
        return self.cameras["overview"]

    def render(self, camera: str = "overview") -> NDArray[np.uint8]:
        """RGB image ``(H, W, 3)`` from the named camera (:data:`CAMERAS`), Tiny renderer."""
        if camera not in self.cameras:
            raise ValueError(
                f"unknown camera {camera!r}; block tasks have {', '.join(self.cameras)}"
            )
        c = self.cameras[camera]
        client = self.sim.physics_client
        view = client.computeViewMatrixFromYawPitchRoll(
            c.target, c.distance, c.yaw, c.pitch, 0.0, 2
        )
        return self._draw(view, c.fov, c.width, c.height)

    def render_view(self, view: CameraView) -> NDArray[np.uint8]:
        """RGB image ``(H, W, 3)`` from ``view``, Tiny renderer."""
        matrix = self.sim.physics_client.computeViewMatrix(view.eye, view.target, (0, 0, 1))
        return self._draw(matrix, view.fov, view.width, view.height)

    def _draw(
        self, view: Sequence[float], fov: float, width: int, height: int
    ) -> NDArray[np.uint8]:
        """The picture from ``view``; from above the table, over a picture of the table.

        Nothing that moves is ever below the table's top, so from above it the table hides
        nothing and nothing lights or shades it: its pixels are those of the table drawn
        alone, wherever the bodies drawn without it leave the picture empty, and the table's
        half of the Tiny renderer's work is done once per camera. The pixels are those of
        the table drawn with the bodies but where a body's bottom face lies on the table's
        top: that depth tie the renderer broke pixel by pixel, now the body always wins
        (8 pixels of 5342 frames, tests/envs/test_rendering.py, rendering.md).
        """
        client = self.sim.physics_client
        proj = client.computeProjectionMatrixFOV(fov, width / height, 0.05, 5.0)
        if eye_height(view) > 0.0:
            key = (tuple(view), tuple(proj), width, height)
            if key not in self._backgrounds:
                self._backgrounds[key] = _table_picture(view, proj, width, height)
            return _picture(client, view, proj, width, height, self._backgrounds[key])
        client.changeVisualShape(self._table_drawn, -1, rgbaColor=[*TABLE_RGB, 1.0])
        try:
            return _picture(client, view, proj, width, height, _FLOOR_RGBA)
        finally:
            client.changeVisualShape(self._table_drawn, -1, rgbaColor=[0.0, 0.0, 0.0, 0.0])

    def pose_snapshot(self) -> BodyPoses:
        """Pose and velocity of every body and joint."""
        client = self.sim.physics_client
        snapshot = []
        for index in range(client.getNumBodies()):
            body = client.getBodyUniqueId(index)
            base = (
                body,
                *client.getBasePositionAndOrientation(body),
                *client.getBaseVelocity(body),
            )
            joints = client.getJointStates(body, range(client.getNumJoints(body))) or ()
            snapshot.append((base, tuple((j[0], j[1]) for j in joints)))
        return tuple(snapshot)

    def show_snapshot(self, snapshot: object) -> None:
        """Pose every body as ``snapshot`` (of :meth:`pose_snapshot`) says."""
        client = self.sim.physics_client
        for (body, position, orientation, linear, angular), joints in cast(BodyPoses, snapshot):
            client.resetBasePositionAndOrientation(body, position, orientation)
            client.resetBaseVelocity(body, linear, angular)
            for joint, (angle, speed) in enumerate(joints):
                client.resetJointState(body, joint, angle, speed)

    def close(self) -> None:
        """Disconnect from pybullet."""
        self.sim.close()
        if self._reach is not None:
            self._reach.close()
            self._reach = None

    def plan_geometry(self) -> PlanGeometry:
        """The table top, the solid blocks as they stand, and the Panda's reach."""
        if self._reach is None:
            with c_output_silenced():
                self._reach = PandaReach(str(simply_drawn_panda_urdf()), np.array(BASE_POSITION))
        boxes = tuple(
            Box(name, self.body_pose(name), np.full(3, BLOCK_SIZE / 2)) for name in self._solids
        )
        left, right = (np.asarray(self.sim.get_link_position("panda", link))
                       for link in self.robot.fingers_indices)  # fmt: skip
        opening = self.eef_pose().rotation.inv().apply(left - right)
        return PlanGeometry(0.0, boxes, FINGER_RADIUS, 0.0, self._reach,
                            opening / np.linalg.norm(opening))  # fmt: skip

    # -- Displaceable ---------------------------------------------------------------------------
    def displaceable_objects(self) -> tuple[str, ...]:
        """The solid blocks (see :class:`~demoforge.envs.base.Displaceable`)."""
        return tuple(self._solids)

    def displace(self, name: str, offset_xy: ArrayLike) -> Observation | None:
        """Slide block ``name`` by ``offset_xy`` [m] (see ``envs.base.Displaceable``)."""
        if name not in self._solids:
            raise ValueError(f"{name!r} is not a block of {self.spec.name}: {self._solids}")
        pose = self.body_pose(name)
        resting = abs(pose.position[2] - BLOCK_SIZE / 2) < 0.005
        if name in self._touched or self.touching_robot(name) or not resting:
            return None
        target = pose.position + np.array([*np.asarray(offset_xy, dtype=np.float64), 0.0])
        near = [p.position for n, p in self._object_poses().items() if n != name]
        if self.ee_position()[2] < 1.5 * BLOCK_SIZE:  # fingertips at a block's height block it
            near.append(self.ee_position())
        if not self.spec.workspace.contains(target) or any(
            np.linalg.norm((target - other)[:2]) < DISPLACE_CLEARANCE for other in near
        ):
            return None
        self.set_body_pose(name, Pose(target, pose.rotation))
        self.sim.physics_client.resetBaseVelocity(self.sim._bodies_idx[name], [0, 0, 0], [0, 0, 0])
        return self.observe(render=self.render_every_step)

    # -- helpers -------------------------------------------------------------------------------
    def observe(self, *, render: bool) -> Observation:
        """The current observation; images (of each observed camera) only when ``render``."""
        images = {name: self.render(name) for name in self.observed_cameras} if render else {}
        return Observation(
            step=self._step,
            eef_pose=self.eef_pose(),
            gripper_width=float(self.robot.get_fingers_width()),
            object_poses=self._object_poses(),
            images=images,
        )

    def eef_pose(self) -> Pose:
        """The end-effector's (grasp point's) world pose."""
        return Pose.from_pos_quat(
            np.concatenate(
                [self.ee_position(), self.sim.get_link_orientation("panda", self.robot.ee_link)]
            )
        )

    def ee_position(self) -> NDArray[np.float64]:
        """End-effector (grasp point) position [m]."""
        return np.asarray(self.robot.get_ee_position(), dtype=np.float64)

    def body_pose(self, body: str) -> Pose:
        """World pose of a pybullet body by name."""
        return Pose.from_pos_quat(
            np.concatenate([self.sim.get_base_position(body), self.sim.get_base_orientation(body)])
        )

    def set_body_pose(self, body: str, pose: Pose) -> None:
        """Teleport a body (velocity is left as it is)."""
        self.sim.set_base_pose(body, pose.position, pose.as_quat())

    def touching_robot(self, body: str) -> bool:
        """Whether ``body`` is in contact with any link of the Panda."""
        client = self.sim.physics_client
        contacts = client.getContactPoints(
            bodyA=self.sim._bodies_idx[body], bodyB=self.sim._bodies_idx["panda"]
        )
        return len(contacts) > 0

    def body_speed(self, body: str) -> float:
        """Linear speed of a body [m/s]."""
        return float(np.linalg.norm(self.sim.get_base_velocity(body)))

    def create_block(self, name: str, rgb: tuple[float, float, float], *, ghost: bool) -> None:
        """A 4 cm cube: solid (1 kg) or a see-through, collision-free goal marker."""
        if not ghost:
            self._solids.append(name)
        self.sim.create_box(
            body_name=name,
            half_extents=np.full(3, BLOCK_SIZE / 2),
            mass=0.0 if ghost else 1.0,
            ghost=ghost,
            position=np.array([0.0, 0.0, BLOCK_SIZE / 2]),
            rgba_color=np.array([*rgb, GHOST_ALPHA if ghost else 1.0]),
        )


def eye_height(view: Sequence[float]) -> float:
    """The height [m] of the eye of a pybullet view matrix (16 values, column-major)."""
    matrix = np.asarray(view, dtype=np.float64).reshape(4, 4).T  # world -> camera
    return float(-(matrix[:3, :3].T @ matrix[:3, 3])[2])


def _add_drawn_table(client: Any, alpha: float) -> int:
    """Add the table as drawn (its faces but the bottom, no collision shape) to ``client``."""
    import pybullet as p

    half = np.asarray(TABLE) / 2
    vertices: list[list[float]] = []
    normals: list[list[int]] = []
    indices: list[int] = []
    for normal, corners in _BOX_FACES_BUT_THE_BOTTOM:
        indices += [len(vertices) + i for i in (0, 1, 2, 0, 2, 3)]
        vertices += [(np.asarray(corner) * half).tolist() for corner in corners]
        normals += [list(normal)] * 4
    shape = client.createVisualShape(
        p.GEOM_MESH,
        vertices=vertices,
        indices=indices,
        normals=normals,
        rgbaColor=[*TABLE_RGB, alpha],
        specularColor=[0.0, 0.0, 0.0],
    )
    return int(client.createMultiBody(0.0, -1, shape, [-0.3, 0.0, -TABLE[2] / 2]))


def _picture(
    client: Any,
    view: Sequence[float],
    proj: Sequence[float],
    width: int,
    height: int,
    under: NDArray[np.uint32] | np.uint32,
) -> NDArray[np.uint8]:
    """RGB ``(height, width, 3)`` of the Tiny renderer, ``under`` where nothing was drawn."""
    import pybullet as p

    _, _, rgba, _, segmentation = client.getCameraImage(
        width, height, view, proj, renderer=p.ER_TINY_RENDERER
    )
    # each pixel's RGBA as one uint32: filling the empty pixels in is then one masked copy
    # (10 us; a masked store of RGB triples takes 350 us, a tenth of the frame)
    pixels = np.ascontiguousarray(rgba, dtype=np.uint8).reshape(height, width, 4)
    packed = pixels.view(np.uint32).reshape(height, width)
    np.copyto(packed, under, where=np.asarray(segmentation).reshape(height, width) < 0)
    return pixels[..., :3]


def _table_picture(
    view: Sequence[float], proj: Sequence[float], width: int, height: int
) -> NDArray[np.uint32]:
    """The table alone on the floor from ``view``, each pixel's RGBA as one uint32."""
    import pybullet as p
    from pybullet_utils.bullet_client import BulletClient

    with c_output_silenced(), ctrl_c_deferred():  # a half-made client complains when collected
        client = BulletClient(connection_mode=p.DIRECT)
    try:
        _add_drawn_table(client, alpha=1.0)
        picture = _picture(client, view, proj, width, height, _FLOOR_RGBA)
    finally:
        client.disconnect()
    rgba = np.concatenate([picture, np.full((height, width, 1), 255, np.uint8)], axis=2)
    return rgba.view(np.uint32).reshape(height, width)


def pose_params(poses: Mapping[str, Pose]) -> dict[str, list[float]]:
    """Poses as JSON-ready 7-vectors (for messages and tests)."""
    return {k: v.as_pos_quat().round(4).tolist() for k, v in poses.items()}
