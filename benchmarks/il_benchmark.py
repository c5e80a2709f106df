"""Imitation learning on generated data: IL alone vs the ensemble vs the feed-forward agent.

    python benchmarks/il_benchmark.py                       # the study -> benchmarks/results/il.md
    python benchmarks/il_benchmark.py --quick               # a smoke run, to the temp folder

The study of the paper's Tables II-III on our block tasks: for ``stack`` and ``pick-place``,
one scripted source demo (seed 0) is turned into 400 demos by ``demoforge generate``
(heuristic annotator + bandit); policies are trained on the first 25/50/100/200/400 of them
with 3 training seeds each (default settings of ``demoforge train``); every policy is
evaluated for 50 episodes as the IL agent and as the ensemble (FF plan from the run's best
annotation, corrected by the policy). Each training seed is one trial, evaluated on its own
50 scenes (evaluation seed = training seed), and a cell is mean ± std over the trials, as in
the paper. The feed-forward agent alone is evaluated on the same trials' scenes. The
stack-trained policies and the stack run's annotation are also evaluated on
``stack-walking``. The paper's numbers stand beside ours.

Every step writes its result into ``--results`` and is skipped when that result is there,
so an interrupted study continues where it stopped, on this machine or after a fresh clone:
rerun the same command. ``--results`` keeps what is small (committed): the source demo, the
generation runs' records (run.json, stats.json, journal, annotations), one JSON record per
trained policy and per evaluation. The generated datasets and the checkpoints live in
``--work`` (scratch): generation is seeded, so a missing run is made again by the same
command, and each policy is evaluated right after it is trained. `--nice` runs at the lowest
CPU priority beside other work. Start it once per free core to share it: each policy's cell
is locked while a process makes it (a lock the kernel drops when that process exits) and the
others skip to the next one. The table goes to ``--out``; ``--quick`` writes elsewhere by
default and labels its table as a smoke run: it is not the study.

    python benchmarks/il_benchmark.py --ensemble-only --nice   # the ensemble's records alone
    python benchmarks/il_benchmark.py --table-only             # il.md from the kept records

``--ensemble-only`` makes the ensemble's evaluations alone (after a change of its rule, its
old records moved away), ``--il-only`` IL's; neither writes the table. ``--table-only``
makes nothing, not even a claim: it writes the table from the records in ``--results``,
checked against the settings the study asks for, and names each cell whose trials' records
are not all there *not made yet*.

    python benchmarks/il_benchmark.py --steps 24000 --tasks stack --sizes 200 --seeds 0,1

is an ablation on the same runs: policies trained for ``--steps`` optimiser steps instead of
``demoforge train``'s default, their records named with the step count, and beside each cell
the default policies of the same seeds (table: ``benchmarks/results/il-steps24000.md``).

A lost run. Each run's digest record (``--results/TASK/run/digest.json``) names the commit
whose code made it (``made_by``). Later code may make other demos from the same seeds: the
stack and pick-place runs were made by commit ea06ab6, and since then demos are read back from
their actions and observations (0547e96) and the bandit stops its virtual runs early
(c2076fe), so today's code makes other runs, and the study stops at the digest check. Make
the run again with its own commit's code, into the study's scratch folder, then rerun the
study (here, in this checkout): the study finds the run, checks its digest and goes on:

    git worktree add ../demoforge-ea06ab6 ea06ab6
    cd ../demoforge-ea06ab6 && PYTHONPATH=src python -m demoforge generate --task stack \
        --source "$OLDPWD/benchmarks/results/il-study/stack/source.hdf5" --num-demos 400 \
        --out ~/.cache/demoforge-studies/il-benchmark/stack/run

(on 2026-12-25 both runs, made again by that commit's ``generate`` at its defaults, matched
their recorded digests).

The study before the chunked-MLP recipe (ACT, 8000 steps, 25-200 demos) is kept, records and
table, in ``benchmarks/results/il-study-2026-12-17/``.

    python benchmarks/il_benchmark.py --policy vision --nice   # the vision policy's cells

makes the same cells with the vision policy (``demoforge train --policy vision``: the overview
camera's images and the robot's own state, no object poses), trained on the same runs drawn
with its camera at its size (``WORK/TASK/run-overview-84/``, ``demoforge render``), and writes
il.md with its columns beside the state policy's. Its records carry ``-vision`` in their
names. ``stack-flipped`` is trained on 200 scripted-expert demos of its scenes, both orders
(no annotator sees the flip), and evaluated as IL alone; the state policy's cell there is
the control that cannot see the flip.

Plan of the vision cells, from measured rates (one core each, beside another job). A vision
policy (round 6's recipe: keypoints with their presence, an encoder pretrained on 10,000
drawn scenes) takes its pretraining, about 11 min on one thread (drawing the scenes, about
20 s a thousand, and 2000 steps), and 6000 steps of 256 at 1,085 samples/s (train-speed.md,
one thread, 2026-12-25), 23.6 min: about 35 min a policy up to 400 demos (stack-flipped, 200
expert demos). 50 IL episodes with the camera take about 70 s where the policy succeeds and
up to 9 min where it fails, every episode running its whole budget; an ensemble evaluation,
which mostly follows the plan, about 70 s with its plan-alone check:

| cells | policies | training [core-min] | evaluations [core-min] |
|---|---:|---:|---:|
| stack (and stack-walking), 25-400 demos x 3 seeds | 15 | 525 | 15 x (2 x 5 + 2 x 1.2) = 186 |
| pick-place, 25-400 demos x 3 seeds | 15 | 525 | 15 x (5 + 1.2) = 93 |
| stack-flipped, 200 expert demos x 3 seeds | 3 | 105 | 3 x 5 = 15 |
| drawing the images (about 3 min a run of 200-400 demos) | - | 10 | - |
| **total** | 33 | 1165 | 294: about 24 core-hours |

(IL evaluations at 5 min: a mean between the two ends, to be corrected from the records.)

Start one process per free core (``--trained-on TASK`` to take one task's cells first); the
cells resume one by one.
"""

