"""How stiff each arm's OSC_POSE controller must be for a Panda demo to work on it.

    python benchmarks/arm_gains.py --nice            # -> benchmarks/results/arm-gains.md

The robosuite tasks run a plan of absolute tool-frame goals open loop. A plan warped from a
Panda source demo holds the tool still over an object while the gripper closes; on the other
arms, at the Panda's stiffness, the closing fingers push the wrist aside by 2 to 3 cm
(``drift``, the largest horizontal distance of the tool from its goal while the gripper
closes) and the grasp misses. For every arm and every ``kp`` of ``--stiffness``, the same
plan source (the heuristic annotation of the scripted Panda demo of seed 0, placed by the
geometric rules) runs in ``--scenes`` scenes of each task (seeds 1000..), and the table gives
successes and the mean drift. The arm table (``envs/robosuite_tasks/arms.py``,
``OSC_STIFFNESS``) takes each arm's best ``kp`` from here.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from functools import cache
from pathlib import Path

import numpy as np
from provenance import commit_and_date

from demoforge.annotate.base import SourceRef
from demoforge.annotate.heuristic import HeuristicAnnotator
from demoforge.core import Demo
from demoforge.core.annotation import Annotation
from demoforge.data.sources import record_expert_demo
from demoforge.envs import make_env
from demoforge.envs.robosuite_tasks.arms import ARMS
from demoforge.envs.rollout import execute_actions
from demoforge.retarget.geometric import GeometricRetargeter
from demoforge.retarget.plan import plan_scene


@cache
def plan_source(task: str) -> tuple[Demo, Annotation]:
    """The scripted Panda demo of seed 0 and its heuristic annotation."""
    env = make_env(task, render_on_reset=False)
    try:
        source = record_expert_demo(env, 0, images=False)
    finally:
        env.close()
    rng = np.random.default_rng(0)
    return source, HeuristicAnnotator().annotate(source, SourceRef("memory"), rng)


def measure(task: str, arm: str, kp: float, scenes: int) -> tuple[int, float]:
    """Successes in ``scenes`` scenes, and the mean grasp-phase drift [m]."""
    source, annotation = plan_source(task)
    env = make_env(task, arm=arm, stiffness=kp, render_on_reset=False)
    successes, drifts = 0, []
    try:
        for seed in range(1000, 1000 + scenes):
            first = env.reset(seed)
            plan = plan_scene(annotation, source, first, GeometricRetargeter(), env.spec.workspace)
            demo = execute_actions(env, env.scene, plan.actions, first=first)
            successes += bool(demo.success)
            closing = np.flatnonzero(np.diff(plan.actions[:, 7]) > 0)
            if len(closing):
                t = int(closing[0]) + 1
                span = slice(t, min(t + 12, len(demo)))
                gap = demo.eef_poses[span, :2] - plan.actions[span, :2]
                drifts.append(float(np.linalg.norm(gap, axis=1).max()))
    finally:
        env.close()
    return successes, float(np.mean(drifts)) if drifts else float("nan")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", nargs="+", default=["coffee", "mug-cleanup"])
    parser.add_argument("--arms", nargs="+", default=list(ARMS), choices=ARMS)
    parser.add_argument(
        "--stiffness", nargs="+", type=float, default=[300.0, 600.0, 1000.0, 2000.0]
    )
    parser.add_argument("--scenes", type=int, default=10)
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/arm-gains.md"))
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    start = time.perf_counter()
    rows = []
    for arm in args.arms:
        for kp in args.stiffness:
            cells = []
            for task in args.tasks:
                ok, drift = measure(task, arm, kp, args.scenes)
                cells.append(f"{ok}/{args.scenes} ({drift * 1000:.0f} mm)")
            rows.append(f"| {arm} | {kp:.0f} | " + " | ".join(cells) + " |")
            print(rows[-1], flush=True)
    lines = [
        "# OSC_POSE stiffness per arm, for plans warped from a Panda demo",
        "",
        f"Command: `python benchmarks/arm_gains.py --scenes {args.scenes}`  ",
        f"Machine: {os.cpu_count()} CPUs, {platform.machine()}, Python "
        f"{platform.python_version()}; {commit_and_date()}; {time.perf_counter() - start:.0f} s.",
        "",
        "Successes of the same plan source in the scenes of seeds 1000.., and (in brackets) the "
        "mean drift: the tool's largest horizontal distance from its goal during the 12 steps "
        "after the gripper starts to close.",
        "",
        "| arm | kp | " + " | ".join(args.tasks) + " |",
        "| --- | ---: | " + " | ".join("---:" for _ in args.tasks) + " |",
        *rows,
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
