"""When can the ensemble tell that a walking block will make the plan fail?

    python benchmarks/walk_predictability.py --nice   # -> benchmarks/results/walk-predictability.md

On ``stack-walking`` a block on the ground takes a random 0.4 mm step every physics step
until the robot touches it, so the plan's key poses, placed where the first observation put
the blocks, go stale. The ensemble (paper §III-E) must hand over to the policy where the plan
would fail, and only there. This study asks what the world shows about that, step by step:
the feed-forward plan alone (the IL study's stack run, its best annotation) runs each scene,
and at every step the record keeps what the ensemble's moved test reads, the largest
horizontal displacement so far of a block the hand has not come within ``near_distance`` of
(:class:`~demoforge.policy.ensemble.EnsembleConfig`'s). The table gives, at each step, the
AUC of that displacement as a predictor of the plan failing (0.5: it tells nothing; 1: it
separates the scenes), and the step at which the default moved test (``moved_distance``)
fires. A random walk's past says little of its future, so the displacement predicts a failure
well only late, near the plan's placement, where forced handovers measured the policy weaker
than from its own start (benchmarks/results/forced-handover.md).

Scenes: 100 each on evaluation seeds 301 and 302 (the tuning's probe seeds, apart from every
evaluation's). Plan (measured: a plan-alone episode takes about 0.5 s of one core): 200
episodes, about 2 core-minutes. The record, one file, is kept in ``--results`` and reused.
"""

from __future__ import annotations

import argparse
import os
import shlex
from pathlib import Path
from typing import Any

import numpy as np
from provenance import commit_and_date, write_table
from scipy.stats import mannwhitneyu
from study_cells import STUDY_SCRATCH, cached_record, log, save_record, study_run

from demoforge.envs import TaskEnv, make_env
from demoforge.policy.agent import Agent
from demoforge.policy.ensemble import EnsembleConfig
from demoforge.policy.evaluate import (
    AgentKind,
    EvaluateConfig,
    build_agent,
    evaluation_scene_seeds,
)

TASK, SEEDS, EPISODES = "stack-walking", (301, 302), 100
STEPS = tuple(range(10, 130, 10))
"""Steps the table reads (the stack plan grasps at 28 and 119 and ends at 182)."""


def moved_readings(
    env: TaskEnv, agent: Agent, scene_seed: int, near: float
) -> tuple[bool, list[float]]:
    """The plan alone in one scene: its success, and the moved test's reading at each step [mm]."""
    obs = env.reset(scene_seed)
    agent.reset(obs)
    placed = {k: p.position[:2].copy() for k, p in obs.object_poses.items()}
    reached: set[str] = set()  # blocks the hand has come near: the robot's to move
    readings, largest = [], 0.0
    for _ in range(env.spec.step_budget):
        hand = obs.eef_pose.position
        for name, pose in obs.object_poses.items():
            if name in reached or np.linalg.norm(pose.position - hand) <= near:
                reached.add(name)
                continue
            largest = max(largest, float(np.linalg.norm(pose.position[:2] - placed[name])))
        readings.append(round(largest * 1000, 2))
        obs = env.step(agent.act(obs))
        if env.is_success():
            return True, readings
    return False, readings


def walk_record(run: Path) -> dict[str, Any]:
    """Per scene: whether the plan alone succeeds, and the moved test's reading at each step."""
    near = EnsembleConfig().near_distance
    scenes = []
    for seed in SEEDS:
        config = EvaluateConfig(
            task=TASK, agent=AgentKind.FF, episodes=EPISODES, seeds=(seed,), annotations=run
        )
        built = build_agent(config)
        env = make_env(TASK, render_on_reset=False)
        try:
            for scene_seed in evaluation_scene_seeds(seed, EPISODES, built.used_seeds):
                success, readings = moved_readings(env, built.agent, scene_seed, near)
                scenes.append({"seed": seed, "scene_seed": scene_seed, "success": success,
                               "moved_mm": readings})  # fmt: skip
        finally:
            env.close()
    return {"task": TASK, "near_distance": near, "scenes": scenes}


def reading_at(scene: dict[str, Any], step: int) -> float:
    """The moved test's reading at ``step`` (its last, for an episode that ended before)."""
    moved = scene["moved_mm"]
    return float(moved[min(step, len(moved) - 1)])


def markdown(record: dict[str, Any], command: str) -> list[str]:
    scenes = record["scenes"]
    fails = [s for s in scenes if not s["success"]]
    succeeds = [s for s in scenes if s["success"]]
    limit_mm = 1000 * (EnsembleConfig().moved_distance or 0.0)
    firsts = (next((i for i, m in enumerate(s["moved_mm"]) if m > limit_mm), None) for s in scenes)
    fired_steps = [step for step in firsts if step is not None]
    lines = [
        "# When a walking block shows that the plan will fail",
        "",
        f"Command: `{command}`  ",
        f"Machine: {os.cpu_count()} CPUs; {commit_and_date()}. {len(scenes)} {TASK} scenes "
        f"(evaluation seeds {', '.join(map(str, SEEDS))}), the IL study's stack run's best "
        f"annotation alone (FF): it succeeds in {len(succeeds)}, fails in {len(fails)}. The "
        "moved test's reading: the largest horizontal displacement so far of a block the hand "
        f"has not come within {100 * record['near_distance']:.0f} cm of. AUC: of that reading "
        "as a predictor of the plan failing (0.5 tells nothing, 1 separates the scenes).",
        "",
        f"The default moved test ({limit_mm:.0f} mm) fires in {len(fired_steps)} of "
        f"{len(scenes)} scenes, at a median step of {np.median(fired_steps):.0f}"
        if fired_steps
        else f"The default moved test ({limit_mm:.0f} mm) fires in no scene",
        "",
        "| step | AUC | median reading where the plan succeeds [mm] | where it fails [mm] |",
        "| ---: | ---: | ---: | ---: |",
    ]
    for step in STEPS:
        bad = [reading_at(s, step) for s in fails]
        good = [reading_at(s, step) for s in succeeds]
        auc = mannwhitneyu(bad, good).statistic / (len(bad) * len(good))
        lines.append(f"| {step} | {auc:.2f} | {np.median(good):.1f} | {np.median(bad):.1f} |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--study", type=Path, default=Path("benchmarks/results/il-study"),
                        help="the IL study's records (its stack run plans the scenes)")  # fmt: skip
    parser.add_argument("--work", type=Path, default=STUDY_SCRATCH,
                        help="the IL study's scratch folder (its runs)")  # fmt: skip
    parser.add_argument("--results", type=Path,
                        default=Path("benchmarks/results/walk-predictability"))  # fmt: skip
    parser.add_argument("--out", type=Path,
                        default=Path("benchmarks/results/walk-predictability.md"))  # fmt: skip
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    path = args.results / "scenes.json"
    record = cached_record(path)
    if record is None:
        log(f"running the plan alone on {len(SEEDS) * EPISODES} {TASK} scenes")
        record = save_record(path, walk_record(study_run("stack", args.study, args.work)))
    command = shlex.join(["python", "benchmarks/walk_predictability.py"])
    write_table(args.out, markdown(record, command))


if __name__ == "__main__":
    main()
