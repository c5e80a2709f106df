"""The robosuite tasks: expert success, env speed and generation rates beside the paper.

Run from the repository root (needs the ``robosuite`` extra):

    .venv/bin/python benchmarks/robosuite_tasks.py                  # full study
    .venv/bin/python benchmarks/robosuite_tasks.py --quick          # smoke run

Writes a markdown report (default ``benchmarks/results/robosuite_tasks.md``).

1. Experts: the scripted expert in the scenes of seeds ``0..--seeds-1`` of every task and
   distribution (as ``demoforge record`` records them, minus images), each success replayed.
   Env steps/s is the experts' control steps over their wall time, resets included.
Every row is kept in ``--records`` as it is made, and a rerun of the same command skips the
rows there: a stopped study continues where it stopped.

2. Generation: for each distribution (D0, D1) and each count of ``--sources`` (10, as the
   paper; 1, the one-demo setting of the block tasks), the first successful expert demos in
   the ``d0`` scenes of seeds 0.. (MimicGen's source demos come from D0 for every
   distribution; for D1 they are recorded in the D1 env from the same D0 scenes) go to
   ``generate`` once per annotator (the heuristic annotator with the bandit, and the MimicGen
   baseline), one worker, run seed 0, until ``--num-demos`` successes in the distribution's
   scenes. Rates are read from each run's ``stats.json``; only the paper's and MimicGen's
   published figures are written here by hand.

The records of the study on the tasks before they were rebuilt to MimicGen's definitions
(25 Hz control, our own sizes) are kept in ``benchmarks/results/robosuite-tasks-2026-12-21/``.

Plan and sizing (2 cores; the compiled control loop): an expert row is 50 episodes of 200 to
600 control steps, about 1 to 4 minutes; a generation run of 50 demos 1 to 5 minutes, more
where the rate is low (MimicGen's own rates go down to 17%). 6 expert rows and 24 runs: about
1.5 to 2 hours of one core.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import shlex
import sys
import tempfile
import time
from collections.abc import Callable
from functools import cache, partial
from pathlib import Path
from typing import Any

from expert_success import measure
from provenance import commit_and_date

from demoforge.core import Demo
from demoforge.data.sources import record_expert_demo, write_source_dataset
from demoforge.envs import make_env
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate

TASKS = ["coffee", "mug-cleanup", "kitchen"]
ANNOTATORS = ["heuristic", "mimicgen"]
DISTRIBUTIONS = ("d0", "d1")
# Table I of the paper (%): its total and best-annotation rate (GPT-4o), and its MimicGen
# baseline column.
PAPER = {
    "coffee": (82.6, 89.0, 78.2),
    "mug-cleanup": (36.1, 44.0, 29.5),
    "kitchen": (50.5, 60.0, 42.7),
}
# MimicGen's published data generation rates (%), D0 and D1 (MimicGen, Table of its datasets).
MIMICGEN = {"coffee": (78.2, 63.5), "mug-cleanup": (29.5, 17.0), "kitchen": (100.0, 42.7)}


def _kept(records: Path, name: str, make: Callable[[], str] | None) -> str:
    """The table row ``name`` from ``records``, made (and kept there) when missing.

    ``make=None`` (``--table-only``): a missing row is shown as not made yet.
    """
    path = records / f"{name}.json"
    if path.exists():
        row = str(json.loads(path.read_text())["row"])
    elif make is None:
        return f"| {name}: not made yet |"
    else:
        row = make()
        records.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"row": row}))
    print(row, flush=True)
    return row


def expert_row(task: str, seeds: int) -> str:
    """One task's expert success, replay success, lengths and speed."""
    start = time.perf_counter()
    r = measure(task, seeds)
    wall = time.perf_counter() - start
    steps_per_s = r["mean_len"] / r["s_per_demo"]
    return (
        f"| {task} | {r['success']:.0%} | {r['replay']:.0%} | {r['mean_len']:.0f} | "
        f"{r['max_len']:.0f} | {r['budget']:.0f} | {steps_per_s:.0f} | {wall:.0f} |"
    )


def record_sources(task: str, n: int) -> list[Demo]:
    """The successful expert demos of ``task`` in the D0 scenes of seeds ``0..n-1``."""
    d0 = task.removesuffix("-d1")
    scenes = make_env(d0, render_on_reset=False)
    env = scenes if d0 == task else make_env(task, render_on_reset=False)
    try:
        demos = []
        for seed in range(n):
            scenes.reset(seed)  # the D0 scene of the seed
            scene = dataclasses.replace(scenes.scene, task=task)
            demos.append(record_expert_demo(env, seed, images=False, scene=scene))
    finally:
        env.close()
        scenes.close()
    return [d for d in demos if d.success]


def run(task: str, annotator: str, source: Path, out: Path, num_demos: int) -> dict[str, Any]:
    config = GenerateConfig(
        task=task, source=source, out=out, num_demos=num_demos, annotator=annotator, seed=0
    )
    generate(config)
    stats: dict[str, Any] = json.loads((out / "stats.json").read_text())
    return stats


