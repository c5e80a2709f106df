"""What the plan validator catches before a rollout, and what it wrongly refuses.

    python benchmarks/validation.py --nice      # -> benchmarks/results/validation.md
    python benchmarks/validation.py --quick     # a smoke run, to the temp folder

For every task and both annotators (the heuristic one with the bandit, and the MimicGen
baseline), from the scripted source demo of seed 0, ``generate`` makes ``--num-demos``
successes three times from the same seed: ``--validate off``, ``warn`` and ``reject``.
``warn`` rolls every plan out and journals the validator's verdict, so each failed rollout
is put down to a cause: an invalid plan (the validator found fault with it), a scene that
moved (an object moved before the arm came near it: see ``generate/causes.py``), or a miss
the shapes cannot see (a semantic miss, such as the wrong block order). From it: recall
(the failed rollouts the validator would have refused) and false rejections (the refused
plans that succeeded when rolled out anyway). ``reject`` gives the rollouts saved per 100
successes, and its wall time per success against ``off``'s.

Each run's record goes to ``--results`` as it finishes and is skipped when there: rerun the
same command to continue a stopped study.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from provenance import add_study_options, study_header, study_paths, write_table

from demoforge.data.sources import record_expert_demos, write_source_dataset
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate
from demoforge.retarget.validate import ValidateMode

TASKS = ("pick-place", "stack", "stack-flipped", "stack-walking", "coffee", "mug-cleanup",
         "kitchen")  # fmt: skip
ANNOTATORS = ("heuristic", "mimicgen")
# kitchen's episodes are 3.5 times coffee's (robosuite_tasks.md): fewer successes keep its
# six runs within a session's two cores
DEMOS = {"kitchen": 20}


def _source(task: str, args: argparse.Namespace) -> Path:
    path = args.work / f"{task}-source.hdf5"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        write_source_dataset(path, task, record_expert_demos(task, 1, 0), 0)
    return path


def _demos(task: str, args: argparse.Namespace) -> int:
    return min(DEMOS.get(task, args.num_demos), args.num_demos)


def run(task: str, annotator: str, mode: ValidateMode, args: argparse.Namespace) -> dict[str, Any]:
    """One generation run (or its kept record): its stats and, per rollout, what happened."""
    record_path = args.results / f"{task}-{annotator}-{mode.value}.json"
    if record_path.exists():
        return dict(json.loads(record_path.read_text()))
    out = args.work / f"{task}-{annotator}-{mode.value}"
    print(f"[{time.strftime('%H:%M:%S')}] {task}, {annotator}, --validate {mode}", flush=True)
    config = GenerateConfig(
        task=task, source=_source(task, args), out=out, num_demos=_demos(task, args),
        annotator=annotator, seed=0, validate_plans=mode,
    )  # fmt: skip
    stats = generate(config, resume=(out / "run.json").exists()).stats
    journal = [json.loads(line) for line in (out / "journal.jsonl").open()]
    record = {
        "successes": stats["successes"],
        "attempts": stats["attempts"],
        "invalid_plans": stats["invalid_plans"],
        "wall_s": stats["time_s"]["wall"],
        "rollouts": [
            {
                "success": r["success"],
                "refused": str(r["failure"] or "").startswith("invalid_plan"),
                "faults": r["extra"].get("validation", []),
                "scene_moved": r["extra"].get("scene_moved", []),
            }
            for r in journal
            if not str(r["failure"] or "").startswith("annotation")
        ],
    }
    args.results.mkdir(parents=True, exist_ok=True)
    record_path.write_text(json.dumps(record, indent=1))
    return record


def _share(part: int, whole: int) -> str:
    return f"{100 * part / whole:.0f}% ({part}/{whole})" if whole else "-"


def row(task: str, annotator: str, runs: dict[ValidateMode, dict[str, Any]]) -> str:
    """The cell's table row."""
    warned = runs[ValidateMode.WARN]["rollouts"]
    failed = [r for r in warned if not r["success"]]
    invalid = [r for r in failed if r["faults"]]
    moved = [r for r in failed if not r["faults"] and r["scene_moved"]]
    flagged = [r for r in warned if r["faults"]]
    wrong = [r for r in flagged if r["success"]]
    reject, off = runs[ValidateMode.REJECT], runs[ValidateMode.OFF]
    saved = 100 * reject["invalid_plans"] / reject["successes"] if reject["successes"] else 0.0
    per_success = [r["wall_s"] / r["successes"] if r["successes"] else float("nan")
                   for r in (off, reject)]  # fmt: skip
    return (
        f"| {task} | {annotator} | {off['successes']} | {len(failed)} | {len(invalid)} | "
        f"{len(moved)} | "
        f"{len(failed) - len(invalid) - len(moved)} | {_share(len(invalid), len(failed))} | "
        f"{_share(len(wrong), len(flagged))} | {saved:.0f} | {per_success[0]:.2f} | "
        f"{per_success[1]:.2f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--annotators", nargs="+", default=list(ANNOTATORS), choices=ANNOTATORS)
    parser.add_argument("--num-demos", type=int, default=50)
    parser.add_argument("--quick", action="store_true", help="stack, 3 demos")
    add_study_options(parser, "validation")
    args = parser.parse_args()
    out = study_paths(args, "validation")
    if args.quick:
        args.tasks, args.num_demos = ["stack"], 3
    start = time.perf_counter()
    rows = [
        row(task, annotator, {mode: run(task, annotator, mode, args) for mode in ValidateMode})
        for task in args.tasks
        for annotator in args.annotators
    ]
    lines = [
        "# The plan validator: what it catches, what it wrongly refuses"
        + (" (QUICK SMOKE RUN: not the study)" if args.quick else ""),
        "",
        *study_header("validation.py", sys.argv[1:], start),
        "",
        f"Per cell: {args.num_demos} successes (kitchen: {DEMOS['kitchen']}) from the "
        "scripted source demo of seed 0, run "
        "seed 0, three times: `--validate off`, `warn` and `reject`. Failed rollouts (in the "
        "`warn` run, which rolls every plan out) by cause: an invalid plan (the validator "
        "found fault with it), the scene moved (an object moved before the arm came near "
        "it), or neither (a miss the shapes cannot see, such as the wrong order). Recall: "
        "the failed rollouts the validator would have refused. False rejections: the plans it "
        "found fault with that succeeded. Rollouts saved: refused plans per 100 successes in "
        "the `reject` run. Wall time per success [s]: `off` against `reject`.",
        "",
        "| task | annotator | successes | failed rollouts | invalid plan | scene moved | neither "
        "| recall "
        "| false rejections | rollouts saved / 100 successes | s / success, off "
        "| s / success, reject |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
        *rows,
        "",
    ]
    write_table(out, lines)


if __name__ == "__main__":
    main()
