"""Table II's upper half: IL on our robosuite data against IL on MimicGen's, and the ensemble.

    python benchmarks/il_robosuite.py --nice     # the study -> benchmarks/results/il-robosuite.md
    python benchmarks/il_robosuite.py --quick    # a smoke run, to the temp folder

For coffee, mug-cleanup and kitchen (d0), the first 10 successful expert demos (seeds 0..,
the sources of benchmarks/results/robosuite_tasks.md's 10-source rows, as the paper used 10
human demos) are turned into 1000 successful demos twice by ``demoforge generate``, seed 0,
one worker: by the heuristic annotator with the bandit ("ours") and by the MimicGen
baseline. Policies of ``demoforge train``'s default recipe, unchanged, are trained on the
first 50/200/1000 demos of each dataset with 3 training seeds each, and evaluated for 50
episodes: IL on MimicGen's data, IL on ours, and the ensemble on ours (the feed-forward plan
of our run's best annotation, retargeted by the compiled geometric rules, corrected by the
policy). Each training seed is one trial, evaluated on its own 50 scenes (evaluation seed =
training seed, scenes apart from every generation run's); a cell is mean ± std over the
trials, as in the paper. The feed-forward agent alone is evaluated on the same scenes.

Resumable and shareable exactly as il_benchmark.py (whose helpers it uses): every step's
record goes to ``--results`` and is skipped when there; the datasets and checkpoints live in
``--work``; each generation run and each policy's cell is claimed by the process making
it, so one process per free core can share the study. Rerun the same command to continue.
"""

from __future__ import annotations

import argparse
import os
import platform
import shlex
import tempfile
import time
from functools import partial
from pathlib import Path
from typing import Any

from provenance import commit_and_date
from robosuite_tasks import record_sources
from study_cells import (
    Study,
    add_cell_arguments,
    cached_record,
    claim,
    ensure_eval,
    ensure_policy,
    ensure_run,
    eval_path,
    log,
    paper_cell,
    pct,
    save_record,
    study_arguments,
    training_cost_table,
)

from demoforge.policy.evaluate import AgentKind, EvaluateConfig
from demoforge.policy.families import DEFAULT_FAMILY

TASKS = ("coffee", "mug-cleanup", "kitchen")
SOURCES = 10
# Our data ("heuristic") and the baseline's; the columns their agents fill.
COLUMNS = {"mimicgen": ("mimicgen",), "heuristic": ("il", "ensemble")}
# Paper Table II, upper half: IL on MimicGen's data, ours IL, ours ensembled; success [%]
# as (mean, std) over its 5 trials.
PAPER: dict[str, dict[int, dict[str, tuple[float, float]]]] = {
    "mug-cleanup": {
        50: {"mimicgen": (21.2, 5.7), "il": (24.8, 6.9), "ensemble": (33.6, 7.1)},
        100: {"mimicgen": (37.2, 6.9), "il": (42.0, 6.1), "ensemble": (38.0, 4.0)},
        200: {"mimicgen": (50.0, 5.2), "il": (52.4, 5.3), "ensemble": (42.8, 5.7)},
        500: {"mimicgen": (61.6, 7.8), "il": (60.4, 10.1), "ensemble": (46.0, 2.2)},
        1000: {"mimicgen": (65.6, 5.9), "il": (65.6, 3.2), "ensemble": (58.0, 5.2)},
    },
    "kitchen": {
        50: {"mimicgen": (92.0, 5.1), "il": (88.8, 9.0), "ensemble": (56.4, 5.0)},
        100: {"mimicgen": (98.4, 2.3), "il": (88.8, 1.6), "ensemble": (60.0, 2.8)},
        200: {"mimicgen": (99.6, 0.8), "il": (94.4, 4.1), "ensemble": (62.8, 2.0)},
        500: {"mimicgen": (98.8, 1.6), "il": (96.0, 4.2), "ensemble": (63.2, 2.0)},
        1000: {"mimicgen": (100.0, 0.0), "il": (92.4, 4.1), "ensemble": (63.6, 3.4)},
    },
    "coffee": {
        50: {"mimicgen": (84.0, 5.2), "il": (86.4, 5.4), "ensemble": (93.6, 2.3)},
        100: {"mimicgen": (92.4, 3.2), "il": (89.6, 2.7), "ensemble": (93.2, 3.2)},
        200: {"mimicgen": (92.4, 4.5), "il": (96.0, 2.8), "ensemble": (96.4, 0.8)},
        500: {"mimicgen": (95.6, 2.9), "il": (95.2, 4.1), "ensemble": (96.4, 2.0)},
        1000: {"mimicgen": (96.4, 2.3), "il": (99.2, 1.6), "ensemble": (98.8, 1.0)},
    },
}