from __future__ import annotations

import argparse
import os
import platform
import shlex
import tempfile
import time
from contextlib import AbstractContextManager, nullcontext
from dataclasses import replace
from itertools import islice
from pathlib import Path
from typing import Any

import numpy as np
from study_cells import (
    STATE_FAMILY,
    STUDY_DEMOS,
    STUDY_SCRATCH,
    Study,
    add_cell_arguments,
    cached_record,
    claim,
    count_handovers,
    ensemble_rule_text,
    ensure_eval,
    ensure_expert_run,
    ensure_policy,
    ensure_run,
    eval_path,
    kept_eval,
    log,
    paper_cell,
    pct,
    policy_path,
    save_record,
    study_arguments,
    tagged,
    training_cost_table,
)

from demoforge.data.hdf5_layout import iter_demos
from demoforge.policy.disturb import DisturbConfig
from demoforge.policy.evaluate import (
    AgentKind,
    EvaluateConfig,
)
from demoforge.policy.families import policy_family

# Paper Tables II (OneACTPlay tasks: ACT baseline, ours IL, ours ensembled) and III
# (stack walking: IL, ensembled), success [%] as (mean, std).
PAPER: dict[str, dict[int, dict[str, tuple[float, float]]]] = {
    "stack": {
        25: {"act": (0.0, 0.0), "il": (0.8, 1.0), "ensemble": (9.2, 4.7)},
        50: {"act": (2.4, 2.0), "il": (4.8, 4.1), "ensemble": (29.6, 7.8)},
        100: {"act": (25.2, 4.1), "il": (34.8, 8.1), "ensemble": (80.8, 4.7)},
        200: {"act": (52.4, 14.1), "il": (61.2, 6.4), "ensemble": (88.0, 4.9)},
        400: {"act": (79.6, 5.0), "il": (92.0, 4.0), "ensemble": (98.4, 1.5)},
    },
    "pick-place": {
        25: {"act": (17.2, 7.1), "il": (30.4, 6.0), "ensemble": (48.8, 5.6)},
        50: {"act": (48.8, 10.5), "il": (56.0, 5.8), "ensemble": (74.4, 10.4)},
        100: {"act": (64.8, 4.7), "il": (79.6, 6.7), "ensemble": (93.2, 3.0)},
        200: {"act": (77.2, 3.2), "il": (92.0, 6.7), "ensemble": (98.0, 1.3)},
        400: {"act": (87.2, 4.1), "il": (98.4, 0.8), "ensemble": (98.8, 1.0)},
    },
    "stack-walking": {
        25: {"il": (0.8, 1.0), "ensemble": (3.2, 2.7)},
        50: {"il": (5.2, 1.6), "ensemble": (11.6, 4.8)},
        100: {"il": (32.0, 7.8), "ensemble": (34.4, 8.9)},
        200: {"il": (43.6, 10.1), "ensemble": (46.4, 13.0)},
        400: {"il": (76.8, 5.3), "ensemble": (59.6, 10.8)},
    },
}
PAPER_FF = {
    "stack": "not reported; its best annotation generated at 89",
    "pick-place": "not reported; its best annotation generated at 92",
    "stack-walking": "14",
}
TRAINED_ON = {
    "stack": "stack",
    "pick-place": "pick-place",
    "stack-walking": "stack",
    "stack-flipped": "stack-flipped",
}
EXPERT_DATA = {"stack-flipped": (200,)}
"""Tasks trained on scripted-expert demos (their sizes): no annotator sees stack-flipped's flip
(the state is the same either way), so a generated run keeps mostly unflipped scenes, and a
policy can learn the flip only from demos of both orders, each stacked correctly."""


