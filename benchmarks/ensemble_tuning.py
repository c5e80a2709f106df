"""Choose the ensemble's τ and window (paper §III-E) on scenes the IL study never reports.

    python benchmarks/ensemble_tuning.py        # -> benchmarks/results/ensemble-tuning.md

The ensemble agent hands control from the feed-forward plan to the IL policy when their
actions' similarity stays below ``τ`` for ``window`` steps. The paper gives no values. This
grid evaluates the ensemble of the IL ablation's default policies (stack, 100 demos,
training seeds 0 and 1; ``benchmarks/il_ablation.py`` trains them when missing) with the
stack run's best annotation, on ``stack`` and ``stack-walking``, for ``--episodes`` episodes
per policy on evaluation seeds 200 + training seed: apart from the study's (0-2) and the
ablation's (100-102). The pair with the best mean over both tasks becomes
:class:`~demoforge.policy.ensemble.EnsembleConfig`'s default.

Each grid point writes one JSON record to ``--results`` and is skipped when it is there.
"""

from __future__ import annotations

import argparse
import itertools
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from il_ablation import EPISODES, SIZE, TASK, VARIANTS, _train_config
from il_benchmark import Study, _cached, _claim, _log, _save, add_run_arguments, study_run

from demoforge.policy.ensemble import EnsembleConfig
from demoforge.policy.evaluate import AgentKind, EvaluateConfig, evaluate
from demoforge.policy.training import train_policy

TAUS = (-0.3, 0.0, 0.3)
WINDOWS = (5, 10, 20)
TASKS = ("stack", "stack-walking")
TRAIN_SEEDS = (0, 1)
POLICIES = "epochs-300"  # the ablation variant whose policies the ensemble runs
EVAL_SEED_OFFSET = 200


def ensure_point(
    tau: float, window: int, task: str, seed: int, policy: Path, run: Path, results: Path,
    episodes: int,
) -> dict[str, Any]:  # fmt: skip
    """Evaluate the ensemble at one (τ, window) on one task with one policy (or read it)."""
    path = results / f"{task}-tau{tau:g}-window{window}-seed{seed}.json"
    if (record := _cached(path)) is not None:
        return record
    _log(f"evaluating tau {tau:g}, window {window} on {task}, policy seed {seed}")
    start = time.perf_counter()
    report = evaluate(
        EvaluateConfig(
            task=task, agent=AgentKind.ENSEMBLE, episodes=episodes,
            seeds=(EVAL_SEED_OFFSET + seed,), policy=policy, annotations=run,
            ensemble=EnsembleConfig(tau=tau, window=window),
        )
    )  # fmt: skip
    switches = [len(e.log.get("switches", [])) for e in report.episodes]
    return _save(
        path,
        {
            "success_rate": report.success_rates[0],
            "mean_switches": float(np.mean(switches)),
            "seconds": time.perf_counter() - start,
        },
    )


def markdown(rows: dict[tuple[float, int], dict[str, list[float]]], command: str, n: int) -> str:
    """The grid: success per task and the mean over both, best first."""
    default = EnsembleConfig()
    lines = [
        "# The ensemble's τ and window",
        "",
        f"Command: `{command}`  ",
        f"The ensemble of the IL ablation's {POLICIES} policies (stack, {SIZE} demos, training "
        f"seeds {', '.join(map(str, TRAIN_SEEDS))}) with the stack run's best annotation; "
        f"{n} episodes per policy and task on evaluation seeds {EVAL_SEED_OFFSET} + training "
        "seed, apart from the IL study's reported seeds. Success [%] over the policies' "
        f"episodes. The default: τ = {default.tau:g}, window {default.window}.",
        "",
        "| τ | window | stack | stack-walking | mean |",
        "|---:|---:|---:|---:|---:|",
    ]
    order = sorted(rows, key=lambda k: -np.mean([np.mean(v) for v in rows[k].values()]))
    for tau, window in order:
        rates = rows[(tau, window)]
        cells = [100 * np.mean(rates[t]) for t in TASKS]
        lines.append(
            f"| {tau:g} | {window} | {cells[0]:.1f} | {cells[1]:.1f} | {np.mean(cells):.1f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=20, help="episodes per policy and task")
    parser.add_argument("--results", type=Path, default=Path("benchmarks/results/ensemble-tuning"))
    add_run_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/ensemble-tuning.md"))
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    study = Study((TASK,), (SIZE,), (0,), EPISODES, None, None, args.study, args.work, False)
    run = study_run(TASK, args.study, args.work)
    rows: dict[tuple[float, int], dict[str, list[float]]] = {}
    skipped: list[str] = []
    for seed in TRAIN_SEEDS:
        policy = args.work / "ablation" / f"{POLICIES}-seed{seed}"
        if not (policy / "policy.pt").exists():  # seeded: the ablation's policy again
            _log(f"training the {POLICIES} policy, seed {seed}")
            train_policy(_train_config(VARIANTS[POLICIES], run / "demos.hdf5", policy, seed))
        for (tau, window), task in itertools.product(itertools.product(TAUS, WINDOWS), TASKS):
            name = f"ensemble-{task}-tau{tau:g}-window{window}-seed{seed}"
            with _claim(name, study, skipped) as held:
                if not held:
                    continue
                record = ensure_point(
                    tau, window, task, seed, policy, run, args.results, args.episodes
                )
            rows.setdefault((tau, window), {t: [] for t in TASKS})[task].append(
                record["success_rate"]
            )
    if skipped:
        raise SystemExit(f"{len(skipped)} points are being made by other processes: rerun later")
    command = shlex.join(["python", "benchmarks/ensemble_tuning.py", *sys.argv[1:]])
    text = markdown(rows, command, args.episodes)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
