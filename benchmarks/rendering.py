"""Milliseconds per camera frame for each renderer that installs here, at 84, 128 and 256 px.

    python benchmarks/rendering.py

Block tasks (pybullet): the Tiny renderer on panda-gym's world as it builds it, with and
without shadows and the segmentation mask; with the Panda drawn by its collision meshes, then
the floor filled in as background, then the table drawn without its bottom (demoforge's
default, all three); and pybullet's EGL plugin on Mesa's llvmpipe. robosuite tasks (MuJoCo):
EGL and OSMesa (both on llvmpipe), with the table's reflection (robosuite's look) and without
(demoforge's).

Each case draws the same mid-episode state of the stack (or coffee) expert demo; a frame of
each at 128 px is saved beside the table, to check by eye. Run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from provenance import commit_and_date

SIZES = (84, 128, 256)
BLOCK_CASES = (
    "tiny, panda-gym's world",
    "tiny, panda-gym's world, no shadows",
    "tiny, panda-gym's world, no segmentation mask",
    "tiny, Panda by its collision meshes",
    "tiny, Panda by its collision meshes, floor as background",
    "tiny, Panda by its collision meshes, floor as background, table without its bottom (default)",
    "EGL plugin, panda-gym's world",
    "EGL plugin, Panda by its collision meshes",
)
MUJOCO_CASES = ("reflection", "no reflection (default)")


def _load_egl_plugin_on_connect() -> None:
    """Load pybullet's EGL renderer into each new world before any body (it draws only those)."""
    import pkgutil

    from panda_gym.pybullet import PyBullet

    connect = PyBullet.__init__

    def connect_with_egl(self: PyBullet, *args: object, **kwargs: object) -> None:
        connect(self, *args, **kwargs)  # type: ignore[arg-type]
        plugin = pkgutil.get_loader("eglRenderer")
        self.physics_client.loadPlugin(plugin.get_filename(), "_eglRendererPlugin")  # type: ignore[union-attr]

    PyBullet.__init__ = connect_with_egl  # type: ignore[method-assign]


def _hide_floor(env: object) -> None:
    client = env.sim.physics_client  # type: ignore[attr-defined]
    client.changeVisualShape(env.sim._bodies_idx["plane"], -1, rgbaColor=[0, 0, 0, 0])  # type: ignore[attr-defined]


def _time_ms(draw: Callable[[], np.ndarray], frames: int) -> tuple[float, np.ndarray]:
    image = draw()  # warm: the first frame builds caches
    start = time.perf_counter()
    for _ in range(frames):
        image = draw()
    return (time.perf_counter() - start) / frames * 1000, image


def block_case(case: str, frames: int) -> dict[str, object]:
    """One pybullet case in this process: ms per frame at each size, and its 128 px frame."""
    import pybullet as p

    from demoforge.data.sources import record_expert_demo
    from demoforge.envs import make_env
    from demoforge.envs.blocks import world

    if "panda-gym's world" in case:
        from panda_gym.envs.robots.panda import Panda

        world._simply_drawn_panda = lambda: Panda  # type: ignore[assignment]
    if "(default)" not in case:  # the world as panda-gym builds it, but for the Panda
        hide_floor = "floor as background" in case
        world.BlockWorld._draw_fewer_triangles = (  # type: ignore[method-assign]
            lambda self: _hide_floor(self) if hide_floor else None
        )
    if case.startswith("EGL"):
        _load_egl_plugin_on_connect()
    env = make_env("stack", render_on_reset=False)
    demo = record_expert_demo(env, seed=0, images=False)
    env.reset_to(demo.scene)
    for action in demo.actions[:60]:
        env.step(action)
    client = env.sim.physics_client  # type: ignore[attr-defined]
    renderer = p.ER_BULLET_HARDWARE_OPENGL if case.startswith("EGL") else p.ER_TINY_RENDERER
    c = env.camera  # type: ignore[attr-defined]
    view = client.computeViewMatrixFromYawPitchRoll(c.target, c.distance, c.yaw, c.pitch, 0, 2)
    options: dict[str, int] = {}
    if "no shadows" in case:
        options["shadow"] = 0
    if "no segmentation" in case:
        options["flags"] = p.ER_NO_SEGMENTATION_MASK
    ms, frame = {}, None
    for size in SIZES:
        proj = client.computeProjectionMatrixFOV(c.fov, 1.0, 0.05, 5.0)
        if case.startswith("tiny") and not options:  # the env's own render (its floor fill)
            env.cameras["overview"] = dataclasses.replace(c, width=size, height=size)  # type: ignore[attr-defined]
            draw = env.render
        else:

            def draw(size: int = size, proj: list[float] = proj) -> np.ndarray:
                rgba = client.getCameraImage(size, size, view, proj, renderer=renderer, **options)[
                    2
                ]
                return np.asarray(rgba, dtype=np.uint8).reshape(size, size, 4)[..., :3]

        ms[size], image = _time_ms(draw, frames)
        if size == 128:
            frame = image
    return {"ms": ms, "frame": frame}