def task_sizes(task: str, study: Study) -> tuple[int, ...]:
    """The demo counts ``task``'s policies are trained on (a quick run: its largest)."""
    if task not in EXPERT_DATA:
        return study.sizes
    if study.quick:
        return (max(study.sizes),)
    return tuple(s for s in EXPERT_DATA[task] if s in study.sizes)


DISTURBED = ("stack", "pick-place")
"""Tasks also evaluated with one block moved before it is grasped (``evaluate --disturb``)."""
DISTURBANCE = DisturbConfig(0.05)
DISTURBED_SIZES = (100, 200)
# Per cell: this study's agents, and (in a --steps ablation) the same seeds' default policies.
AGENT_COLUMNS = ("il", "ensemble", "il at default steps", "ensemble at default steps")


def run_study(
    study: Study,
    trained_on: str | None = None,
    il_only: bool = False,
    ensemble_only: bool = False,
    make: bool = True,
) -> dict[str, Any]:
    """Every cell: per task and size, IL and ensemble per training seed; FF per task.

    Each policy is evaluated on every task it serves as soon as it is trained. Any number of
    processes can share the study: each policy's cell is claimed while it is made, and a
    process skips the cells others hold. With ``trained_on`` only the policies trained on
    that task (and their evaluations) are made; with ``il_only``, only the IL evaluations;
    with ``ensemble_only``, only the ensemble's (FF's records are made or read as ever).
    With ``make=False`` (``--table-only``) nothing is made, run, trained or claimed: the
    cells are read from the kept records (checked against the settings asked for), and what
    is not there stays empty.
    """

    def held(name: str) -> AbstractContextManager[bool]:
        return claim(name, study, skipped) if make else nullcontext(True)

    def evaluated(name: str, config: EvaluateConfig) -> dict[str, Any] | None:
        return ensure_eval(name, config, study) if make else kept_eval(name, config, study)

    def made_run(task: str) -> Path:
        if not make:
            return study.work / task / "run"
        if task in EXPERT_DATA:
            run = ensure_expert_run(task, max(task_sizes(task, study)), study)
            record_flips(task, run, study)
            return run
        return ensure_run(task, study)

    runs = {
        task: made_run(task)
        for task in sorted(set(TRAINED_ON[t] for t in study.tasks))
        if trained_on in (None, task) and task_sizes(task, study)
    }
    cells: dict[str, Any] = {}
    skipped: list[str] = []
    eval_seconds = 0.0
    for task in (t for t in study.tasks if TRAINED_ON[t] in runs):
        sizes = task_sizes(task, study)
        if task in EXPERT_DATA:  # no annotation to plan from: IL alone
            cells[task] = {"ff": None, "disturbed": {},
                           "sizes": {s: {k: [] for k in AGENT_COLUMNS} for s in sizes}}  # fmt: skip
            continue
        with held(f"{task}-ff") as mine:
            ff = None if not mine else evaluated(
                f"{task}-ff",
                EvaluateConfig(task=task, agent=AgentKind.FF, episodes=study.episodes,
                               seeds=study.train_seeds, annotations=runs[TRAINED_ON[task]]),
            )  # fmt: skip
        eval_seconds += ff["seconds"] if ff else 0.0
        cells[task] = {
            "ff": ff,
            "sizes": {s: {k: [] for k in AGENT_COLUMNS} for s in sizes},
            "disturbed": {
                s: {k: [] for k in AGENT_COLUMNS} for s in study.disturbed if task in DISTURBED
            },
        }
        if task in DISTURBED and study.disturbed and not il_only:
            with held(f"{task}-disturbed-ff") as mine:
                cells[task]["disturbed ff"] = None if not mine else evaluated(
                    f"{task}-disturbed-ff",
                    EvaluateConfig(task=task, agent=AgentKind.FF, episodes=study.episodes,
                                   seeds=study.train_seeds, annotations=runs[TRAINED_ON[task]],
                                   disturb=DISTURBANCE),
                )  # fmt: skip
    policies: dict[str, list[dict[str, Any]]] = {}
    for trained_on, run in runs.items():
        for size in task_sizes(trained_on, study):
            for seed in study.train_seeds:
                agents = (
                    (AgentKind.IL,) if il_only or trained_on in EXPERT_DATA
                    else (AgentKind.ENSEMBLE,) if ensemble_only
                    else (AgentKind.IL, AgentKind.ENSEMBLE)
                )  # fmt: skip
                evals = [
                    (task, agent, f"{task}-{agent.value}-{size}-seed{seed}", None)
                    for task in study.tasks
                    if TRAINED_ON[task] == trained_on
                    for agent in agents
                ] + [
                    (task, agent, f"{task}-disturbed-{agent.value}-{size}-seed{seed}", DISTURBANCE)
                    for task in study.tasks
                    if task in DISTURBED and TRAINED_ON[task] == trained_on
                    and size in study.disturbed and not il_only
                    for agent in agents
                ]  # fmt: skip
                cell = tagged(f"{trained_on}-{size}-seed{seed}", study)
                with held(cell) as mine:
                    if not mine:
                        continue
                    pending = any(
                        cached_record(eval_path(tagged(name, study), study)) is None
                        for _, _, name, _ in evals
                    )
                    record = (
                        ensure_policy(trained_on, run, size, seed, study, checkpoint=pending)
                        if make
                        else cached_record(policy_path(trained_on, size, seed, study))
                    )
                    if record is not None:
                        policies.setdefault(f"{trained_on}, {size} demos", []).append(record)
                    checkpoint = (
                        study.work / record["policy"] if record is not None
                        else study.work / trained_on / tagged(f"policy-{size}-seed{seed}", study)
                    )  # fmt: skip
                    for task, agent, name, disturb in evals:
                        config = EvaluateConfig(
                            task=task, agent=agent, episodes=study.episodes, seeds=(seed,),
                            policy=checkpoint, annotations=run, disturb=disturb,
                        )  # fmt: skip
                        kind = "disturbed" if disturb else "sizes"
                        row = cells[task][kind][size]
                        made = evaluated(tagged(name, study), config)
                        if made is None:
                            continue
                        row[agent.value] += made["success_rates"]
                        eval_seconds += made["seconds"]
                        if study.steps is not None and (
                            default := cached_record(eval_path(name, study))
                        ):
                            row[f"{agent.value} at default steps"] += default["success_rates"]
    return {
        "cells": cells,
        "policies": policies,
        "eval_seconds": eval_seconds,
        "skipped": skipped,
    }


