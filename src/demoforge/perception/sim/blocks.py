"""RGB-D renders with ground truth from the block tasks (pybullet), for measuring perception.

:func:`render_block_episode` records a scripted-expert episode of a block task and renders,
every few steps, each of several depth cameras placed around the table (pybullet's Tiny
renderer: colour, depth buffer, segmentation), with the true object poses of that step. The
segmentation gives each object's mask, which stands in for the detector when the pose error
is measured. Blocks start with a random yaw, so the episode has rotations to recover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Pose, Scene
from demoforge.core.seeding import derive_rng
from demoforge.perception.cameras import Camera, CameraIntrinsics, RGBDImage
from demoforge.perception.frames import RGBDEpisode, RGBDFrame, RobotTrack

NEAR, FAR = 0.05, 3.0  # [m] clip planes of the simulated depth cameras
BLOCK_BODIES = {"blue_block": "blue_block", "green_block": "green_block"}  # object -> body


@dataclass(frozen=True)
class RigConfig:
    """Depth cameras on a ring around ``target`` [m].

    ``count`` cameras ``distance`` [m] away, ``elevation_deg`` above the table, images of
    ``width`` x ``height`` [px] with a vertical field of view of ``fov_deg``.
    """

    count: int = 3
    distance: float = 0.65
    elevation_deg: float = 50.0
    azimuth_offset_deg: float = 30.0
    target: tuple[float, float, float] = (0.0, 0.0, 0.03)
    width: int = 320
    height: int = 240
    fov_deg: float = 45.0


@dataclass(frozen=True, eq=False)
class RenderedEpisode:
    """An RGB-D episode with the true pose of each measured object at every frame."""

    episode: RGBDEpisode
    truth: dict[str, list[Pose]] = field(default_factory=dict)


def look_at(eye: ArrayLike, target: ArrayLike) -> Pose:
    """``T_camera→world`` of an optical-frame camera at ``eye`` looking at ``target`` (z up)."""
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return Pose(np.asarray(eye, float), Rotation.from_matrix(np.stack([right, down, forward], 1)))


def ring_cameras(rig: RigConfig) -> dict[str, Camera]:
    """The rig's cameras, named ``cam0``, ``cam1``, ... (``cam0`` is the overview)."""
    intrinsics = CameraIntrinsics.from_fov(rig.width, rig.height, rig.fov_deg)
    cameras = {}
    for i in range(rig.count):
        azimuth = math.radians(rig.azimuth_offset_deg + 360.0 * i / rig.count)
        elevation = math.radians(rig.elevation_deg)
        offset = rig.distance * np.array(
            [
                math.cos(elevation) * math.cos(azimuth),
                math.cos(elevation) * math.sin(azimuth),
                math.sin(elevation),
            ]
        )
        eye = np.asarray(rig.target) + offset
        cameras[f"cam{i}"] = Camera(f"cam{i}", intrinsics, look_at(eye, rig.target))
    return cameras


def _render(
    client: object,
    camera: Camera,
    body_ids: dict[str, int],
    depth_noise: float,
    rng: np.random.Generator,
) -> tuple[RGBDImage, dict[str, NDArray[np.bool_]]]:
    """One camera's colour, metric depth and per-object masks (pybullet Tiny renderer)."""
    import pybullet as p

    k = camera.intrinsics
    eye = camera.pose.position
    rotation = camera.pose.rotation.as_matrix()
    target = eye + rotation[:, 2]
    up = -rotation[:, 1]
    fov = math.degrees(2.0 * math.atan(0.5 * k.height / k.fy))
    view = client.computeViewMatrix(eye.tolist(), target.tolist(), up.tolist())  # type: ignore[attr-defined]
    proj = client.computeProjectionMatrixFOV(fov, k.width / k.height, NEAR, FAR)  # type: ignore[attr-defined]
    _, _, rgba, buffer, seg = client.getCameraImage(  # type: ignore[attr-defined]
        k.width, k.height, view, proj, renderer=p.ER_TINY_RENDERER
    )
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(k.height, k.width, 4)[..., :3].copy()
    buffer = np.asarray(buffer, dtype=np.float64).reshape(k.height, k.width)
    depth = FAR * NEAR / (FAR - (FAR - NEAR) * buffer)
    if depth_noise > 0.0:
        depth = depth + rng.normal(0.0, depth_noise, size=depth.shape)
    depth[buffer >= 1.0] = 0.0  # nothing hit: no depth, as a depth camera reports it
    seg = np.asarray(seg).reshape(k.height, k.width)
    masks = {name: seg == body for name, body in body_ids.items()}
    return RGBDImage(rgb, depth.astype(np.float32)), masks


