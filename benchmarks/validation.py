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
import math
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from provenance import add_study_options, study_header, study_paths, write_table

from demoforge.data.sources import record_expert_demos, write_source_dataset
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate
from demoforge.retarget.validate import ValidateMode

TASKS = ("pick-place", "stack", "stack-flipped", "stack-walking", "coffee", "mug-cleanup",
         "kitchen")  # fmt: skip
ANNOTATORS = ("heuristic", "mimicgen")


def _source(task: str, args: argparse.Namespace) -> Path:
    path = args.work / f"{task}-source.hdf5"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        write_source_dataset(path, task, record_expert_demos(task, 1, 0), 0)
    return path


def run(
    task: str, annotator: str, mode: ValidateMode, args: argparse.Namespace
) -> dict[str, Any] | None:
    """One generation run (or its kept record): its stats and, per rollout, what happened
    (``None``: not made yet, and ``--only-recorded``)."""
    record_path = args.results / f"{task}-{annotator}-{mode.value}.json"
    out = args.work / f"{task}-{annotator}-{mode.value}"
    if record_path.exists():
        return dict(json.loads(record_path.read_text()))
    if args.only_recorded:
        return None
    print(f"[{time.strftime('%H:%M:%S')}] {task}, {annotator}, --validate {mode}", flush=True)
    config = GenerateConfig(
        task=task, source=_source(task, args), out=out, num_demos=args.num_demos,
        annotator=annotator, seed=0, validate_plans=mode, max_attempts=args.max_attempts,
    )  # fmt: skip
    stats = generate(config, resume=(out / "run.json").exists()).stats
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
                "plan_s": r["plan_s"],  # the validator's time is in it
                "sim_s": r["sim_s"],  # the reset's and the rollout's (a refused plan's: reset)
            }
            for r in _rollouts(out)
        ],
    }
    args.results.mkdir(parents=True, exist_ok=True)
    record_path.write_text(json.dumps(record, indent=1))
    return record


def _rollouts(out: Path) -> list[dict[str, Any]]:
    """The run's journaled attempts that got as far as a plan."""
    journal = [json.loads(line) for line in (out / "journal.jsonl").open()]
    return [r for r in journal if not str(r["failure"] or "").startswith("annotation")]


def _share(part: int, whole: int) -> str:
    return f"{100 * part / whole:.0f}% ({part}/{whole})" if whole else "-"


# What a fault's text says it is (retarget/validate.py's wording), in the order they are told
FAULT_KINDS = {
    "push it": "open fingers push a put-down object",
    "the carried": "carried object into another",
    "the fingers sink": "fingers into an object",
    "below the table": "fingertips through the table",
    "unreachable": "goal out of reach",
}


def fault_kind(fault: str) -> str:
    """The kind of a journaled fault (its text)."""
    return next((kind for key, kind in FAULT_KINDS.items() if key in fault), "other")


def figures(runs: dict[ValidateMode, dict[str, Any]]) -> dict[str, Any]:
    """One cell's counts: failed rollouts by cause, flagged plans, the refusals' savings."""
    warned = runs[ValidateMode.WARN]["rollouts"]
    failed = [r for r in warned if not r["success"]]
    flagged = [r for r in warned if r["faults"]]
    reject, off = runs[ValidateMode.REJECT], runs[ValidateMode.OFF]
    return {
        **_times(warned, off["rollouts"], reject["rollouts"]),
        "successes": off["successes"],
        "failed": len(failed),
        "invalid": sum(bool(r["faults"]) for r in failed),
        "moved": sum(not r["faults"] and bool(r["scene_moved"]) for r in failed),
        "flagged": len(flagged),
        "wrong": sum(r["success"] for r in flagged),
        "kinds": Counter(fault_kind(f) for r in failed for f in r["faults"]),
        "saved": 100 * reject["invalid_plans"] / reject["successes"] if reject["successes"] else 0,
        "off_per_success": off["wall_s"] / off["successes"] if off["successes"] else math.nan,
    }


def _times(warned: list[dict[str, Any]], off: list[dict[str, Any]],
           reject: list[dict[str, Any]]) -> dict[str, float]:  # fmt: skip
    """The validator's seconds per plan, and time per success with ``reject`` over ``off``.

    The ratio is the ``warn`` run's own times (one run, one load): every plan checked and
    rolled out, so with ``reject`` a flagged plan costs its reset, not its rollout.
    """
    check_s = np.mean([r["plan_s"] for r in warned]) - np.mean([r["plan_s"] for r in off])
    resets = [r["sim_s"] for r in reject if r["refused"]]
    reset_s = float(np.mean(resets)) if resets else 0.0
    planning = sum(r["plan_s"] for r in warned)
    without = planning - len(warned) * check_s + sum(r["sim_s"] for r in warned)
    refusing = planning + sum(reset_s if r["faults"] else r["sim_s"] for r in warned)
    return {"check_s": float(check_s), "ratio": refusing / without if without else math.nan}


def row(task: str, annotator: str, cell: dict[str, Any] | None) -> str:
    """The cell's row of the main table."""
    if cell is None:
        return f"| {task} | {annotator} | pending |" + " |" * 10
    neither = cell["failed"] - cell["invalid"] - cell["moved"]
    return (
        f"| {task} | {annotator} | {cell['successes']} | {cell['failed']} | {cell['invalid']} | "
        f"{cell['moved']} | {neither} | {_share(cell['invalid'], cell['failed'])} | "
        f"{_share(cell['wrong'], cell['flagged'])} | {cell['saved']:.0f} | "
        f"{cell['off_per_success']:.2f} | {1000 * cell['check_s']:.0f} | {cell['ratio']:.2f} |"
    )


