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

    python benchmarks/il_benchmark.py --steps 24000 --tasks stack --sizes 200 --seeds 0,1

is an ablation on the same runs: policies trained for ``--steps`` optimiser steps instead of
``demoforge train``'s default, their records named with the step count, and beside each cell
the default policies of the same seeds (table: ``benchmarks/results/il-steps24000.md``).

The study before the chunked-MLP recipe (ACT, 8000 steps, 25-200 demos) is kept, records and
table, in ``benchmarks/results/il-study-2026-12-17/``.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import platform
import shlex
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from demoforge.core import Demo
from demoforge.data.hdf5_layout import dataset_digest, dataset_summary
from demoforge.data.sources import record_expert_demos, write_source_dataset
from demoforge.envs import make_env
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate
from demoforge.policy.checkpoint import CHECKPOINT_NAME, load_checkpoint
from demoforge.policy.disturb import DisturbConfig
from demoforge.policy.evaluate import (
    AgentKind,
    EvaluateConfig,
    build_agent,
    evaluate,
    run_episode,
)
from demoforge.policy.families import DEFAULT_FAMILY
from demoforge.policy.training import TrainConfig, train_policy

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
TRAINED_ON = {"stack": "stack", "pick-place": "pick-place", "stack-walking": "stack"}
DISTURBED = ("stack", "pick-place")
"""Tasks also evaluated with one block moved before it is grasped (``evaluate --disturb``)."""
DISTURBANCE = DisturbConfig(0.05)
DISTURBED_SIZES = (100, 200)
# Per cell: this study's agents, and (in a --steps ablation) the same seeds' default policies.
AGENT_COLUMNS = ("il", "ensemble", "il at default steps", "ensemble at default steps")


@dataclass(frozen=True)
class Study:
    """What one invocation measures."""

    tasks: tuple[str, ...]
    sizes: tuple[int, ...]
    train_seeds: tuple[int, ...]
    episodes: int
    epochs: int | None
    steps: int | None  # None: demoforge train's default
    results: Path  # kept: datasets and records
    work: Path  # scratch: checkpoints
    quick: bool
    disturbed: tuple[int, ...] = ()  # sizes also evaluated with a disturbance (DISTURBED tasks)


def _tagged(name: str, study: Study) -> str:
    """A record's name; an ablation's records carry their step count."""
    return name if study.steps is None else f"{name}-steps{study.steps}"


