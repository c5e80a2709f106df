"""One demo, many robots: success from a Panda source demo onto each of robosuite's arms.

    python benchmarks/arms.py --nice            # -> benchmarks/results/arms.md
    python benchmarks/arms.py --quick           # a smoke run, to the temp folder

For coffee, mug-cleanup and kitchen (d0), the scripted Panda demo of seed 0 is the source.
On every arm of ``--arms`` the heuristic annotator (with the bandit) and the MimicGen
baseline generate ``--num-demos`` successes, run seed 0 (so both see the same scenes), at
most ``--max-attempts`` attempts a cell: an arm that rarely succeeds is measured, not waited
for. Each cell's record (successes, attempts, failure causes, wall time) goes to
``--results`` as it finishes and is skipped when there, so a stopped study continues where
it stopped; the table gives each arm's rate beside the Panda's, and their ratio.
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
from pathlib import Path
from typing import Any

from provenance import commit_and_date

from demoforge.data.sources import record_expert_demos, write_source_dataset
from demoforge.envs.robosuite_tasks.arms import ARMS
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate

TASKS = ("coffee", "mug-cleanup", "kitchen")
ANNOTATORS = ("heuristic", "mimicgen")


def cell(task: str, arm: str, annotator: str, args: argparse.Namespace) -> dict[str, Any]:
    """Generate (or resume) one cell and keep its record."""
    record_path = args.results / f"{task}-{arm}-{annotator}.json"
    if record_path.exists():
        return dict(json.loads(record_path.read_text()))
    source = args.results / f"{task}-source.hdf5"
    if not source.exists():
        source.parent.mkdir(parents=True, exist_ok=True)
        write_source_dataset(source, task, record_expert_demos(task, 1, 0), 0)
    out = args.work / f"{task}-{arm}-{annotator}"
    print(f"[{time.strftime('%H:%M:%S')}] {task} on {arm}, {annotator}", flush=True)
    config = GenerateConfig(
        task=task, source=source, out=out, num_demos=args.num_demos, annotator=annotator,
        robot_arm=arm, max_attempts=args.max_attempts,
    )  # fmt: skip
    result = generate(config, resume=(out / "run.json").exists())
    stats = result.stats
    kept = {
        "successes": stats["successes"],
        "attempts": stats["attempts"],
        "failures": stats["failures"],
        "wall_s": stats["time_s"]["wall"],
    }
    record_path.write_text(json.dumps(kept, indent=1))
    return kept


def _rate(record: dict[str, Any]) -> float | None:
    return record["successes"] / record["attempts"] if record["attempts"] else None


def _shown(record: dict[str, Any]) -> str:
    rate = _rate(record)
    return (
        "-" if rate is None else f"{100 * rate:.0f}% ({record['successes']}/{record['attempts']})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--arms", nargs="+", default=list(ARMS), choices=ARMS)
    parser.add_argument("--num-demos", type=int, default=50)
    parser.add_argument("--max-attempts", type=int, default=150)
    parser.add_argument("--quick", action="store_true", help="coffee, 2 arms, 2 demos")
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    parser.add_argument("--results", type=Path, help="cell records (default: results/arms/)")
    parser.add_argument("--work", type=Path, help="scratch: the generated runs")
    parser.add_argument("--out", type=Path, help="the markdown table")
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    scratch = Path(tempfile.gettempdir()) / "demoforge-arms-quick"
    if args.quick:
        args.tasks, args.arms, args.num_demos, args.max_attempts = (
            ["coffee"],
            ["Panda", "UR5e"],
            2,
            6,
        )
    args.results = args.results or (scratch / "results" if args.quick
                                    else Path("benchmarks/results/arms"))  # fmt: skip
    args.work = args.work or (scratch / "work" if args.quick else Path("runs/arms"))
    out = args.out or (scratch / "arms.md" if args.quick else Path("benchmarks/results/arms.md"))
    start = time.perf_counter()
    records = {
        (task, arm, annotator): cell(task, arm, annotator, args)
        for task in args.tasks
        for arm in dict.fromkeys(["Panda", *args.arms])
        for annotator in ANNOTATORS
    }
    command = shlex.join(["python", "benchmarks/arms.py",
                          *[a for a in sys.argv[1:] if a != "--nice"]])  # fmt: skip
    lines = [
        "# One demo, many robots" + (" (QUICK SMOKE RUN: not the study)" if args.quick else ""),
        "",
        f"Command: `{command}`  ",
        f"Machine: {os.cpu_count()} CPUs, {platform.machine()}, Python "
        f"{platform.python_version()}; {commit_and_date()}; this invocation "
        f"{time.perf_counter() - start:.0f} s, the rest read from the records.",
        "",
        f"Source: the scripted Panda demo of seed 0 of each task (d0). Per cell: up to "
        f"{args.num_demos} successes in at most {args.max_attempts} attempts, run seed 0; "
        "success rate as successes/attempts. vs Panda: the arm's heuristic rate over the "
        "Panda's.",
        "",
        "| task | arm | heuristic | MimicGen baseline | vs Panda | failures (heuristic) |",
        "| --- | --- | ---: | ---: | ---: | --- |",
    ]
    for task in args.tasks:
        panda = _rate(records[task, "Panda", "heuristic"])
        for arm in dict.fromkeys(["Panda", *args.arms]):
            ours, theirs = records[task, arm, "heuristic"], records[task, arm, "mimicgen"]
            rate = _rate(ours)
            ratio = f"{rate / panda:.2f}" if rate is not None and panda else "-"
            causes = ", ".join(f"{k} {v}" for k, v in ours["failures"].items()) or "-"
            lines.append(f"| {task} | {arm} | {_shown(ours)} | {_shown(theirs)} | {ratio} | "
                         f"{causes} |")  # fmt: skip
    lines.append("")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