def pending(cells: dict[tuple[str, str], Any], done: dict[tuple[str, str], Any]) -> list[str]:
    """A line naming the cells not made yet, if any."""
    missing = [f"{task} {annotator}" for task, annotator in cells if (task, annotator) not in done]
    return [f"Pending (not made yet): {', '.join(missing)}."] if missing else []


def verdicts(cells: dict[tuple[str, str], dict[str, Any]]) -> list[str]:
    """What the table says of the issue's bars: false rejections, MimicGen's stack recall."""
    shares = {key: c["wrong"] / c["flagged"] for key, c in cells.items() if c["flagged"]}
    worst = max(shares, key=lambda key: shares[key], default=None)
    flagged = sum(c["flagged"] for c in cells.values())
    if worst is None or not shares[worst]:
        said = f"none of the {flagged} flagged plans succeeded when rolled out, in any cell."
    else:
        share = shares[worst]
        said = (f"at most {100 * share:.1f}% of the flagged plans of a cell ({worst[0]}, "
                f"{worst[1]}): " + ("within" if share <= 0.02 else "above") + " 2%.")  # fmt: skip
    lines = ["False rejections: " + said]
    stack = cells.get(("stack", "mimicgen"))
    if stack and stack["failed"]:
        recall = stack["invalid"] / stack["failed"]
        kinds = ", ".join(f"{kind} {n}" for kind, n in stack["kinds"].most_common())
        lines.append(
            f"MimicGen on stack: {100 * recall:.0f}% of its failed rollouts caught before the "
            f"rollout ({stack['invalid']}/{stack['failed']}; "
            + ("at least half" if recall >= 0.5 else "less than half")
            + f"). What was found in them: {kinds}."
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--annotators", nargs="+", default=list(ANNOTATORS), choices=ANNOTATORS)
    parser.add_argument("--num-demos", type=int, default=50)
    parser.add_argument(
        "--max-attempts", type=int, default=150,
        help="attempts a run, at most (MimicGen's stack-flipped and stack-walking succeed 1 in 6)",
    )  # fmt: skip
    parser.add_argument("--quick", action="store_true", help="stack, 3 demos")
    parser.add_argument(
        "--only-recorded", action="store_true",
        help="make nothing: the table of the records there are, the rest 'pending'",
    )  # fmt: skip
    add_study_options(parser, "validation")
    args = parser.parse_args()
    out = study_paths(args, "validation")
    if args.quick:
        args.tasks, args.num_demos = ["stack"], 3
    start = time.perf_counter()
    made = {
        (task, annotator): {mode: run(task, annotator, mode, args) for mode in ValidateMode}
        for task in args.tasks
        for annotator in args.annotators
    }
    cells = {key: figures(runs) if None not in runs.values() else None  # type: ignore[arg-type]
             for key, runs in made.items()}  # fmt: skip
    done = {key: cell for key, cell in cells.items() if cell is not None}
    kinds = list(FAULT_KINDS.values())
    lines = [
        "# The plan validator: what it catches, what it wrongly refuses"
        + (" (QUICK SMOKE RUN: not the study)" if args.quick else ""),
        "",
        *study_header("validation.py", sys.argv[1:], start),
        "",
        f"Per cell: {args.num_demos} successes in at most {args.max_attempts} attempts, from "
        "the scripted source demo of seed 0, run "
        "seed 0, three times: `--validate off`, `warn` and `reject`. Failed rollouts (in the "
        "`warn` run, which rolls every plan out) by cause: an invalid plan (the validator "
        "found fault with it), the scene moved (an object moved before the arm came near "
        "it), or neither (a miss the shapes cannot see, such as the wrong order). Only the "
        "first a check before the rollout can catch: a scene that moves does so after the "
        "plan is made, and a semantic miss is a sound motion toward the wrong goal. Recall: "
        "the failed rollouts the validator would have refused. False rejections: the plans it "
        "found fault with that succeeded. Rollouts saved: refused plans per 100 successes in "
        "the `reject` run. Wall time per success [s] of the `off` run (it shared the two "
        "cores with other studies: a rough figure); the validator's time per plan [ms], the "
        "`warn` run's planning time over the `off` run's; and time per success with `reject` "
        "over `off`, from the `warn` run's own times (a refused plan costs its reset, not its "
        "rollout).",
        "",
        "| task | annotator | successes | failed rollouts | invalid plan | scene moved | neither "
        "| recall "
        "| false rejections | rollouts saved / 100 successes | s / success, off "
        "| validator ms / plan | time / success, reject ÷ off |",
        "| --- | --- |" + " ---: |" * 11,
        *(row(task, annotator, cell) for (task, annotator), cell in cells.items()),
        "",
        *verdicts(done),
        *pending(cells, done),
        "",
        "## What the validator found in the failed rollouts",
        "",
        "Per cell, the faults of the failed rollouts of the `warn` run, by kind (a plan can "
        "have several kinds).",
        "",
        "| task | annotator | " + " | ".join(kinds) + " |",
        "| --- | --- | " + " | ".join("---:" for _ in kinds) + " |",
        *(
            f"| {task} | {annotator} | " + " | ".join(str(cell["kinds"][k]) for k in kinds) + " |"
            for (task, annotator), cell in done.items()
        ),  # fmt: skip
        "",
    ]
    write_table(out, lines)


if __name__ == "__main__":
    main()
