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

2. Generation: for each count of ``--sources`` (10, as the paper; 1, the one-demo setting
   of the block tasks), the first successful expert demos of the ``d0`` task (seeds 0..,
   as MimicGen's source demos come from D0) go to ``generate`` once per annotator (the heuristic
   annotator with the bandit, and the MimicGen baseline), one worker, run seed 0, until
   ``--num-demos`` successes in ``d0`` scenes. Rates are read from each run's ``stats.json``;
   only the paper's figures are written here by hand.
"""

from __future__ import annotations

import argparse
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
# Table I of the paper (%): best annotation and the MimicGen baseline.
PAPER = {"mug-cleanup": (44.0, 29.5), "kitchen": (60.0, 42.7), "coffee": (89.0, 78.2)}


def _kept(records: Path, name: str, make: Callable[[], str]) -> str:
    """The table row ``name`` from ``records``, made (and kept there) when missing."""
    path = records / f"{name}.json"
    if path.exists():
        row = str(json.loads(path.read_text())["row"])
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
    env = make_env(task, render_on_reset=False)
    try:
        demos = [record_expert_demo(env, seed, images=False) for seed in range(n)]
    finally:
        env.close()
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
    """One run: ``annotator`` on the first ``n`` of ``recorded()``, beside the paper's figure."""
    source = work / f"{task}-{n}-sources.hdf5"
    kept = recorded()[:n]  # the one-demo setting uses the first of the ten
    write_source_dataset(source, task, kept, 0)
    stats = run(task, annotator, source, work / f"{task}-{n}-{annotator}", num_demos)
    best = stats["best_annotation"]
    best_rate = f"{best['success_rate']:.1%} ({best['attempts']})" if best else "-"
    best_paper, baseline_paper = PAPER[task]
    paper = best_paper if annotator == "heuristic" else baseline_paper
    return (
        f"| {task} | {annotator} | {len(kept)} | "
        f"{stats['successes']}/{stats['attempts']} | {stats['success_rate']:.1%} | "
        f"{best_rate} | {paper:.1f}% | {stats['time_s']['wall']:.0f} |"
    )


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
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    records = args.records or Path("benchmarks/results/robosuite-tasks")
    if args.quick:
        args.seeds, args.sources, args.num_demos = 3, [2, 1], 3
        records = args.records or Path(tempfile.mkdtemp(prefix="robosuite-tasks-quick-"))
    command = "python benchmarks/robosuite_tasks.py " + shlex.join(
        a for a in sys.argv[1:] if a != "--nice"
    )
    lines = [
        "# The robosuite tasks: experts, env speed, generation",
        "",
        f"Command: `{command.strip()}`  ",
        f"Machine: {platform.machine()}, Python {platform.python_version()}, 2 shared CPU "
        f"cores, no GPU; MuJoCo renders offscreen with EGL (images off in these runs); "
        f"{commit_and_date()}. Each row is a kept record, made when the study reached it, "
        "often while other studies shared the cores: its wall "
        "time and steps/s are that run's, not a measure of speed (throughput.md is one).",
        "",
        "## Scripted experts",
        "",
        f"Seeds 0..{args.seeds - 1}. Replay: the stored actions, re-executed from the stored "
        "scene, also succeed. Steps/s: control steps (40 ms, 20 physics steps each) per "
        "second of wall time, resets included.",
        "",
        "| task | success | replays to success | mean steps | max steps | step budget "
        "| env steps/s | wall s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
        *(
            _kept(records, f"expert-{task}-{args.seeds}", partial(expert_row, task, args.seeds))
            for base in args.tasks
            for task in (base, f"{base}-d1")
        ),
        "",
        "## Generation, beside the paper's Table I",
        "",
        f"{args.num_demos} successes per run from the first successful expert source demos "
        f"(seeds 0..; {' or '.join(map(str, args.sources))} of them: the sources column) "
        "of the d0 task, d0 scenes, one worker. Total: successes over "
        "attempts. Best annotation: the success rate of the bandit's best arm (its "
        "attempts). The paper's column: its best-annotation rate (GPT-4o) for the "
        "heuristic row, its MimicGen baseline for the mimicgen row.",
        "",
        "| task | annotator | sources | successes/attempts | total | best annotation "
        "| paper | wall s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    with tempfile.TemporaryDirectory() as work:
        for task in args.tasks:
            recorded = cache(partial(record_sources, task, max(args.sources)))
            for n in args.sources:
                for annotator in ANNOTATORS:
                    name = f"generate-{task}-{n}-{annotator}-{args.num_demos}"
                    make = partial(
                        generation_row, task, n, annotator, recorded, Path(work), args.num_demos
                    )
                    lines.append(_kept(records, name, make))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