def shown(rates: list[float], trials: int) -> str:
    """A cell of ``trials`` trials' success rates, or what of it is made so far."""
    if len(rates) >= trials:
        return pct(rates)
    if not rates:
        return "not made yet"
    return f"{100 * np.mean(rates):.1f} so far ({len(rates)} of {trials} trials)"


def markdown(
    study: Study,
    results: dict[str, Any],
    command: str,
    wall_s: float,
    table_only: bool = False,
    vision: dict[str, Any] | None = None,
) -> str:
    """The report: one table per task, ours beside the paper's.

    ``vision``: the vision policy's study on the same tasks (its IL and ensemble columns
    stand beside the state policy's).
    """
    ablation = study.steps is not None
    title = (
        "# QUICK SMOKE RUN of the IL benchmark: NOT the study (tiny data, few episodes)"
        if study.quick
        else f"# IL ablation: {study.steps} optimiser steps per policy (default: by data size)"
        if ablation
        else "# Imitation learning on generated data (paper Tables II-III)"
    )
    studies = [results] + ([vision] if vision else [])
    training_s = sum(
        r["seconds"] for made in studies for records in made["policies"].values() for r in records
    )
    eval_s = sum(made["eval_seconds"] for made in studies)
    lines = [
        title,
        "",
        f"Command: `{command}`  ",
        f"Machine: {os.cpu_count()} logical CPUs, {platform.processor() or platform.machine()}; "
        f"Python {platform.python_version()}. Compute recorded: trainings "
        f"{training_s / 3600:.1f} h, evaluations {eval_s / 3600:.1f} h (one "
        f"CPU thread each; this invocation's wall time {wall_s / 60:.1f} min, the rest read "
        "from the records).  ",
        f"Per cell: {len(study.train_seeds)} training seed"
        f"{'s' if len(study.train_seeds) != 1 else ''} (trials) x {study.episodes} "
        f"evaluation episodes; success [%] as mean ± std over the trials. IL: a "
        f"`demoforge train` policy with adaptive temporal ensembling; ensemble: the "
        "feed-forward plan corrected by the policy (§III-E), the default rule "
        f"({ensemble_rule_text()}); FF: the run's best annotation retargeted and run open "
        "loop. Data: each task's run of `demoforge generate` from one scripted source demo "
        "with the heuristic annotator and the bandit (the paper's: GPT-4o's annotations). "
        "Paper: ACT baseline (trained on One ACT Play data), ours IL, ours ensembled.",
        "",
        "What each policy sees at every step:",
        "",
        f"- **IL, ensemble** (`--policy {study.family}`): {sees(study.family)}.",
        *([f"- **IL, vision; ensemble, vision** (`--policy vision`): {sees('vision')}; "
           "made by `python benchmarks/il_benchmark.py --policy vision`."] if vision else []),
        "- **paper**: One ACT Play's ACT, given camera images and the robot's own state "
        "(`policy(qpos, curr_image)`); object poses only for a scene's first observation "
        "(§III-A).",
        "",
        *(["Like for like with the paper: the vision columns, in what the policy sees. Its "
           "training differs: its image encoder is first taught where every object is in "
           f"{policy_family('vision').config.default_pretrain_scenes:,} scenes the simulator "
           "draws, and keeps learning the objects' positions from the demos' frames (targets "
           "of an auxiliary loss, never inputs); ACT's published code starts its ResNet-18 "
           "from ImageNet weights, which this machine cannot download. The state policy's "
           "columns are on easier terms: it sees every object's true pose at every step.", ""]
          if vision else
          ["Not like for like: this policy sees every object's true pose at every step; "
           "the paper's sees a camera and the robot's own state.", ""]
          if policy_family(study.family).config().object_poses else []),
    ]  # fmt: skip
    if table_only:
        lines += [
            "Written from the kept records alone (`--table-only`): a cell whose trials' "
            "records are not all there says *not made yet*, or its mean *so far* over the "
            "trials made, and the command above makes the rest.",
            "",
        ]
    trials = len(study.train_seeds)
    for task in (t for t in study.tasks if t in results["cells"]):
        cell = results["cells"][task]
        other = vision["cells"].get(task) if vision else None
        if task in EXPERT_DATA:
            about = [expert_data_text(task, study), ""]
        else:
            ff = shown(cell["ff"]["success_rates"] if cell["ff"] else [], trials)
            about = [f"Feed-forward agent alone: {ff}{' %' if cell['ff'] else ''} "
                     f"(paper: {PAPER_FF[task]}).", ""]  # fmt: skip
        lines += [
            f"## {task}" + (" (policies and annotation trained on stack)"
                            if TRAINED_ON[task] != task else ""),
            "",
            *about,
            "| demos | IL | ensemble | "
            + ("IL, default steps | ensemble, default steps | " if ablation else "")
            + ("IL, vision | ensemble, vision | " if vision else "")
            + "paper ACT | paper IL | paper ensemble |",
            "|---:|---:|---:|" + ("---:|---:|" if ablation else "")
            + ("---:|---:|" if vision else "") + "---:|---:|---:|",
        ]  # fmt: skip
        for size, row in cell["sizes"].items():
            ours = {k: shown(row[k], trials) for k in AGENT_COLUMNS[:2]}
            if ablation:
                ours |= {k: pct(row[k]) if row[k] else "-" for k in AGENT_COLUMNS[2:]}
            if vision:
                seen = other["sizes"].get(size) if other else None
                ours |= {f"{k}, vision": shown(seen[k], trials) if seen else "-"
                         for k in AGENT_COLUMNS[:2]}  # fmt: skip
            if task in EXPERT_DATA:  # no plan, so no ensemble
                ours = {k: "-" if "ensemble" in k else v for k, v in ours.items()}
            paper = " | ".join(
                paper_cell(PAPER, task, int(size), k) for k in ("act", "il", "ensemble")
            )
            lines.append(f"| {size} | {' | '.join(ours.values())} | {paper} |")
        lines.append("")
    lines += disturbance_tables(study, results) + switch_table(study, results)
    lines += [
        "## Training cost",
        "",
        "The step budget grows with the data (`demoforge train`'s default). Wall time "
        "depends on what else the machine ran: mostly two jobs at once, one per core.",
        "",
    ]
    lines += training_cost_table(
        (f"{cell_name}, {family}", records)
        for made, family in zip(studies, [study.family, "vision"], strict=False)
        for cell_name, records in made["policies"].items()
    )
    lines.append("")
    return "\n".join(lines)


