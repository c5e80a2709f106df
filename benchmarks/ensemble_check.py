"""The ensemble's Must show of issue 31 on the cells that matter most, before il.md is remade.

    python benchmarks/ensemble_check.py --nice    # -> benchmarks/results/ensemble-check.md

The IL study's (``benchmarks/il_benchmark.py``) stack policies of 200 demos, training seeds
0-2, each evaluated as the ensemble (the default :class:`EnsembleConfig`) on its own 50
scenes (evaluation seed = training seed), exactly as the study evaluates it, in two cells:
``stack-walking`` and ``stack`` with one block moved 5 cm (``evaluate --disturb 0.05``).
IL alone and the plan alone (FF) are the study's own records of the same scenes
(``--study``, read, not made). The issue asks: on stack-walking, switches at least 0.5 per
episode where the plan alone fails and at most 0.2 where it succeeds, and the ensemble at
or above IL alone and FF; on disturbed stack, the ensemble at least 20 points above FF and
at or above IL alone.

The ensemble records are made as the study makes its own (same name, same settings, the
plan alone's outcome on each scene beside every episode), in ``--results``: once il.md is
remade with this rule, they are the study's records of these cells.

Plan (measured: an ensemble episode 0.5 s of one core, the plan alone 0.3 s): 2 cells x 3
seeds x 50 episodes, each also run by the plan alone for its outcome, about 4 core-minutes.
"""

from __future__ import annotations

import argparse
import os
import shlex
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from il_benchmark import DISTURBANCE
from study_cells import (
    Study,
    add_run_arguments,
    cached_record,
    ensemble_rule_text,
    ensure_eval,
    ensure_policy,
    eval_path,
    pct,
    study_arguments,
    study_run,
)

from demoforge.policy.evaluate import AgentKind, EvaluateConfig

SIZE = 200
SEEDS = (0, 1, 2)
EPISODES = 50
CELLS = {"stack-walking": ("stack-walking", None), "stack, disturbed": ("stack", DISTURBANCE)}


def _name(cell: str, agent: str, seed: int | None) -> str:
    task, disturb = CELLS[cell]
    parts = [task] + (["disturbed"] if disturb else []) + [agent]
    return "-".join(parts + ([] if seed is None else [f"{SIZE}", f"seed{seed}"]))


def study_record(study_results: Path, name: str) -> dict[str, Any]:
    """One of the IL study's records, which this check reads and never makes."""
    record = cached_record(study_results / "evals" / f"{name}.json")
    if record is None:
        raise SystemExit(f"the IL study has no record {name}: run benchmarks/il_benchmark.py")
    return record


def ensemble_records(cell: str, study: Study, il_study: Path) -> list[dict[str, Any]]:
    """The ensemble on each training seed's scenes (made when missing, as the study would)."""
    task, disturb = CELLS[cell]
    policies = replace(study, results=il_study)  # the study's own policy records
    records = []
    for seed in SEEDS:
        name = _name(cell, "ensemble", seed)
        policy = cached_record(il_study / "policies" / f"stack-{SIZE}-seed{seed}.json")
        if policy is None:
            raise SystemExit(f"the IL study has no stack policy of {SIZE} demos, seed {seed}")
        config = EvaluateConfig(
            task=task, agent=AgentKind.ENSEMBLE, episodes=EPISODES, seeds=(seed,),
            policy=study.work / policy["policy"], annotations=study.work / "stack" / "run",
            disturb=disturb,
        )  # fmt: skip
        if cached_record(eval_path(name, study)) is None:  # the run and policy must be there
            run = study_run("stack", il_study, study.work)
            ensure_policy("stack", run, SIZE, seed, policies, checkpoint=True)
        records.append(ensure_eval(name, config, study))
    return records


def markdown(cells: dict[str, dict[str, Any]], command: str) -> str:
    lines = [
        "# The ensemble's Must show (issue 31), first check: 200 demos",
        "",
        f"Command: `{command}`  ",
        f"The IL study's stack policies of {SIZE} demos (training seeds "
        f"{', '.join(map(str, SEEDS))}), {EPISODES} episodes each on the study's own scenes "
        "of that seed; success [%] as mean ± std over the seeds. IL alone and FF: the "
        "study's records (benchmarks/results/il-study/evals). Ensemble: the default rule, "
        f"{ensemble_rule_text()}. Switches per episode (to IL and back) on the scenes where the "
        "plan alone fails and where it succeeds (its outcome on the same scene), episodes in "
        "brackets.",
        "",
        "| cell | FF | IL | ensemble | switches, plan fails | switches, plan succeeds | "
        "IL / plan steps | rescued | lost |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for cell, c in cells.items():
        episodes = [e for r in c["ensemble"] for e in r["episodes"]]
        split: dict[bool, list[int]] = {False: [], True: []}
        for e in episodes:
            split[e["ff_success"]].append(len(e.get("switches", [])))
        shown = [f"{np.mean(v):.2f} ({len(v)})" if v else "-" for v in (split[False], split[True])]
        rescued = sum(e["success"] and not e["ff_success"] for e in episodes)
        lost = sum(not e["success"] and e["ff_success"] for e in episodes)
        il_steps = np.mean([e.get("il_steps", 0) for e in episodes])
        ff_steps = np.mean([e.get("ff_steps", 0) for e in episodes])
        rates = [rate for r in c["ensemble"] for rate in r["success_rates"]]
        il_rates = [rate for r in c["il"] for rate in r["success_rates"]]
        lines.append(
            f"| {cell} | {pct(c['ff']['success_rates'])} | {pct(il_rates)} | {pct(rates)} | "
            f"{' | '.join(shown)} | {il_steps:.0f} / {ff_steps:.0f} | "
            f"{rescued} of {len(split[False])} | {lost} of {len(split[True])} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--results", type=Path, default=Path("benchmarks/results/ensemble-check"))
    add_run_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/ensemble-check.md"))
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    study = Study(("stack",), (SIZE,), SEEDS, EPISODES, None, None, args.results, args.work,
                  False)  # fmt: skip
    cells = {}
    for cell in CELLS:
        cells[cell] = {
            "ff": study_record(args.study, _name(cell, "ff", None)),
            "il": [study_record(args.study, _name(cell, "il", s)) for s in SEEDS],
            "ensemble": ensemble_records(cell, study, args.study),
        }
    command = shlex.join(["python", "benchmarks/ensemble_check.py", *study_arguments()])
    text = markdown(cells, command)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