def _log(message: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {message}", flush=True)


def _cached(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.exists() else None


def _save(path: Path, value: dict[str, Any]) -> dict[str, Any]:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(value, indent=2))
    os.replace(tmp, path)
    return value


RUN_RECORDS = ("run.json", "stats.json", "journal.jsonl", "annotations")
"""What a generation run keeps in ``--results``: everything but its datasets (and their
digest, ``digest.json``, which a run made again must match)."""
STUDY_DEMOS = 400
"""Demos of each study run (the largest cell); the other benchmarks share these runs."""
STUDY_SCRATCH = Path.home() / ".cache" / "demoforge-studies" / "il-benchmark"
"""Where the study's datasets and checkpoints go by default: big, remade from their seeds."""
REPOSITORY = Path(__file__).resolve().parents[1]


def ensure_run(
    task: str,
    study: Study,
    *,
    annotator: str = "heuristic",
    name: str | None = None,
    sources: Callable[[], list[Demo]] | None = None,
) -> Path:
    """A generation run of ``max(sizes)`` demos of ``task`` in ``--work``.

    The run is named ``name`` (default: the task). Its source, ``--results/TASK/source.hdf5``,
    is made by ``sources`` (default: the expert demo of seed 0) when missing; runs of one task
    share it. A run cut short, or made for fewer demos, is resumed. Its records
    (:data:`RUN_RECORDS`) are copied to ``--results/NAME/run``.
    """
    name = name or task
    source = study.results / task / "source.hdf5"
    if not source.exists():
        source.parent.mkdir(parents=True, exist_ok=True)
        demos = sources() if sources else list(record_expert_demos(task, 1, 0))
        write_source_dataset(source, task, demos, 0)
    run = study.work / name / "run"
    wanted = max(study.sizes)
    demos_file = run / "demos.hdf5"
    if not demos_file.exists() or len(dataset_summary(demos_file).demos) < wanted:
        _log(f"generating {wanted} {task} demos ({annotator})")
        config = GenerateConfig(
            task=task, source=source, out=run, num_demos=wanted, annotator=annotator
        )
        result = generate(config, resume=(run / "run.json").exists())
        if not result.complete:
            raise SystemExit(f"generation of {name} did not complete: {result.message}")
    kept = study.results / name / "run"
    check_digest(demos_file, wanted, kept / "digest.json")
    for record in RUN_RECORDS:
        if (run / record).is_dir():
            shutil.copytree(run / record, kept / record, dirs_exist_ok=True)
        elif (run / record).exists():
            kept.mkdir(parents=True, exist_ok=True)
            shutil.copy2(run / record, kept / record)
    settings = json.loads((run / "run.json").read_text())  # kept without this machine's paths
    _save(kept / "run.json", settings | {"out": _shown(run), "source": _shown(source)})
    return run


def _shown(path: Path) -> str:
    """``path`` as the records show it: from the repository's root, or from ``~``."""
    full = path.resolve()
    for root, shown in ((REPOSITORY, Path()), (Path.home(), Path("~"))):
        if full.is_relative_to(root):
            return str(shown / full.relative_to(root))
    return full.name


def check_digest(demos: Path, count: int, record: Path) -> None:
    """Record the digest of ``demos``' first ``count`` demos, or check it against the record.

    A run is seeded, so one made again (its dataset lost with its scratch folder) holds the
    same demos; if it does not, the kept records describe other data, and the study stops.
    """
    made = _cached(record)
    if made is None:
        _save(record, {"demos": count, "sha256": dataset_digest(demos, count)})
        return
    compared = min(count, int(made["demos"]))  # the first demos of a longer run are the same
    digest = dataset_digest(demos, compared)
    if compared == made["demos"] and digest != made["sha256"]:
        raise SystemExit(
            f"{demos} holds other demos than the run the records in {record.parent} were made "
            f"from (sha256 of the first {compared}: {digest}, recorded {made['sha256']}): the "
            "code that generates them, or this machine's arithmetic, differs from theirs; start "
            "the study anew in another --results"
        )


def ensure_policy(
    task: str, run: Path, size: int, seed: int, study: Study, *, checkpoint: bool
) -> dict[str, Any]:
    """Train (or reuse) the policy on the first ``size`` demos with training seed ``seed``.

    With ``checkpoint`` the policy itself is needed, so a record whose checkpoint is gone
    (a fresh clone, a cleaned scratch folder) is trained again.
    """
    out = study.work / task / _tagged(f"policy-{size}-seed{seed}", study)
    path = study.results / "policies" / f"{_tagged(f'{task}-{size}-seed{seed}', study)}.json"
    record = _cached(path)
    if record is None and (out / CHECKPOINT_NAME).exists():  # trained, its record not written
        record = _save(path, _policy_record(out, study))
    if record is not None and not (checkpoint and not out.exists()):
        return record
    _log(f"training {task}: {size} demos, seed {seed}" + (f", {study.steps} steps"
                                                          if study.steps else ""))  # fmt: skip
    fields: dict[str, Any] = {"epochs": study.epochs} if study.epochs is not None else {}
    if study.steps is not None:
        fields["steps"] = study.steps
    config = TrainConfig(
        data=run / "demos.hdf5", out=out, num_demos=size, seed=seed, force=True, **fields
    )
    train_policy(config)
    return _save(path, _policy_record(out, study))


def _policy_record(out: Path, study: Study) -> dict[str, Any]:
    """What a trained policy's record keeps, read from its checkpoint."""
    policy = load_checkpoint(out)
    seconds = float(policy.training["seconds"])
    epochs = int(policy.training["epochs"])
    frames = policy.stats.n_frames
    return {
        "policy": str(out.relative_to(study.work)),  # in --work: scratch
        "seconds": seconds,
        "samples_per_s": frames * epochs / seconds,
        "frames": frames,
        "epochs": epochs,
        "final_loss": float(policy.training["final_loss"]),
    }


def _eval_path(name: str, study: Study) -> Path:
    return study.results / "evals" / f"{name}.json"


def ensure_eval(name: str, config: EvaluateConfig, study: Study) -> dict[str, Any]:
    """Evaluate (or reuse) one agent; the cached record holds the rates and wall time.

    Per episode: outcome, steps, the switches and the steps under each agent (ensemble),
    whether the plan alone succeeds on the same scene (ensemble), the disturbance (if any),
    why the episode could not start.
    """
    path = _eval_path(name, study)
    record = _cached(path)
    settings = eval_settings(config)
    if record is not None:
        made = record.get("settings", settings)  # a record from before they were kept: as asked
        if made != settings:
            changed = sorted(k for k in settings if made.get(k) != settings[k])
            raise SystemExit(
                f"{path} was made with other {', '.join(changed)} than this study asks for "
                f"({made} against {settings}): move it away to make it again"
            )
        return record
    _log(f"evaluating {name}")
    start = time.perf_counter()
    report = evaluate(config)
    seconds = time.perf_counter() - start
    switches = [len(e.log.get("switches", [])) for e in report.episodes]
    plan_alone = (
        plan_outcomes(config, [e.scene_seed for e in report.episodes])
        if config.agent is AgentKind.ENSEMBLE
        else {}
    )
    kept = ("switches", "il_steps", "ff_steps", "disturbance", "failure", "plan_error")
    return _save(
        path,
        {
            "settings": settings,
            "success_rates": list(report.success_rates),
            "seconds": seconds,
            "mean_switches": float(np.mean(switches)) if switches else 0.0,
            "episodes": [
                {"scene_seed": e.scene_seed, "success": e.success, "steps": e.steps}
                | {k: e.log[k] for k in kept if k in e.log and e.log[k] is not None}
                | ({"ff_success": plan_alone[e.scene_seed]} if plan_alone else {})
                for e in report.episodes
            ],
        },
    )


def eval_settings(config: EvaluateConfig) -> dict[str, Any]:
    """What an evaluation record must have been made with to be reused (as JSON reads back)."""
    settings = {
        "episodes": config.episodes,
        "max_steps": config.max_steps,
        "temporal": asdict(config.temporal),
        "ensemble": asdict(config.ensemble) if config.agent is AgentKind.ENSEMBLE else None,
        "disturb": asdict(config.disturb) if config.disturb is not None else None,
    }
    return dict(json.loads(json.dumps(settings)))


def plan_outcomes(config: EvaluateConfig, scene_seeds: list[int]) -> dict[int, bool]:
    """Whether the feed-forward plan alone succeeds on each scene (as ``config`` disturbs it)."""
    ff = config.model_copy(update={"agent": AgentKind.FF, "policy": None})
    built = build_agent(ff)
    env = make_env(ff.task, render_on_reset=built.render_on_reset)
    try:
        budget = ff.max_steps or env.spec.step_budget
        return {s: run_episode(env, built.agent, s, budget, ff.disturb)[0] for s in scene_seeds}
    finally:
        env.close()


@contextmanager
def _claim(name: str, study: Study, skipped: list[str]) -> Iterator[bool]:
    """Hold one cell for this process; False while another process holds it.

    An advisory lock on a file in ``--work``: the kernel drops it when its holder exits,
    however it exits, so a crashed process never leaves a cell claimed. A cell another
    process holds is logged and appended to ``skipped``.
    """
    path = study.work / "claims" / f"{name}.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            _log(f"skipping {name}: another process is making it")
            skipped.append(name)
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def run_study(study: Study, trained_on: str | None = None, il_only: bool = False) -> dict[str, Any]:
    """Every cell: per task and size, IL and ensemble per training seed; FF per task.

    Each policy is evaluated on every task it serves as soon as it is trained. Any number of
    processes can share the study: each policy's cell is claimed while it is made, and a
    process skips the cells others hold. With ``trained_on`` only the policies trained on
    that task (and their evaluations) are made; with ``il_only``, only the IL evaluations.
    """
    runs = {
        task: ensure_run(task, study)
        for task in sorted(set(TRAINED_ON[t] for t in study.tasks))
        if trained_on in (None, task)
    }
    cells: dict[str, Any] = {}
    skipped: list[str] = []
    eval_seconds = 0.0
    for task in (t for t in study.tasks if TRAINED_ON[t] in runs):
        with _claim(f"{task}-ff", study, skipped) as held:
            ff = None if not held else ensure_eval(
                f"{task}-ff",
                EvaluateConfig(task=task, agent=AgentKind.FF, episodes=study.episodes,
                               seeds=study.train_seeds, annotations=runs[TRAINED_ON[task]]),
                study,
            )  # fmt: skip
        eval_seconds += ff["seconds"] if ff else 0.0
        cells[task] = {
            "ff": ff,
            "sizes": {s: {k: [] for k in AGENT_COLUMNS} for s in study.sizes},
            "disturbed": {
                s: {k: [] for k in AGENT_COLUMNS} for s in study.disturbed if task in DISTURBED
            },
        }
        if task in DISTURBED and study.disturbed and not il_only:
            with _claim(f"{task}-disturbed-ff", study, skipped) as held:
                cells[task]["disturbed ff"] = None if not held else ensure_eval(
                    f"{task}-disturbed-ff",
                    EvaluateConfig(task=task, agent=AgentKind.FF, episodes=study.episodes,
                                   seeds=study.train_seeds, annotations=runs[TRAINED_ON[task]],
                                   disturb=DISTURBANCE),
                    study,
                )  # fmt: skip
    policies: dict[str, list[dict[str, Any]]] = {}
    for trained_on, run in runs.items():
        for size in study.sizes:
            for seed in study.train_seeds:
                agents = (AgentKind.IL,) if il_only else (AgentKind.IL, AgentKind.ENSEMBLE)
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
                cell = _tagged(f"{trained_on}-{size}-seed{seed}", study)
                with _claim(cell, study, skipped) as held:
                    if not held:
                        continue
                    pending = any(
                        _cached(_eval_path(_tagged(name, study), study)) is None
                        for _, _, name, _ in evals
                    )
                    record = ensure_policy(trained_on, run, size, seed, study, checkpoint=pending)
                    policies.setdefault(f"{trained_on}, {size} demos", []).append(record)
                    for task, agent, name, disturb in evals:
                        config = EvaluateConfig(
                            task=task, agent=agent, episodes=study.episodes, seeds=(seed,),
                            policy=study.work / record["policy"], annotations=run,
                            disturb=disturb,
                        )  # fmt: skip
                        kind = "disturbed" if disturb else "sizes"
                        row = cells[task][kind][size]
                        made = ensure_eval(_tagged(name, study), config, study)
                        row[agent.value] += made["success_rates"]
                        eval_seconds += made["seconds"]
                        if study.steps is not None and (
                            default := _cached(_eval_path(name, study))
                        ):
                            row[f"{agent.value} at default steps"] += default["success_rates"]
    return {
        "cells": cells,
        "policies": policies,
        "eval_seconds": eval_seconds,
        "skipped": skipped,
    }


def _pct(rates: list[float]) -> str:
    return f"{100 * np.mean(rates):.1f} ± {100 * np.std(rates):.1f}"


PaperTable = dict[str, dict[int, dict[str, tuple[float, float]]]]


def paper_cell(table: PaperTable, task: str, size: int, key: str) -> str:
    """A paper's ``mean ± std`` for one cell of ``table``, or ``-`` where it gives none."""
    value = table.get(task, {}).get(size, {}).get(key)
    return f"{value[0]:.1f} ± {value[1]:.1f}" if value else "-"


def markdown(study: Study, results: dict[str, Any], command: str, wall_s: float) -> str:
    """The report: one table per task, ours beside the paper's."""
    ablation = study.steps is not None
    title = (
        "# QUICK SMOKE RUN of the IL benchmark: NOT the study (tiny data, few episodes)"
        if study.quick
        else f"# IL ablation: {study.steps} optimiser steps per policy (default: by data size)"
        if ablation
        else "# Imitation learning on generated data (paper Tables II-III)"
    )
    training_s = sum(r["seconds"] for records in results["policies"].values() for r in records)
    lines = [
        title,
        "",
        f"Command: `{command}`  ",
        f"Machine: {os.cpu_count()} logical CPUs, {platform.processor() or platform.machine()}; "
        f"Python {platform.python_version()}. Compute recorded: trainings "
        f"{training_s / 3600:.1f} h, evaluations {results['eval_seconds'] / 3600:.1f} h (one "
        f"CPU thread each; this invocation's wall time {wall_s / 60:.1f} min, the rest read "
        "from the records).  ",
        f"Per cell: {len(study.train_seeds)} training seed"
        f"{'s' if len(study.train_seeds) != 1 else ''} (trials) x {study.episodes} "
        f"evaluation episodes; success [%] as mean ± std over the trials. IL: the "
        f"`demoforge train` default policy ({DEFAULT_FAMILY}) with adaptive temporal "
        "ensembling; ensemble: the feed-forward plan corrected by the policy (§III-E); "
        "FF: the run's best annotation retargeted and run open loop. Paper: ACT baseline "
        "(trained on One ACT Play data), ours IL, ours ensembled. Not like for like: our "
        "policy sees every object's true pose at every step and no camera; the paper's ACT "
        "sees camera images and the robot's own state.",
        "",
    ]  # fmt: skip
    for task in study.tasks:
        cell = results["cells"][task]
        ff = cell["ff"]["success_rates"]
        lines += [
            f"## {task}" + (" (policies and annotation trained on stack)"
                            if TRAINED_ON[task] != task else ""),
            "",
            f"Feed-forward agent alone: {_pct(ff)} % (paper: {PAPER_FF[task]}).",
            "",
            "| demos | IL | ensemble | "
            + ("IL, default steps | ensemble, default steps | " if ablation
               else "")
            + "paper ACT | paper IL | paper ensemble |",
            "|---:|---:|---:|" + ("---:|---:|" if ablation else "") + "---:|---:|---:|",
        ]  # fmt: skip
        for size, row in cell["sizes"].items():
            agents = AGENT_COLUMNS if ablation else AGENT_COLUMNS[:2]
            ours = " | ".join(_pct(row[k]) if row[k] else "-" for k in agents)
            paper = " | ".join(
                paper_cell(PAPER, task, int(size), k) for k in ("act", "il", "ensemble")
            )
            lines.append(f"| {size} | {ours} | {paper} |")
        lines.append("")
    lines += disturbance_tables(study, results) + switch_table(study, results)
    lines += [
        "## Training cost",
        "",
        "The step budget grows with the data (`demoforge train`'s default). Wall time "
        "depends on what else the machine ran: mostly two jobs at once, one per core.",
        "",
        "| policy | trained | frames | epochs | mean minutes | max minutes | mean samples/s |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for cell_name, records in results["policies"].items():
        minutes = [r["seconds"] / 60 for r in records]
        lines.append(
            f"| {cell_name} | {len(records)} | {records[0]['frames']} | "
            f"{records[0]['epochs']} | {np.mean(minutes):.1f} | {max(minutes):.1f} | "
            f"{np.mean([r['samples_per_s'] for r in records]):.0f} |"
        )
    lines.append("")
    return "\n".join(lines)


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
    for task in tasks:
        cell = results["cells"][task]
        ff = cell.get("disturbed ff")
        for size, row in cell["disturbed"].items():
            ours = " | ".join(_pct(row[k]) if row[k] else "-" for k in ("il", "ensemble"))
            lines.append(f"| {task} | {size} | {_pct(ff['success_rates']) if ff else '-'} | "
                         f"{ours} |")  # fmt: skip
    return [*lines, ""]


def switch_table(study: Study, results: dict[str, Any]) -> list[str]:
    """Switches per ensemble episode, apart by whether the plan alone succeeds on its scene."""
    lines = [
        "## When the ensemble hands over",
        "",
        "Switches per episode (to IL and back), on the scenes where the plan alone (FF, the "
        "same scene) fails and where it succeeds; episodes in brackets.",
        "",
        "| task | demos | plan fails | plan succeeds |",
        "|---|---:|---:|---:|",
    ]
    for task in study.tasks:
        for kind, label in (("sizes", task), ("disturbed", f"{task}, disturbed")):
            for size in results["cells"][task][kind]:
                split: dict[bool, list[int]] = {False: [], True: []}
                for seed in study.train_seeds:
                    infix = "-disturbed" if kind == "disturbed" else ""
                    name = _tagged(f"{task}{infix}-ensemble-{size}-seed{seed}", study)
                    for e in (_cached(_eval_path(name, study)) or {}).get("episodes", []):
                        if "ff_success" in e and "plan_error" not in e:  # no plan: IL alone
                            split[e["ff_success"]].append(len(e.get("switches", [])))
                cells = [f"{np.mean(v):.2f} ({len(v)})" if v else "-" for v in split.values()]
                lines.append(f"| {label} | {size} | {' | '.join(cells)} |")
    return [*lines, ""]


def _names(text: str) -> tuple[str, ...]:
    return tuple(t.strip() for t in text.split(",") if t.strip())


def _numbers(text: str) -> tuple[int, ...]:
    try:
        numbers = tuple(int(t) for t in _names(text))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of integers"
        ) from None
    if not numbers or min(numbers) < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give one or more non-negative integers")
    return numbers


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """``--study`` and ``--work``, for the benchmarks that share the study's runs."""
    parser.add_argument(
        "--study",
        type=Path,
        default=Path("benchmarks/results/il-study"),
        help="the IL study's records (its source demos and run records)",
    )
    parser.add_argument("--work", type=Path, default=STUDY_SCRATCH,
                        help="scratch, outside the work tree: the study's runs and checkpoints "
                        "(default ~/.cache/demoforge-studies/il-benchmark)")  # fmt: skip


def study_run(task: str, results: Path, work: Path) -> Path:
    """The IL study's run of ``task`` (made or resumed as :func:`ensure_run` does)."""
    return ensure_run(task, Study((task,), (STUDY_DEMOS,), (0,), 1, None, None, results, work,
                                  False))  # fmt: skip


def _study_arguments() -> list[str]:
    """This invocation's arguments, less those that only say how it ran (``--nice``)."""
    return [a for a in sys.argv[1:] if a != "--nice"]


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
        "--steps", type=int, help="ablation: optimiser steps per policy (default: by data size)"
    )
    parser.add_argument("--tasks", type=_names, help="comma-separated (default: all three)")
    parser.add_argument("--sizes", type=_numbers, help="demos per policy, comma-separated")
    parser.add_argument("--seeds", type=_numbers, help="training seeds, comma-separated")
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    if args.steps is not None and (args.steps < 1 or args.quick):
        raise SystemExit("--steps is an ablation of the study: a positive count, without --quick")
    scratch = Path(tempfile.gettempdir()) / "demoforge-il-quick"
    tasks = args.tasks or ("stack", "pick-place", "stack-walking")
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
            (max(args.sizes or (3, 6)),),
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
            DISTURBED_SIZES if args.steps is None else (),
        )
        table = "il.md" if args.steps is None else f"il-steps{args.steps}.md"
        out = args.out or Path("benchmarks/results") / table
    if study.quick and out.resolve().is_relative_to(Path("benchmarks/results").resolve()):
        raise SystemExit("a --quick table is not the study: write it outside benchmarks/results")
    start = time.perf_counter()
    results = run_study(study, args.trained_on, args.il_only)
    if results["skipped"]:
        raise SystemExit(
            f"{len(results['skipped'])} cells are being made by other processes "
            f"({', '.join(results['skipped'])}): rerun when they are done for the table"
        )
    if args.trained_on or args.il_only:
        _log("the cells asked for are done; rerun without --trained-on/--il-only for the table")
        return
    command = shlex.join(["python", "benchmarks/il_benchmark.py", *_study_arguments()])
    text = markdown(study, results, command, time.perf_counter() - start)
    _save(study.results / f"{out.stem}.json", results)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