def mujoco_case(case: str, frames: int) -> dict[str, object]:
    """One MuJoCo case in this process (the GL backend is this process's MUJOCO_GL)."""
    from demoforge.data.sources import record_expert_demo
    from demoforge.envs import make_env
    from demoforge.envs.robosuite_tasks.world import CameraConfig

    ms, frame = {}, None
    for size in SIZES:
        camera = CameraConfig(size, size, reflections=case == "reflection")
        env = make_env("coffee", render_on_reset=False, camera=camera)
        demo = record_expert_demo(env, seed=0, images=False)
        env.reset_to(demo.scene)
        for action in demo.actions[:60]:
            env.step(action)
        ms[size], image = _time_ms(env.render, frames)
        if size == 128:
            frame = image
        env.close()
    return {"ms": ms, "frame": frame}


def _child(kind: str, case: str, frames: int, backend: str | None = None) -> dict[str, object]:
    """Run one case in a fresh process (GL contexts and plugins do not mix in one)."""
    env = dict(os.environ)
    if backend is not None:
        env["MUJOCO_GL"] = backend
        if backend == "osmesa":
            env["PYOPENGL_PLATFORM"] = "osmesa"
    result = subprocess.run(
        [sys.executable, __file__, "--child", kind, case, "--frames", str(frames)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    lines = [line for line in result.stdout.splitlines() if line.startswith("{")]
    if result.returncode != 0 or not lines:
        return {"error": (result.stderr.strip().splitlines() or ["no output"])[-1]}
    return json.loads(lines[-1])


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=40, help="frames timed per case and size")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/rendering.md"))
    parser.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        kind, case = args.child
        measured = (block_case if kind == "block" else mujoco_case)(case, args.frames)
        frame = measured.pop("frame")
        path = Path(os.environ.get("RENDERING_FRAME", "/dev/null"))
        if frame is not None and path.name != "null":
            np.save(path, frame)
        print(json.dumps(measured))
        return
    from PIL import Image

    frames_dir = args.out.with_suffix("")
    frames_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    jobs = [("block", case, None) for case in BLOCK_CASES] + [
        ("mujoco", case, backend) for backend in ("egl", "osmesa") for case in MUJOCO_CASES
    ]
    for kind, case, backend in jobs:
        label = case if backend is None else f"MuJoCo {backend.upper()}, {case}"
        slug = "".join(ch if ch.isalnum() else "-" for ch in label.lower()).strip("-")
        slug = "-".join(part for part in slug.split("-") if part)
        npy = frames_dir / f"{slug}.npy"
        os.environ["RENDERING_FRAME"] = str(npy)
        measured = _child(kind, case, args.frames, backend)
        if npy.exists():
            Image.fromarray(np.load(npy)).save(frames_dir / f"{slug}.png")
            npy.unlink()
        rows.append((kind, label, measured, f"{slug}.png"))
        print(label, measured, flush=True)
    _write(args.out, rows, args.frames)


def _write(out: Path, rows: list[tuple[str, str, dict[str, object], str]], frames: int) -> None:
    lines = [
        "# Rendering speed",
        "",
        f"Command: `python benchmarks/rendering.py --frames {frames}`  ",
        f"Machine: {os.cpu_count()} CPUs, {platform.machine()}, Python "
        f"{platform.python_version()}, no GPU (Mesa llvmpipe); {commit_and_date()}.",
        "",
        "Milliseconds per RGB frame, one mid-episode state of an expert demo (stack for the "
        "block tasks, coffee for the robosuite tasks), one process drawing at a time. The "
        "frames at 128 px are in [rendering/](rendering/).",
        "",
        "| task family | renderer | 84 x 84 | 128 x 128 | 256 x 256 | frame |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for kind, label, measured, png in rows:
        family = "block (pybullet)" if kind == "block" else "robosuite (MuJoCo)"
        if "error" in measured:
            lines.append(f"| {family} | {label} | failed: {measured['error']} | | | |")
            continue
        ms = {int(k): v for k, v in measured["ms"].items()}  # type: ignore[attr-defined]
        cells = " | ".join(f"{ms[s]:.1f}" for s in SIZES)
        lines.append(f"| {family} | {label} | {cells} | [png](rendering/{png}) |")
    out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