def sees(family: str) -> str:
    """What a policy of ``family`` (its default config) observes, in words."""
    config = policy_family(family).config()
    if config.object_poses:
        return ("the robot's own state (end-effector pose, gripper) and every object's "
                "ground-truth pose, as the simulator knows it; no camera")  # fmt: skip
    return (f"camera '{config.camera}' images at {config.image_size} x {config.image_size} px "
            "and the robot's own state (end-effector pose, gripper); no object poses")  # fmt: skip


def flips_path(task: str, study: Study) -> Path:
    return study.results / task / "run" / "flips.json"


def record_flips(task: str, run: Path, study: Study) -> None:
    """Keep how many of the first demos of each size of ``task``'s expert run are flipped."""
    demos = list(islice(iter_demos(run / "demos.hdf5"), max(task_sizes(task, study))))
    flipped = [bool(d.scene.params.get("flipped", False)) for d in demos]
    counts = {str(n): sum(flipped[:n]) for n in task_sizes(task, study)}
    save_record(flips_path(task, study), {"flipped": counts})


def expert_data_text(task: str, study: Study) -> str:
    """Where an expert-data task's demos come from, and the share of them flipped."""
    record = cached_record(flips_path(task, study))
    shares = (
        ", ".join(f"{k} of {n} flipped ({100 * k / int(n):.0f} %)"
                  for n, k in record["flipped"].items()) if record
        else "share of flipped scenes not recorded yet"
    )  # fmt: skip
    return (
        f"Trained on **scripted-expert demos** of {task} (the expert's scenes of seeds 0, 1, "
        f"..., its failures left out), not generated ones: {shares}. No annotator sees the "
        "flip (the state is the same either way), so a generated run keeps mostly unflipped "
        "scenes. No plan, so no FF or ensemble. The paper gives no IL figure for "
        f"{task}. A policy that cannot see the flip (the state policy) tops out near 50 %."
    )


