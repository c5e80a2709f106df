"""How well the IL policy does when it takes over from the plan at a given plan index.

    python benchmarks/forced_handover.py --nice   # -> benchmarks/results/forced-handover.md

The ensemble (paper §III-E) hands control from the feed-forward plan to the IL policy when
the two disagree. What a handover can be worth depends on where it happens: from the state
the plan has left the scene in, can the policy still finish the task? Each agent here runs
the plan up to plan index ``k`` and the policy from there, unconditionally, never back: the
IL study's stack policy (``benchmarks/il_benchmark.py``: the default recipe at 200 demos,
training seed 0) and the stack run's best annotation, the IL study's own evaluation scenes
(seed 0, 50 episodes), on ``stack-walking`` (blocks walk until touched: the plan's key poses
go stale) and on ``stack`` (nothing walks). ``k = 0`` is IL alone but for the plan's
reset; a ``k`` past the plan's end is the plan alone but for a policy that takes over once it
has run out.

Per episode the record keeps whether the plan alone and IL alone succeeded on the same
scene (the IL study's records), so the table can say where a late handover loses.

Plan (measured: an episode takes about 0.6 s of one core): 8 + 4 indices x 50 episodes,
about 6 core-minutes. Each record is kept in ``--results`` as it is made and skipped when it
is there.
"""

from __future__ import annotations

import argparse
import os
import shlex
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from study_cells import add_run_arguments, cached_record, log, save_record, study_arguments

from demoforge.core import Observation
from demoforge.envs import make_env
from demoforge.policy.agent import Agent
from demoforge.policy.ensemble import EnsembleAgent
from demoforge.policy.evaluate import (
    AgentKind,
    EvaluateConfig,
    build_agent,
    evaluation_scene_seeds,
    run_episode,
)
from demoforge.policy.feedforward import FeedForwardAgent

SIZE, TRAIN_SEED, EVAL_SEED, EPISODES = 200, 0, 0, 50
INDICES = {"stack-walking": (0, 40, 80, 95, 105, 112, 119, 140), "stack": (0, 40, 95, 112)}
"""Plan indices to hand over at: the stack plan grasps at 28 and 119 and ends at 182."""


class HandoverAt(Agent):
    """The plan up to plan index ``k``, the policy from there to the episode's end."""

    name = "handover-at"

    def __init__(self, il: Agent, ff: FeedForwardAgent, k: int) -> None:
        self.il, self.ff, self.k = il, ff, k
        self.step = 0

    def reset(self, first: Observation) -> None:
        self.il.reset(first)
        self.ff.reset(first)
        self.step = 0

    def act(self, obs: Observation) -> NDArray[np.float64]:
        a_il = self.il.act(obs)  # every step, so its temporal ensemble stays fed
        self.step += 1
        if self.step <= self.k:
            return self.ff.act(obs)
        if self.step == self.k + 1:
            self.il.take_control()  # its blend of predictions made while the plan ran goes
            chunk = self.il.fresh_chunk()
            return a_il if chunk is None else chunk[0].copy()
        return a_il


def outcomes(study: Path, name: str) -> dict[int, bool]:
    """Scene seed -> success, from an IL study evaluation record."""
    record = cached_record(study / "evals" / f"{name}.json")
    if record is None:
        raise SystemExit(f"{study}/evals/{name}.json is missing: run il_benchmark.py first")
    return {e["scene_seed"]: e["success"] for e in record["episodes"]}


def make_record(task: str, k: int, study: Path, work: Path) -> dict[str, Any]:
    config = EvaluateConfig(
        task=task, agent=AgentKind.ENSEMBLE, episodes=EPISODES, seeds=(EVAL_SEED,),
        policy=work / "stack" / f"policy-{SIZE}-seed{TRAIN_SEED}",
        annotations=work / "stack" / "run",
    )  # fmt: skip
    built = build_agent(config)
    ensemble = built.agent  # its policy and plan, with the scene seeds their data used
    assert isinstance(ensemble, EnsembleAgent)
    agent = HandoverAt(ensemble.il, ensemble.ff, k)
    env = make_env(task, render_every_step=False, render_on_reset=False)
    ff = outcomes(study, f"{task}-ff")
    il = outcomes(study, f"{task}-il-{SIZE}-seed{TRAIN_SEED}")
    start = time.perf_counter()
    episodes = []
    try:
        for scene in evaluation_scene_seeds(EVAL_SEED, EPISODES, built.used_seeds):
            success, steps, _ = run_episode(env, agent, scene, env.spec.step_budget)
            episodes.append({"scene_seed": scene, "success": success, "steps": steps,
                             "ff_success": ff[scene], "il_success": il[scene]})  # fmt: skip
    finally:
        env.close()
    return {"task": task, "k": k, "seconds": time.perf_counter() - start, "episodes": episodes}


def markdown(records: list[dict[str, Any]], command: str) -> str:
    lines = [
        "# The policy taking over from the plan at plan index k",
        "",
        f"Command: `{command}`  ",
        f"The plan (the stack run's best annotation) up to plan index k, then the IL study's "
        f"stack policy ({SIZE} demos, training seed {TRAIN_SEED}, the default recipe) to the "
        f"episode's end, never back; {EPISODES} episodes on the IL study's evaluation scenes "
        f"(seed {EVAL_SEED}). The stack plan grasps at indices 28 and 119 and ends at 182. "
        "Success [%], then the successes on the scenes where the plan alone and IL alone "
        "both succeed, where only IL alone does, and where only the plan does (IL study "
        "records of the same scenes).",
        "",
        "| task | k | success | plan and IL succeed | IL alone succeeds | plan alone succeeds |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in records:
        eps = r["episodes"]

        def part(ff: bool, il: bool, eps: list[dict[str, Any]] = eps) -> str:
            group = [e for e in eps if (e["ff_success"], e["il_success"]) == (ff, il)]
            return f"{sum(e['success'] for e in group)} of {len(group)}"

        rate = 100 * np.mean([e["success"] for e in eps])
        lines.append(f"| {r['task']} | {r['k']} | {rate:.0f} | {part(True, True)} | "
                     f"{part(False, True)} | {part(True, False)} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_run_arguments(parser)
    parser.add_argument("--results", type=Path, default=Path("benchmarks/results/forced-handover"))
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/forced-handover.md"))
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    records = []
    for task, ks in INDICES.items():
        for k in ks:
            path = args.results / f"{task}-k{k}.json"
            record = cached_record(path)
            if record is None:
                log(f"evaluating {task}, handover at plan index {k}")
                record = save_record(path, make_record(task, k, args.study, args.work))
            records.append(record)
    command = shlex.join(["python", "benchmarks/forced_handover.py", *study_arguments()])
    text = markdown(records, command)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