def _render_frame(
    world: object,
    cameras: dict[str, Camera],
    depth_noise: float,
    rng: np.random.Generator,
    index: int,
    time: float,
) -> RGBDFrame:
    """Frame ``index`` at ``time`` [s]: every camera's render of the block world ``world``."""
    ids = world.sim._bodies_idx  # type: ignore[attr-defined]
    body_ids = {n: ids[b] for n, b in BLOCK_BODIES.items() if b in ids}  # pick-place: one block
    client = world.sim.physics_client  # type: ignore[attr-defined]
    rendered = {c: _render(client, cam, body_ids, depth_noise, rng) for c, cam in cameras.items()}
    return RGBDFrame(
        index, time, {c: r[0] for c, r in rendered.items()}, {c: r[1] for c, r in rendered.items()}
    )


def render_block_scenes(
    task: str, scenes: list[Scene], *, rig: RigConfig | None = None
) -> RenderedEpisode:
    """Each of ``scenes`` (of ``task``) at rest, as one frame, with the robot at home.

    What a camera sees of a new scene the operator set up; frame ``k`` is ``scenes[k]``.
    """
    from demoforge.envs import make_env

    cameras = ring_cameras(rig or RigConfig())
    env = make_env(task, render_on_reset=False)
    frames: list[RGBDFrame] = []
    truth: dict[str, list[Pose]] = {
        name: [] for name in BLOCK_BODIES if name in scenes[0].object_poses
    }
    try:
        for k, scene in enumerate(scenes):
            obs = env.reset_to(scene)
            frames.append(_render_frame(env, cameras, 0.0, np.random.default_rng(k), k, float(k)))
            for name, poses in truth.items():
                poses.append(obs.object_poses[name])
    finally:
        env.close()
    return RenderedEpisode(RGBDEpisode(cameras, frames, "cam0"), truth)


def _yawed(scene: Scene, rng: np.random.Generator) -> Scene:
    """The scene with each block turned about z by up to 40 degrees."""
    poses = dict(scene.object_poses)
    for name in BLOCK_BODIES:
        yaw = Rotation.from_euler("z", rng.uniform(-40.0, 40.0), degrees=True)
        poses[name] = Pose(poses[name].position, yaw)
    return Scene(scene.task, poses, scene.params, scene.seed)


def render_block_episode(
    task: str = "stack",
    *,
    seed: int = 0,
    every: int = 10,
    rig: RigConfig | None = None,
    depth_noise: float = 0.0,
) -> RenderedEpisode:
    """A scripted-expert episode of ``task`` rendered every ``every`` steps (see module doc).

    ``depth_noise`` [m] is the standard deviation of Gaussian noise added to the depth.
    """
    from demoforge.envs import make_env
    from demoforge.envs.experts import block_expert

    rng = derive_rng(seed, 7)
    cameras = ring_cameras(rig or RigConfig())
    env = make_env(task, render_on_reset=False)
    try:
        env.reset(seed)
        first = env.reset_to(_yawed(env.scene, rng))
        expert = block_expert(env.scene, first, derive_rng(seed, 1))
        frames: list[RGBDFrame] = []
        truth: dict[str, list[Pose]] = {name: [] for name in BLOCK_BODIES}
        robot_rows: list[tuple[NDArray[np.float64], float, float]] = []
        obs = first
        action = np.zeros(8)
        for step in range(env.spec.step_budget):
            if expert.done:
                break
            action = expert.act(obs)
            if step % every == 0:  # env is a BlockWorld: its pybullet client renders
                frames.append(
                    _render_frame(env, cameras, depth_noise, rng, len(frames), step * 0.04)
                )
                for name in BLOCK_BODIES:
                    truth[name].append(obs.object_poses[name])
                robot_rows.append((obs.eef_pose.as_pos_quat(), obs.gripper_width, float(action[7])))
            obs = env.step(action)
    finally:
        env.close()
    robot = RobotTrack(
        np.stack([r[0] for r in robot_rows]),
        np.array([r[1] for r in robot_rows]),
        np.array([r[2] for r in robot_rows]),
    )
    return RenderedEpisode(RGBDEpisode(cameras, frames, "cam0", robot), truth)