def disturbance_tables(study: Study, results: dict[str, Any]) -> list[str]:
    """Per disturbed task: FF, IL and the ensemble with a block moved before it is grasped."""
    tasks = [t for t in study.tasks if t in DISTURBED and results["cells"][t]["disturbed"]]
    if not tasks:
        return []
    lines = [
        "## Disturbances",
        "",
        f"One block of each scene moved {DISTURBANCE.distance * 100:g} cm in a random horizontal "
        f"direction at a random step in {DISTURBANCE.steps[0]}..{DISTURBANCE.steps[1]}, if the "
        "robot has not touched it yet (`demoforge evaluate --disturb "
        f"{DISTURBANCE.distance:g}`): the same disturbance for every agent on a scene. The paper "
        "gives the case (a feed-forward plan 'cannot respond to disturbances') but no figure.",
        "",
        "| task | demos | FF | IL | ensemble |",
        "|---|---:|---:|---:|---:|",
    ]
    trials = len(study.train_seeds)
    for task in tasks:
        cell = results["cells"][task]
        ff = cell.get("disturbed ff")
        for size, row in cell["disturbed"].items():
            ours = " | ".join(shown(row[k], trials) for k in ("il", "ensemble"))
            lines.append(f"| {task} | {size} | {shown(ff['success_rates'] if ff else [], trials)}"
                         f" | {ours} |")  # fmt: skip
    return [*lines, ""]