def _dataset(task: str, annotator: str) -> str:
    return f"{task}-{annotator}"


def run_study(study: Study, sources: int) -> dict[str, Any]:
    """Every generation run, then every policy (smallest sizes first) and its evaluations."""
    skipped: list[str] = []
    runs: dict[tuple[str, str], Path] = {}
    for task in study.tasks:
        for annotator in COLUMNS:
            name = _dataset(task, annotator)
            with claim(f"{name}-run", study, skipped) as held:
                if held:
                    runs[task, annotator] = ensure_run(
                        task,
                        study,
                        annotator=annotator,
                        name=name,
                        sources=partial(record_sources, task, sources),
                    )
    cells: dict[str, Any] = {
        task: {
            "ff": None,
            "sizes": {s: {c: [] for c in ("mimicgen", "il", "ensemble")} for s in study.sizes},
        }  # fmt: skip
        for task in study.tasks
    }
    eval_seconds = 0.0
    for task in study.tasks:
        if (task, "heuristic") not in runs:
            continue
        with claim(f"{task}-ff", study, skipped) as held:
            if held:
                ff = ensure_eval(
                    f"{task}-ff",
                    EvaluateConfig(task=task, agent=AgentKind.FF, episodes=study.episodes,
                                   seeds=study.train_seeds, annotations=runs[task, "heuristic"]),
                    study,
                )  # fmt: skip
                cells[task]["ff"] = ff
                eval_seconds += ff["seconds"]
    policies: dict[str, list[dict[str, Any]]] = {}
    for size in study.sizes:
        for task in study.tasks:
            for annotator, columns in COLUMNS.items():
                if (task, annotator) not in runs or (task, "heuristic") not in runs:
                    continue
                name = _dataset(task, annotator)
                for seed in study.train_seeds:
                    evals = [
                        (column, AgentKind.ENSEMBLE if column == "ensemble" else AgentKind.IL,
                         f"{name}-{column}-{size}-seed{seed}")
                        for column in columns
                    ]  # fmt: skip
                    with claim(f"{name}-{size}-seed{seed}", study, skipped) as held:
                        if not held:
                            continue
                        pending = any(cached_record(eval_path(e, study)) is None for *_, e in evals)
                        record = ensure_policy(
                            name, runs[task, annotator], size, seed, study, checkpoint=pending
                        )
                        policies.setdefault(f"{task}, {annotator} data, {size} demos", []).append(
                            record
                        )
                        for column, agent, eval_name in evals:
                            config = EvaluateConfig(
                                task=task, agent=agent, episodes=study.episodes, seeds=(seed,),
                                policy=study.work / record["policy"],
                                annotations=runs[task, "heuristic"],
                            )  # fmt: skip
                            made = ensure_eval(eval_name, config, study)
                            cells[task]["sizes"][size][column] += made["success_rates"]
                            eval_seconds += made["seconds"]
    return {"cells": cells, "policies": policies, "eval_seconds": eval_seconds, "skipped": skipped}


def _ours(rates: list[float], trials: int) -> str:
    if not rates:
        return "-"
    shown = pct(rates)
    return shown if len(rates) == trials else f"{shown} ({len(rates)} of {trials} trials)"


