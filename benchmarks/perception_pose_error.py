"""Perception pose error on rendered scenes with ground truth: the cubes and the mug.

    MUJOCO_GL=egl python benchmarks/perception_pose_error.py --seeds 3 \
        --out benchmarks/results/perception.md

Cubes: scripted-expert `stack` episodes (pybullet, blocks start with a random yaw), rendered
every 10 steps by 3 depth cameras (320x240). Mug: a MuJoCo mug (cylinder + handle) that
slides, turns 120 deg, lifts and tips 30 deg, 20 frames, same cameras. The simulator's
segmentation masks STAND IN for the detector and segmenter here (so this measures clouds,
registration and tracking, not detection). Each row runs with noiseless depth and with
Gaussian depth noise. A cube's error is taken modulo its 24 rotational symmetries.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from demoforge.perception.evaluate import CUBE_SYMMETRY, NO_SYMMETRY, episode_errors, flips
from demoforge.perception.masks import RecordedMasks
from demoforge.perception.pipeline import perceive_episode
from demoforge.perception.registration.register import Backend, RegistrationConfig
from demoforge.perception.sim.blocks import RenderedEpisode, render_block_episode
from demoforge.perception.sim.mug import render_mug_episode
from demoforge.perception.track import TrackerConfig

FLIP_THRESHOLD = np.radians(30.0)


def measure(
    rendered: RenderedEpisode, symmetry: Rotation, backend: Backend, seed: int
) -> dict[str, list[float]]:
    config = TrackerConfig(registration=RegistrationConfig(backend=backend))
    objects = list(rendered.truth)
    start = time.perf_counter()
    result = perceive_episode(
        rendered.episode, objects, RecordedMasks(), config, np.random.default_rng(seed)
    )
    seconds = time.perf_counter() - start
    out: dict[str, list[float]] = {"pos": [], "rot": [], "flips": [], "failed": [], "frames": []}
    for name in objects:
        errors = episode_errors(result.results[name], rendered.truth[name], symmetry)
        out["pos"] += [1000.0 * e.position for e in errors]
        out["rot"] += [float(np.degrees(e.rotation)) for e in errors]
        out["flips"].append(flips(result.results[name], rendered.truth[name], FLIP_THRESHOLD))
        out["failed"].append(sum(1 for f in result.failures() if f.object == name))
        out["frames"].append(len(rendered.episode.frames))
    out["seconds_per_frame"] = [seconds / len(rendered.episode.frames)]
    return out


def row(label: str, noise_mm: float, backend: Backend, parts: list[dict[str, list[float]]]) -> str:
    pos = np.concatenate([p["pos"] for p in parts])
    rot = np.concatenate([p["rot"] for p in parts])
    flips_ = int(sum(sum(p["flips"]) for p in parts))
    failed = int(sum(sum(p["failed"]) for p in parts))
    frames = int(sum(sum(p["frames"]) for p in parts))
    spf = float(np.mean([p["seconds_per_frame"][0] for p in parts]))
    return (
        f"| {label} | {noise_mm:g} | {backend.value} | {len(pos)} | {np.median(pos):.2f} | "
        f"{np.percentile(pos, 90):.2f} | {pos.max():.2f} | {np.median(rot):.2f} | "
        f"{np.percentile(rot, 90):.2f} | {rot.max():.2f} | {flips_} | {failed}/{frames} | "
        f"{spf:.2f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--noise-mm", type=float, default=1.0)
    parser.add_argument("--backends", nargs="+", default=["open3d"], choices=["open3d", "numpy"])
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/perception.md"))
    args = parser.parse_args()
    rows = []
    for backend in map(Backend, args.backends):
        for noise in (0.0, args.noise_mm):
            cubes = [
                measure(
                    render_block_episode(seed=s, depth_noise=noise / 1000),
                    CUBE_SYMMETRY,
                    backend,
                    s,
                )
                for s in range(args.seeds)
            ]
            rows.append(row("cubes (pybullet `stack`)", noise, backend, cubes))
            mug = [
                measure(
                    render_mug_episode(depth_noise=noise / 1000, seed=0), NO_SYMMETRY, backend, 0
                )
            ]
            rows.append(row("mug (MuJoCo)", noise, backend, mug))
            print(rows[-2], rows[-1], sep="\n", flush=True)
    backends = " ".join(args.backends)
    lines = [
        "# Perception pose error on rendered scenes",
        "",
        f"Command: `MUJOCO_GL=egl python benchmarks/perception_pose_error.py --seeds {args.seeds} "
        f"--noise-mm {args.noise_mm:g} --backends {backends}`  ",
        f"Machine: {platform.machine()}, Python {platform.python_version()}.",
        "",
        "Cubes: `stack` scripted-expert episodes, seeds 0.."
        f"{args.seeds - 1}, both blocks (yawed up to 40 deg at the start, turned square by the "
        "gripper), a frame every 10 steps; the gripper occludes them while it holds them. "
        "Mug: 20 frames of a kinematic path (slide, turn 120 deg, lift and tip 30 deg). "
        "Three 320x240 depth cameras, 0.65 m from the workspace centre. **The simulator's "
        "segmentation masks stand in for the detector and segmenter**: this measures masked "
        "depth to clouds, registration (RANSAC on FPFH, then ICP) and tracking.",
        "",
        "Error of `T_ref→obs` against the true motion since the reference frame: rotation "
        "angle, and the distance between where the two carry the reference cloud's centre "
        "(the reported position). **Cube errors are modulo the cube's 24 rotational "
        "symmetries**; the mug has none. Reference frames are left out (their error is 0 by "
        "definition). Flips: frames whose rotation jumps > 30 deg beyond the true change. "
        "Failed: frames without a pose (too few points, no registration that fits, or only "
        "fits that turn or tip the object implausibly since its last pose).",
        "",
        "| objects | depth noise σ [mm] | backend | posed frames | pos median [mm] | pos p90 | "
        "pos max | rot median [deg] | rot p90 | rot max | flips | failed | s / frame |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        *rows,
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
