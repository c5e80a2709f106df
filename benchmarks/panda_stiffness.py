"""The Panda's OSC_POSE stiffness on the rebuilt robosuite tasks: ours (300) against MimicGen's.

    python benchmarks/panda_stiffness.py --nice          # -> benchmarks/results/panda-stiffness.md
    python benchmarks/panda_stiffness.py --quick         # a smoke run, to the temp folder

MimicGen's robosuite tasks run robosuite's default OSC_POSE, kp 150; ours run the Panda at kp
300 (``envs/robosuite_tasks/arms.py``, chosen on the old, faster 25 Hz tasks: at 150 the tool
lagged 5 cm behind a 0.3 m/s goal). For each of the paper's Table I distributions (coffee D0,
mug-cleanup D0, kitchen D1) and each ``kp`` of ``--stiffness``, the scripted expert records
its demos in the D0 scenes of seeds 0..9 at that ``kp`` (the successes are the sources, as in
``robosuite_tasks.py``), and ``generate`` (heuristic annotator with the bandit, one worker,
run seed 0) makes ``--num-demos`` successes in the distribution's scenes with its env at the
same ``kp``. The row: expert successes, the generation rate, and the success criteria the
failed rollouts left unmet (stats.json's ``unmet_criteria``).

The workers' env is made at the row's ``kp`` by binding it into ``generate``'s env factory
(``demoforge.generate.worker.make_env``) in this process: one worker runs in-process.

Each row is kept in ``--results`` as it is made, and a rerun skips the rows there.

Plan and sizing (2 shared cores, the compiled loop): an expert episode 0.5 to 2 s, a
generation attempt 0.5 (coffee) to 3 s (mug-cleanup, kitchen); mug-cleanup generates at 20
to 35%, kitchen D1 at about 50%: 25 demos a row is 25 to 125 attempts, 1 to 6 minutes; six
rows about 20 minutes of one core.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from functools import partial
from pathlib import Path
from typing import Any

from provenance import add_study_options, study_header, study_paths, write_table

import demoforge.generate.worker as worker
from demoforge.data.sources import record_expert_demo, write_source_dataset
from demoforge.envs import make_env
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate

TASKS = ("coffee", "mug-cleanup", "kitchen-d1")  # the paper's Table I distributions
PAPER_TOTAL = {"coffee": 82.6, "mug-cleanup": 36.1, "kitchen-d1": 50.5}  # Table I, GPT-4o


def row_record(task: str, kp: float, num_demos: int, seeds: int, work: Path) -> dict[str, Any]:
    """Expert sources and one generation run of ``task`` at stiffness ``kp``."""
    d0 = task.removesuffix("-d1")
    scenes = make_env(d0, render_on_reset=False)
    env = make_env(task, render_on_reset=False, stiffness=kp)
    try:
        demos = []
        for seed in range(seeds):
            scenes.reset(seed)  # the D0 scene of the seed, as MimicGen's sources
            scene = dataclasses.replace(scenes.scene, task=task)
            demos.append(record_expert_demo(env, seed, images=False, scene=scene))
    finally:
        env.close()
        scenes.close()
    sources = [d for d in demos if d.success]
    source = work / f"{task}-kp{kp:g}-sources.hdf5"
    write_source_dataset(source, task, sources, 0)
    out = work / f"{task}-kp{kp:g}"
    made = worker.make_env
    worker.make_env = partial(make_env, stiffness=kp)
    try:
        config = GenerateConfig(
            task=task, source=source, out=out, num_demos=num_demos, annotator="heuristic",
            seed=0, workers=1,
        )  # fmt: skip
        generate(config, resume=(out / "stats.json").exists())
    finally:
        worker.make_env = made
    stats = json.loads((out / "stats.json").read_text())
    return {
        "experts": len(sources), "expert_seeds": seeds, "successes": stats["successes"],
        "attempts": stats["attempts"], "unmet": stats.get("unmet_criteria", {}),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--stiffness", type=float, nargs="+", default=[300.0, 150.0])
    parser.add_argument("--num-demos", type=int, default=25)
    parser.add_argument("--seeds", type=int, default=10, help="expert scenes (sources)")
    parser.add_argument("--quick", action="store_true", help="coffee, 2 sources, 2 demos")
    add_study_options(parser, "panda-stiffness")
    args = parser.parse_args()
    started = time.perf_counter()
    if args.quick:
        args.tasks, args.seeds, args.num_demos = ["coffee"], 2, 2
    out = study_paths(args, "panda-stiffness")
    args.work.mkdir(parents=True, exist_ok=True)
    rows = []
    for task in args.tasks:
        for kp in args.stiffness:
            path = args.results / f"{task}-kp{kp:g}-{args.num_demos}.json"
            if path.exists():
                record = json.loads(path.read_text())
            else:
                record = row_record(task, kp, args.num_demos, args.seeds, args.work)
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(json.dumps(record, indent=1) + "\n")
            rate = record["successes"] / record["attempts"] if record["attempts"] else 0.0
            unmet = "; ".join(f"{k} {v}" for k, v in record["unmet"].items()) or "-"
            rows.append(
                f"| {task} | {kp:g} | {record['experts']}/{record['expert_seeds']} | "
                f"{record['successes']}/{record['attempts']} | {rate:.1%} | "
                f"{PAPER_TOTAL[task]:.1f}% | {unmet} |"
            )
    write_table(
        out,
        [
            "# The Panda's OSC_POSE stiffness on the robosuite tasks",
            "",
            *study_header("panda_stiffness.py", sys.argv[1:], started),
            "",
            "Sources: the scripted expert's successes in the D0 scenes of seeds 0.."
            f"{args.seeds - 1}, recorded at the row's kp. Generation: the heuristic annotator "
            f"with the bandit, {args.num_demos} successes, one worker, run seed 0, its env at "
            "the same kp. Unmet: the failed rollouts by each success criterion they left "
            "unmet. Paper: its Table I total (GPT-4o's annotations; not like for like with the "
            "heuristic annotator's). kp 150 is robosuite's default OSC_POSE, which MimicGen's "
            "tasks run (with delta actions capped at 5 cm and 0.5 rad a step, which ours, "
            "absolute goals, do not have).",
            "",
            "| task | kp | experts | successes/attempts | rate | paper | unmet |",
            "| --- | ---: | ---: | ---: | ---: | ---: | --- |",
            *rows,
            "",
        ],
    )


if __name__ == "__main__":
    main()
