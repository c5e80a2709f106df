"""RGB-D renders with ground truth of a mug moving on a table (MuJoCo), for measuring perception.

The scene is built from primitives: a mug (a closed cylinder and a box handle set towards the
top, so no rotation maps it onto itself) and a table top, seen by the same ring of depth
cameras as :mod:`demoforge.perception.sim.blocks`. The mug is moved kinematically along a
path that slides it, turns it about the vertical by 120 degrees, lifts and tips it by 30
degrees and sets it down again. MuJoCo renders colour, metric depth and geom segmentation
offscreen (``MUJOCO_GL=egl`` where there is no display).
"""

from __future__ import annotations

import os

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from demoforge.core import Pose
from demoforge.perception.cameras import Camera, RGBDImage
from demoforge.perception.deps import require
from demoforge.perception.frames import RGBDEpisode, RGBDFrame
from demoforge.perception.sim.blocks import RenderedEpisode, RigConfig, ring_cameras

MUG_RADIUS = 0.04  # [m]
MUG_HALF_HEIGHT = 0.05  # [m]

_XML = """
<mujoco model="mug-scene">
  <visual><global offwidth="1280" offheight="960"/></visual>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1" directional="true"/>
    <geom name="table" type="box" size="0.6 0.6 0.02" pos="0 0 -0.02" rgba="0.85 0.85 0.85 1"/>
    <body name="mug" pos="0 0 {half}">
      <freejoint/>
      <geom type="cylinder" size="{radius} {half}" rgba="0.8 0.2 0.2 1"/>
      <geom type="box" size="0.018 0.007 0.022" pos="{handle_x} 0 0.018" rgba="0.8 0.2 0.2 1"/>
    </body>
    {cameras}
  </worldbody>
</mujoco>
"""


def _camera_xml(camera: Camera, fov_deg: float) -> str:
    """A MuJoCo camera (looks along its -z, y up) at the optical-frame camera's pose."""
    axes = camera.pose.rotation.as_matrix()
    right, up = axes[:, 0], -axes[:, 1]
    values = " ".join(f"{v:.6f}" for v in (*right, *up))
    pos = " ".join(f"{v:.6f}" for v in camera.pose.position)
    return f'<camera name="{camera.name}" pos="{pos}" xyaxes="{values}" fovy="{fov_deg}"/>'


def mug_path(n_frames: int) -> list[Pose]:
    """The mug's pose at each frame: slide, turn 120 deg, lift and tip 30 deg, set down."""
    poses = []
    for s in np.linspace(0.0, 1.0, n_frames):
        position = np.array([-0.08 + 0.16 * s, 0.06 - 0.12 * s, MUG_HALF_HEIGHT])
        lift = np.sin(np.pi * s) ** 2
        position[2] += 0.08 * lift
        rotation = Rotation.from_euler("zx", [120.0 * s, 30.0 * lift], degrees=True)
        poses.append(Pose(position, rotation))
    return poses


def _frame(
    renderer: object,
    model: object,
    data: object,
    camera: str,
    mug_body: int,
    noise: float,
    rng: np.random.Generator,
) -> tuple[RGBDImage, NDArray[np.bool_]]:
    r = renderer
    r.update_scene(data, camera)  # type: ignore[attr-defined]
    rgb = np.asarray(r.render(), dtype=np.uint8).copy()  # type: ignore[attr-defined]
    r.enable_depth_rendering()  # type: ignore[attr-defined]
    r.update_scene(data, camera)  # type: ignore[attr-defined]
    depth = np.asarray(r.render(), dtype=np.float64).copy()  # type: ignore[attr-defined]
    r.disable_depth_rendering()  # type: ignore[attr-defined]
    r.enable_segmentation_rendering()  # type: ignore[attr-defined]
    r.update_scene(data, camera)  # type: ignore[attr-defined]
    seg = np.asarray(r.render())[..., 0]  # type: ignore[attr-defined]
    r.disable_segmentation_rendering()  # type: ignore[attr-defined]
    if noise > 0.0:
        depth = depth + rng.normal(0.0, noise, size=depth.shape)
    depth[seg < 0] = 0.0  # nothing hit: no depth
    geom_body = np.asarray(model.geom_bodyid)  # type: ignore[attr-defined]
    mask = (seg >= 0) & (geom_body[np.clip(seg, 0, None)] == mug_body)
    return RGBDImage(rgb, depth.astype(np.float32)), mask


def render_mug_episode(
    n_frames: int = 20,
    *,
    rig: RigConfig | None = None,
    depth_noise: float = 0.0,
    seed: int = 0,
) -> RenderedEpisode:
    """The mug path rendered by every camera of ``rig``; truth under the object name ``mug``.

    ``depth_noise`` [m] is the standard deviation of Gaussian noise added to the depth.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen, no display needed (before import)
    mujoco = require("mujoco", "the simulated mug scene")
    rig = rig or RigConfig()
    cameras = ring_cameras(rig)
    xml = _XML.format(
        half=MUG_HALF_HEIGHT,
        radius=MUG_RADIUS,
        handle_x=MUG_RADIUS + 0.015,
        cameras="\n    ".join(_camera_xml(c, rig.fov_deg) for c in cameras.values()),
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mug_body = model.body("mug").id
    rng = np.random.default_rng(seed)
    renderer = mujoco.Renderer(model, rig.height, rig.width)
    frames, truth = [], []
    try:
        for i, pose in enumerate(mug_path(n_frames)):
            data.qpos[:7] = pose.as_pos_quat(scalar_first=True)
            mujoco.mj_forward(model, data)
            rendered = {
                c: _frame(renderer, model, data, c, mug_body, depth_noise, rng) for c in cameras
            }
            images = {c: r[0] for c, r in rendered.items()}
            frames.append(
                RGBDFrame(i, 0.1 * i, images, {c: {"mug": r[1]} for c, r in rendered.items()})
            )
            truth.append(
                Pose(
                    data.xpos[mug_body].copy(),
                    Rotation.from_quat(data.xquat[mug_body], scalar_first=True),
                )
            )
    finally:
        renderer.close()
    return RenderedEpisode(RGBDEpisode(cameras, frames, "cam0"), {"mug": truth})
