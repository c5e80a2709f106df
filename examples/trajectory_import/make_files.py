"""Make this folder's traj.csv and scene.json: a trajectory "recorded elsewhere", for real.

They are the end-effector goals and the scene of the scripted pick-place demo of seed 0,
written in the import format (README, "Importing your own trajectory"): one row per control
step (25 Hz), position [m] and quaternion ``xyzw`` in the world frame, the gripper command
in [-1, 1]. Rerun it to remake them::

    python examples/trajectory_import/make_files.py
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

from demoforge.core import Demo
from demoforge.data.sources import record_expert_demos

TASK, SEED = "pick-place", 0
CONTROL_PERIOD = 0.04  # [s] the tasks step at 25 Hz
DECIMALS = 6  # [m] a micrometre, far below what the controller resolves


def write_trajectory(demo: Demo, path: Path) -> None:
    """``demo``'s actions as ``t,x,y,z,qx,qy,qz,qw,gripper`` rows."""
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["t", "x", "y", "z", "qx", "qy", "qz", "qw", "gripper"])
        for step, action in enumerate(demo.actions):
            values = [step * CONTROL_PERIOD, *action]
            writer.writerow([f"{round(float(v), DECIMALS):g}" for v in values])


def write_scene(demo: Demo, path: Path) -> None:
    """``demo``'s initial object poses, one object a line.

    ``{"objects": {NAME: [x, y, z, qx, qy, qz, qw]}}``.
    """
    rows = []
    for name, pose in demo.scene.object_poses.items():
        values = [round(float(v), DECIMALS) for v in pose.as_pos_quat()]
        rows.append(f"    {json.dumps(name)}: {json.dumps(values)}")
    path.write_text('{\n  "objects": {\n' + ",\n".join(rows) + "\n  }\n}\n")


def main() -> None:
    """Record the demo and write both files into ``--out`` (default: this folder)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent)
    out = parser.parse_args().out
    (demo,) = record_expert_demos(TASK, 1, SEED)
    write_trajectory(demo, out / "traj.csv")
    write_scene(demo, out / "scene.json")
    print(f"wrote {out / 'traj.csv'} ({len(demo)} steps) and {out / 'scene.json'}")


if __name__ == "__main__":
    main()