def switch_table(study: Study, results: dict[str, Any]) -> list[str]:
    """Switches per ensemble episode, apart by whether the plan alone succeeds on its scene."""
    lines = [
        "## When the ensemble hands over",
        "",
        "Switches per episode (to IL and back), on the scenes where the plan alone (FF, the "
        "same scene) fails and where it succeeds (episodes in brackets); the ensemble's "
        "successes where the plan alone fails (rescued) and its failures where it succeeds "
        "(lost); the episodes whose policy passed the trust check.",
        "",
        "| task | demos | plan fails | plan succeeds | rescued | lost | trusted |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for task in (t for t in study.tasks if t not in EXPERT_DATA):
        for kind, label in (("sizes", task), ("disturbed", f"{task}, disturbed")):
            for size in results["cells"][task][kind]:
                planned: list[dict[str, Any]] = []
                found = 0
                for seed in study.train_seeds:
                    infix = "-disturbed" if kind == "disturbed" else ""
                    name = tagged(f"{task}{infix}-ensemble-{size}-seed{seed}", study)
                    record = cached_record(eval_path(name, study))
                    found += record is not None
                    planned += [e for e in (record or {}).get("episodes", [])
                                if "ff_success" in e and "plan_error" not in e]  # fmt: skip
                if found < len(study.train_seeds):
                    made = f" ({found} of {len(study.train_seeds)} trials)" if found else ""
                    cells = ["not made yet" + made] * 5
                else:
                    h = count_handovers(planned, [bool(e["ff_success"]) for e in planned])
                    fails, succeeds = h.switches[False], h.switches[True]
                    cells = [
                        *(f"{np.mean(v):.2f} ({len(v)})" if v else "-" for v in (fails, succeeds)),
                        f"{h.rescued} of {len(fails)}",
                        f"{h.lost} of {len(succeeds)}",
                        f"{h.trusted} of {h.episodes}",
                    ]
                lines.append(f"| {label} | {size} | {' | '.join(cells)} |")
    return [*lines, ""]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="tiny smoke run (minutes)")
    parser.add_argument("--results", type=Path, help="kept results: datasets, JSON records")
    parser.add_argument("--work", type=Path, help="scratch folder for policy checkpoints")
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    parser.add_argument("--out", type=Path, help="the markdown table")
    parser.add_argument("--episodes", type=int, help="evaluation episodes per trial")
    parser.add_argument(
        "--trained-on",
        choices=sorted(set(TRAINED_ON.values())),
        help="only the policies trained on this task and their cells (no table); rerun "
        "without it to write the table",
    )
    parser.add_argument(
        "--il-only",
        action="store_true",
        help="train and evaluate IL alone, not the ensemble (no table); rerun without it to "
        "write the table",
    )
    parser.add_argument(
        "--ensemble-only",
        action="store_true",
        help="evaluate the ensemble alone, not IL (no table): its records remade after a change "
        "of its rule; rerun without it to write the table",
    )
    parser.add_argument(
        "--table-only",
        action="store_true",
        help="write the table from the kept records, making nothing (cells whose records are "
        "not all there say so)",
    )
    parser.add_argument(
        "--steps", type=int, help="ablation: optimiser steps per policy (default: by data size)"
    )
    parser.add_argument(
        "--policy",
        choices=(STATE_FAMILY, "vision"),
        default=STATE_FAMILY,
        help="the family whose cells to make: mlp (the state policy, which sees every "
        "object's ground-truth pose) or vision (camera images and the robot's own state); "
        "the table has both",
    )
    add_cell_arguments(parser)
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    if args.steps is not None and (args.steps < 1 or args.quick):
        raise SystemExit("--steps is an ablation of the study: a positive count, without --quick")
    scratch = Path(tempfile.gettempdir()) / "demoforge-il-quick"
    tasks = args.tasks or tuple(TRAINED_ON)
    if unknown := set(tasks) - set(TRAINED_ON):
        raise SystemExit(f"unknown --tasks {sorted(unknown)}; the study has {sorted(TRAINED_ON)}")
    if args.quick:
        study = Study(
            tasks,
            args.sizes or (3, 6),
            args.seeds or (0,),
            args.episodes or 2,
            2,
            None,
            args.results or scratch / "results",
            args.work or scratch / "work",
            True,
            (max(args.sizes or (3, 6)),) if args.policy == STATE_FAMILY else (),
            args.policy,
        )
        out = args.out or scratch / "il_quick.md"
    else:
        study = Study(
            tasks,
            args.sizes or (25, 50, 100, 200, STUDY_DEMOS),
            args.seeds or (0, 1, 2),
            args.episodes or 50,
            None,
            args.steps,
            args.results or Path("benchmarks/results/il-study"),
            args.work or STUDY_SCRATCH,
            False,
            DISTURBED_SIZES if args.steps is None and args.policy == STATE_FAMILY else (),
            args.policy,
        )
        table = "il.md" if args.steps is None else f"il-steps{args.steps}.md"
        out = args.out or Path("benchmarks/results") / table
    if study.quick and out.resolve().is_relative_to(Path("benchmarks/results").resolve()):
        raise SystemExit("a --quick table is not the study: write it outside benchmarks/results")
    start = time.perf_counter()
    if args.il_only and args.ensemble_only:
        raise SystemExit("--il-only and --ensemble-only: give one of them")
    if args.table_only and (args.trained_on or args.il_only or args.ensemble_only):
        raise SystemExit("--table-only makes nothing: give it without --trained-on/--il-only/"
                         "--ensemble-only")  # fmt: skip
    results = run_study(
        study, args.trained_on, args.il_only, args.ensemble_only, make=not args.table_only
    )
    if results["skipped"]:
        raise SystemExit(
            f"{len(results['skipped'])} cells are being made by other processes "
            f"({', '.join(results['skipped'])}): rerun when they are done for the table"
        )
    if args.trained_on or args.il_only or args.ensemble_only:
        log("the cells asked for are done; rerun without --trained-on/--il-only/--ensemble-only "
            "for the table")  # fmt: skip
        return
    command = shlex.join(["python", "benchmarks/il_benchmark.py", *study_arguments()])
    if study.quick or study.steps is not None:
        table = markdown(study, results, command, time.perf_counter() - start, args.table_only)
        save_record(study.results / f"{out.stem}.json", results)
    else:  # the study's table: both families, each read from its records
        state = replace(study, family=STATE_FAMILY, disturbed=DISTURBED_SIZES)
        vision = replace(study, family="vision", disturbed=())
        made = {
            s.family: results if s == study else run_study(s, make=False) for s in (state, vision)
        }
        table = markdown(state, made[STATE_FAMILY], command, time.perf_counter() - start,
                         args.table_only, made["vision"])  # fmt: skip
        save_record(study.results / f"{out.stem}.json", made)
    text = table
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
