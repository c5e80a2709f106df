"""The compiled control loop against robosuite's own, over many episodes of every robosuite task.

    .venv/bin/python benchmarks/robosuite_agreement.py --nice   # -> results/robosuite-agreement.md
    .venv/bin/python benchmarks/robosuite_agreement.py --quick  # 2 experts, 2 demos, one task

For each robosuite task (d0 and d1):

1. Experts: the scripted expert in the scenes of seeds ``0..--seeds-1``, recorded on
   robosuite's control loop (as the committed robosuite results were made: no demo files are
   committed, these scenes are the ones ``benchmarks/robosuite_tasks.py`` records), then
   re-executed from its scene on the compiled loop.
2. Generated: ``--num-demos`` demos generated on the compiled loop (the default) from the
   first successful expert demo, heuristic annotator, run seed 0, then each replayed on both
   loops.

Each row: how many replay to success on each loop, the largest deviation between the
two loops' per-step end-effector and object positions, and how many compiled replays repeat
the recording to the bit (a generated demo as read back from its file: a demo file replays
the run that wrote it). Every row is kept in ``--results``
as it is made; a rerun skips those, so a stopped study goes on where it stopped. Generated
runs go to ``--work`` (default ``~/.cache/demoforge-studies/robosuite-agreement``).

Plan and sizing (2 shared cores): a robosuite expert episode takes 0.5 to 2 s on robosuite's
loop and a third of that compiled; generating 50 demos from one source 1 to 5 minutes. The
full study (6 tasks, 50 experts and 50 generated demos each) is about 40 minutes of one core.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import tempfile
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from provenance import commit_and_date, write_table

from demoforge.core import Demo
from demoforge.data.hdf5_layout import iter_demos
from demoforge.data.sources import record_expert_demo, replay_demo, write_source_dataset
from demoforge.envs import TaskEnv, make_env
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate

TASKS = ["coffee", "coffee-d1", "mug-cleanup", "mug-cleanup-d1", "kitchen", "kitchen-d1"]
LOOPS = ("robosuite", "compiled")


def _positions(demo: Demo) -> np.ndarray:
    """Per step: the end effector's and every object's position [m], side by side."""
    columns = [demo.eef_poses[:, :3], *(demo.object_poses[n][:, :3] for n in demo.object_names)]
    return np.concatenate(columns, axis=1)


def _compare(envs: dict[str, TaskEnv], demos: list[Demo]) -> dict[str, Any]:
    """Replay ``demos`` on both loops: successes on each, the largest position deviation, and
    how many compiled replays repeat the recording to the bit (every pose of every step)."""
    successes = dict.fromkeys(LOOPS, 0)
    deviation = 0.0
    exact = 0
    for demo in demos:
        replays = {loop: replay_demo(env, demo) for loop, env in envs.items()}
        for loop, replayed in replays.items():
            successes[loop] += bool(replayed.success)
        gap = np.abs(_positions(replays["robosuite"]) - _positions(replays["compiled"]))
        deviation = max(deviation, float(gap.max()))
        exact += _same_bits(replays["compiled"], demo)
    return {
        "demos": len(demos), "successes": successes, "max_deviation_m": deviation,
        "bit_exact": exact,
    }  # fmt: skip


def _same_bits(replayed: Demo, recorded: Demo) -> bool:
    return np.array_equal(replayed.eef_poses, recorded.eef_poses) and all(
        np.array_equal(replayed.object_poses[n], recorded.object_poses[n])
        for n in recorded.object_names
    )


def expert_record(task: str, seeds: int) -> dict[str, Any]:
    envs = {loop: make_env(task, render_on_reset=False, control_loop=loop) for loop in LOOPS}
    try:
        demos = [record_expert_demo(envs["robosuite"], seed, images=False) for seed in range(seeds)]
        record = _compare(envs, demos)
    finally:
        for env in envs.values():
            env.close()
    record["recorded"] = sum(bool(d.success) for d in demos)
    return record


def generated_record(task: str, num_demos: int, work: Path) -> dict[str, Any]:
    envs = {loop: make_env(task, render_on_reset=False, control_loop=loop) for loop in LOOPS}
    try:
        source = next(
            demo
            for seed in range(20)
            if (demo := record_expert_demo(envs["compiled"], seed, images=False)).success
        )
        run = work / task
        source_file = work / f"{task}-source.hdf5"
        write_source_dataset(source_file, task, [source], 0)
        config = GenerateConfig(
            task=task, source=source_file, out=run, num_demos=num_demos, annotator="heuristic"
        )
        generate(config, resume=(run / "stats.json").exists())
        record = _compare(envs, list(iter_demos(run / "demos.hdf5")))
    finally:
        for env in envs.values():
            env.close()
    stats = json.loads((run / "stats.json").read_text())
    record["attempts"] = stats["attempts"]
    record["recorded"] = record["demos"]  # generation keeps its successes only
    return record


def _kept(
    results: Path, name: str, make: Callable[[], dict[str, Any]] | None
) -> dict[str, Any] | None:
    """The record ``name``, made and kept when missing; ``make=None``: ``None`` when missing."""
    path = results / f"{name}.json"
    if path.exists():
        return dict(json.loads(path.read_text()))
    if make is None:
        return None
    record = make()
    results.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record, indent=1) + "\n")
    print(name, record, flush=True)
    return record


def _row(task: str, what: str, record: dict[str, Any] | None) -> str:
    if record is None:
        return f"| {task} | {what}: not made yet | | | | | | |"
    n, ok = record["demos"], record["successes"]
    return (
        f"| {task} | {what} | {n} | {record['recorded']}/{n} | {ok['robosuite']}/{n} "
        f"| {ok['compiled']}/{n} "
        f"| {record['max_deviation_m']:.1e} | {record['bit_exact']}/{n} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", nargs="+", default=TASKS, choices=TASKS)
    parser.add_argument("--seeds", type=int, default=50, help="expert scenes per task")
    parser.add_argument("--num-demos", type=int, default=50, help="generated demos per task")
    parser.add_argument("--quick", action="store_true", help="coffee, 2 experts, 2 demos")
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    parser.add_argument(
        "--table-only", action="store_true",
        help="write the table from the records there, making nothing (missing rows named)",
    )  # fmt: skip
    parser.add_argument(
        "--results", type=Path, help="records (default: results/robosuite-agreement/)"
    )
    parser.add_argument("--work", type=Path, help="generated runs (default: ~/.cache/...)")
    parser.add_argument(
        "--out", type=Path, help="the table (default: results/robosuite-agreement.md)"
    )
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    name = "robosuite-agreement" + ("-quick" if args.quick else "")
    if args.quick:
        args.tasks, args.seeds, args.num_demos = ["coffee"], 2, 2
    results = args.results or (
        Path(tempfile.gettempdir()) / name if args.quick else Path("benchmarks/results") / name
    )
    work = args.work or Path.home() / ".cache" / "demoforge-studies" / name
    out = args.out or results.with_suffix(".md")
    rows = []
    for task in args.tasks:
        experts = _kept(
            results, f"{task}-experts-{args.seeds}",
            None if args.table_only else partial(expert_record, task, args.seeds),
        )  # fmt: skip
        rows.append(_row(task, f"experts, seeds 0..{args.seeds - 1}", experts))
        made = _kept(
            results, f"{task}-generated-{args.num_demos}",
            None if args.table_only else partial(generated_record, task, args.num_demos, work),
        )  # fmt: skip
        attempts = f" ({made['attempts']} attempts)" if made else ""
        rows.append(_row(task, f"generated on the compiled loop{attempts}", made))
    kept = (a for a in sys.argv[1:] if a not in ("--nice", "--table-only"))
    command = shlex.join(["python", "benchmarks/robosuite_agreement.py", *kept])
    write_table(
        out,
        [
            "# The compiled control loop against robosuite's own",
            "",
            f"Command: `{command}`  ",
            f"Machine: 2 shared CPU cores; {commit_and_date()}. Each row a kept record.",
            "",
            "Experts: recorded on robosuite's loop, replayed from their scenes on both loops. "
            "Generated: made by `generate` on the "
            "compiled loop (heuristic annotator, one source demo, run seed 0), then replayed "
            "on both. Deviation: the largest difference between the two loops' end-effector "
            "and object positions at any step of any of the row's demos. Replays equal to the "
            "recording: the compiled replay's end-effector and object poses are the recorded "
            "ones to the bit at every step (the generated demos read back from their file).",
            "",
            "| task | demos | n | successes as recorded | replayed on robosuite's loop "
            "| replayed compiled | largest deviation [m] | replays equal to the recording |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
            *rows,
            "",
        ],
    )


if __name__ == "__main__":
    main()