def generation_row(
    task: str,
    n: int,
    annotator: str,
    recorded: Callable[[], list[Demo]],
    work: Path,
    num_demos: int,
) -> str:
    """One run: ``annotator`` on the first ``n`` of ``recorded()``, beside the published rates."""
    source = work / f"{task}-{n}-sources.hdf5"
    kept = recorded()[:n]  # the one-demo setting uses the first of the ten
    write_source_dataset(source, task, kept, 0)
    stats = run(task, annotator, source, work / f"{task}-{n}-{annotator}", num_demos)
    best = stats["best_annotation"]
    best_rate = f"{best['success_rate']:.1%} ({best['attempts']})" if best else "-"
    base = task.removesuffix("-d1")
    total, best_paper, baseline_paper = PAPER[base]
    paper = (
        f"{total:.1f}% / {best_paper:.1f}%"
        if annotator == "heuristic"
        else f"{baseline_paper:.1f}%"
    )
    published = MIMICGEN[base][DISTRIBUTIONS.index(distribution_of(task))]
    return (
        f"| {base} | {distribution_of(task).upper()} | {annotator} | {len(kept)} | "
        f"{stats['successes']}/{stats['attempts']} | {stats['success_rate']:.1%} | "
        f"{best_rate} | {published:.1f}% | {paper} | {stats['time_s']['wall']:.0f} |"
    )


def distribution_of(task: str) -> str:
    return "d1" if task.endswith("-d1") else "d0"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", nargs="+", default=TASKS, choices=sorted(PAPER))
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument(
        "--sources", type=int, nargs="+", default=[10, 1], help="source-demo counts, one run each"
    )
    parser.add_argument("--num-demos", type=int, default=50)
    parser.add_argument("--quick", action="store_true", help="3 seeds, 2 and 1 sources, 3 demos")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/robosuite_tasks.md"))
    parser.add_argument(
        "--records",
        type=Path,
        help="each row as it is made; a rerun skips the rows there (default: "
        "benchmarks/results/robosuite-tasks/, or a temp folder with --quick)",
    )
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    parser.add_argument(
        "--table-only",
        action="store_true",
        help="write the table from the records there, making nothing (missing rows are named)",
    )
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    records = args.records or Path("benchmarks/results/robosuite-tasks")
    if args.quick:
        args.seeds, args.sources, args.num_demos = 3, [2, 1], 3
        records = args.records or Path(tempfile.mkdtemp(prefix="robosuite-tasks-quick-"))
    command = "python benchmarks/robosuite_tasks.py " + shlex.join(
        a for a in sys.argv[1:] if a not in ("--nice", "--table-only")
    )
    lines = [
        "# The robosuite tasks: experts, env speed, generation",
        "",
        f"Command: `{command.strip()}`  ",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, 2 shared CPU "
        f"cores, no GPU; MuJoCo renders offscreen with EGL (images off in these runs); "
        f"{commit_and_date()}. Each row is a kept record, made when the study reached it, "
        "often while other studies shared the cores: its wall "
        "time and steps/s are that run's, not a measure of speed (env-speed.md is one).",
        "",
        "## Scripted experts",
        "",
        f"Seeds 0..{args.seeds - 1}. Replay: the stored actions, re-executed from the stored "
        "scene, also succeed. Steps/s: control steps (50 ms, 25 physics steps each) per "
        "second of wall time, resets included.",
        "",
        "| task | success | replays to success | mean steps | max steps | step budget "
        "| env steps/s | wall s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
        *(
            _kept(
                records,
                f"expert-{task}-{args.seeds}",
                None if args.table_only else partial(expert_row, task, args.seeds),
            )
            for base in args.tasks
            for task in (base, f"{base}-d1")
        ),
        "",
        "## Generation, beside MimicGen's published rates and the paper's Table I",
        "",
        f"{args.num_demos} successes per run from the first successful expert source demos "
        f"(D0 scenes of seeds 0..; {' or '.join(map(str, args.sources))} of them: the sources "
        "column), recorded in the distribution's env, one worker, run seed 0, in the "
        "distribution's scenes. Total: successes over attempts. Best annotation: the success "
        "rate of the bandit's best arm (its attempts). MimicGen: its published data generation "
        "rate for the task and distribution (from its 10 human source demos). Paper: its Table "
        "I total / best annotation (GPT-4o) for the heuristic rows, its MimicGen baseline for "
        "the mimicgen rows; its MimicGen column is MimicGen's published coffee D0, "
        "mug-cleanup D0 and kitchen D1 rates, so its figures are of those three rows (they "
        "stand beside the other distribution's for reference). Not like for like: "
        "MimicGen's rates are of its 1000-demo datasets "
        "from 10 human demos, ours of 50 demos from scripted-expert sources (cleaner); the "
        "paper's annotations are GPT-4o's, ours the heuristic annotator's; MimicGen's kitchen "
        "stands on a table of its own, ours on the shared one (robosuite-fidelity.md).",
        "",
        "| task | distribution | annotator | sources | successes/attempts | total "
        "| best annotation | MimicGen published | paper | wall s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    with tempfile.TemporaryDirectory() as work:
        for base in args.tasks:
            for task in (base, f"{base}-d1"):
                recorded = cache(partial(record_sources, task, max(args.sources)))
                for n in args.sources:
                    for annotator in ANNOTATORS:
                        name = f"generate-{task}-{n}-{annotator}-{args.num_demos}"
                        make = partial(
                            generation_row, task, n, annotator, recorded, Path(work),
                            args.num_demos,
                        )  # fmt: skip
                        lines.append(_kept(records, name, None if args.table_only else make))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