def markdown(
    study: Study, results: dict[str, Any], sources: int, command: str, wall_s: float
) -> str:
    """One table per task: each of our cells beside the paper's."""
    title = (
        "# QUICK SMOKE RUN of the robosuite IL study: NOT the study (tiny data, few episodes)"
        if study.quick
        else "# Imitation learning on the robosuite tasks: our data against MimicGen's "
        "(paper Table II, upper half)"
    )
    training_s = sum(r["seconds"] for records in results["policies"].values() for r in records)
    trials = len(study.train_seeds)
    lines = [
        title,
        "",
        f"Command: `{command}`  ",
        f"Machine: {os.cpu_count()} logical CPUs, {platform.machine()}, Python "
        f"{platform.python_version()}, no GPU; {commit_and_date()}. Compute recorded: "
        f"trainings {training_s / 3600:.1f} h, evaluations {results['eval_seconds'] / 3600:.1f} "
        f"h (one CPU thread each; this invocation's wall time {wall_s / 60:.1f} min, the rest "
        "read from the records).  ",
        f"Data: {max(study.sizes)} successful demos per task from the same {sources} expert "
        "source demos, by "
        "our heuristic annotator with the bandit and by the MimicGen baseline (run records in "
        "il-robosuite/). Per cell: "
        f"{trials} training seed{'s' if trials != 1 else ''} (trials) x {study.episodes} "
        "evaluation episodes; success [%] "
        f"as mean ± std over the trials. IL: the `demoforge train` default policy "
        f"({DEFAULT_FAMILY}); ensemble: our run's best annotation, retargeted by its compiled "
        "geometric rules (`--retarget compiled`), corrected by the policy trained on our data. "
        "Paper: its 5 trials, GPT-4o annotations.",
        "",
    ]
    for task in study.tasks:
        cell = results["cells"][task]
        ff = cell["ff"]
        lines += [
            f"## {task}",
            "",
            "Feed-forward agent alone (compiled retargeting): "
            + (f"{pct(ff['success_rates'])} %." if ff else "not evaluated yet."),
            "",
            "| demos | IL on MimicGen's data | IL on ours | ensemble on ours | paper MimicGen "
            "| paper IL | paper ensemble |",
            "|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for size, row in cell["sizes"].items():
            ours = " | ".join(_ours(row[c], trials) for c in ("mimicgen", "il", "ensemble"))
            paper = " | ".join(
                paper_cell(PAPER, task, size, c) for c in ("mimicgen", "il", "ensemble")
            )
            lines.append(f"| {size} | {ours} | {paper} |")
        lines.append("")
    lines += [
        "## Compute per cell",
        "",
        *training_cost_table(results["policies"].items()),
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="tiny smoke run (minutes)")
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    parser.add_argument("--results", type=Path, help="kept results: sources, JSON records")
    parser.add_argument("--work", type=Path, help="scratch: generated datasets, checkpoints")
    parser.add_argument("--out", type=Path, help="the markdown table")
    add_cell_arguments(parser)
    parser.add_argument("--episodes", type=int, help="evaluation episodes per trial")
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    if unknown := set(args.tasks or ()) - set(TASKS):
        raise SystemExit(f"unknown --tasks {sorted(unknown)}; the study has {list(TASKS)}")
    scratch = Path(tempfile.gettempdir()) / "demoforge-il-robosuite-quick"
    quick = args.quick
    study = Study(
        args.tasks or (("coffee",) if quick else TASKS),
        args.sizes or ((3, 6) if quick else (50, 200, 1000)),
        args.seeds or ((0,) if quick else (0, 1, 2)),
        args.episodes or (2 if quick else 50),
        2 if quick else None,
        None,
        args.results or (scratch / "results" if quick else Path("benchmarks/results/il-robosuite")),
        args.work or (scratch / "work" if quick else Path("runs/il-robosuite")),
        quick,
    )
    out = args.out or (scratch / "il-robosuite.md" if quick else Path(
        "benchmarks/results/il-robosuite.md"))  # fmt: skip
    if quick and out.resolve().is_relative_to(Path("benchmarks/results").resolve()):
        raise SystemExit("a --quick table is not the study: write it outside benchmarks/results")
    start = time.perf_counter()
    sources = 2 if quick else SOURCES
    results = run_study(study, sources)
    if results["skipped"]:
        log(f"{len(results['skipped'])} cells are being made by other processes; the table "
             "shows what is done")  # fmt: skip
    command = shlex.join(["python", "benchmarks/il_robosuite.py", *study_arguments()])
    text = markdown(study, results, sources, command, time.perf_counter() - start)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text + "\n")
    save_record(study.results / "il-robosuite.json", results)
    print(text)


if __name__ == "__main__":
    main()
