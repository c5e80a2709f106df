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

A second table says why an arm falls short, from ``--diagnosis-scenes`` rollouts of one
plan source per task on every arm (benchmarks/arm_diagnosis.py): which success criteria
stay unmet, the key pose the arm came least near to, how near, how close its joints were to
their limits there, and whether the open fingers landed on an object before a grasp.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from typing import Any

import numpy as np
from arm_diagnosis import FIRST_SCENE, diagnose
from provenance import add_study_options, study_header, study_paths, write_table

from demoforge.data.sources import record_expert_demos, write_source_dataset
from demoforge.envs.robosuite_tasks.arms import ARMS
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate

TASKS = ("coffee", "mug-cleanup", "kitchen")
# Attempts per cell, at most: kitchen's episodes are 3.5 times coffee's (robosuite_tasks.md)
MAX_ATTEMPTS = {"coffee": 100, "mug-cleanup": 100, "kitchen": 50}
MISS_MM = 5.0  # a key pose the arm came this much less near to than the Panda is missed
# What the readings under the "why" table call a finding
HELD_MM = 20.0  # [mm] a key pose the tool gets no nearer to is not held
NEAR_LIMIT_RAD = 0.2  # [rad] a joint this near its limit is at it
LOST_MM = 50.0  # [mm] a grasped object this much further than the Panda's has left the grip
TURNED_DEG = 20.0  # [°] an object turning this much more than in the Panda's grip
ANNOTATORS = ("heuristic", "mimicgen")


def cell(task: str, arm: str, annotator: str, args: argparse.Namespace) -> dict[str, Any] | None:
    """Generate (or resume) one cell and keep its record (``None``: not made yet, and
    ``--only-recorded``)."""
    record_path = args.results / f"{task}-{arm}-{annotator}.json"
    if record_path.exists():
        return dict(json.loads(record_path.read_text()))
    if args.only_recorded:
        return None
    source = args.results / f"{task}-source.hdf5"
    if not source.exists():
        source.parent.mkdir(parents=True, exist_ok=True)
        write_source_dataset(source, task, record_expert_demos(task, 1, 0), 0)
    out = args.work / f"{task}-{arm}-{annotator}"
    print(f"[{time.strftime('%H:%M:%S')}] {task} on {arm}, {annotator}", flush=True)
    config = GenerateConfig(
        task=task, source=source, out=out, num_demos=args.num_demos, annotator=annotator,
        robot_arm=arm, max_attempts=_cap(task, args),
    )  # fmt: skip
    result = generate(config, resume=(out / "run.json").exists())
    stats = result.stats
    kept = {
        "successes": stats["successes"],
        "attempts": stats["attempts"],
        "failures": stats["failures"],
        "wall_s": stats["time_s"]["wall"],
        "max_attempts": _cap(task, args),
    }
    record_path.write_text(json.dumps(kept, indent=1))
    return kept


def diagnosis(task: str, arm: str, args: argparse.Namespace) -> dict[str, Any] | None:
    """Diagnose (or read the kept diagnosis of) the Panda plan source on ``arm``."""
    record_path = args.results / f"diagnosis-{task}-{arm}.json"
    if record_path.exists():
        return dict(json.loads(record_path.read_text()))
    if args.only_recorded:
        return None
    print(f"[{time.strftime('%H:%M:%S')}] diagnosis: {task} on {arm}", flush=True)
    record = diagnose(task, arm, args.diagnosis_scenes)
    record_path.write_text(json.dumps(record, indent=1))
    return record


def _median(values: list[float]) -> float | None:
    finite = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.median(finite)) if finite else None


def _failed_or_all(record: dict[str, Any]) -> list[dict[str, Any]]:
    return [r for r in record["rollouts"] if not r["success"]] or record["rollouts"]


def _at_key(rollouts: list[dict[str, Any]], k: int, field: str) -> float | None:
    return _median([r["keys"][k][field] for r in rollouts])


def _key_poses(record: dict[str, Any], panda: dict[str, Any]) -> tuple[int | None, int]:
    """The first key pose the arm missed, and the one it came least near to.

    Missed: came more than ``MISS_MM`` less near to it than the Panda did. Over the arm's
    failed rollouts (or all of them, if none failed).
    """
    rollouts = _failed_or_all(record)
    nearest = [_at_key(rollouts, k, "closest_mm") for k in range(len(record["key_poses"]))]
    missed = next(
        (k for k, mine in enumerate(nearest)
         if k and mine is not None
         and (theirs := _at_key(panda["rollouts"], k, "closest_mm")) is not None
         and mine > theirs + MISS_MM),
        None,
    )  # fmt: skip
    return missed, int(np.argmax([-1.0 if n is None else n for n in nearest]))


def _number(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _slip(mine: list[dict[str, Any]], theirs: list[dict[str, Any]]) -> tuple[int, ...]:
    """The grasp key poses, the one where the object slipped most beyond the Panda's first."""

    def excess(k: int) -> float:
        arm, panda = _at_key(mine, k, "slip_deg"), _at_key(theirs, k, "slip_deg")
        return (arm or 0.0) - (panda or 0.0)

    grasps = [k for k in range(len(mine[0]["keys"]))
              if any(r["keys"][k]["slip_deg"] is not None for r in mine)]  # fmt: skip
    return tuple(sorted(grasps, key=excess, reverse=True))


def diagnosis_rows(record: dict[str, Any], panda: dict[str, Any]) -> tuple[str, str]:
    """The arm's row of the "why" table, and its one-sentence reading."""
    rollouts, failed = record["rollouts"], [r for r in record["rollouts"] if not r["success"]]
    mine, theirs = _failed_or_all(record), panda["rollouts"]
    unmet = Counter(name for r in failed for name in r["unmet"])
    missed, worst = _key_poses(record, panda)
    joints = Counter(
        r["keys"][worst]["limit_joint"] for r in mine if r["keys"][worst]["limit_joint"]
    )
    joint = joints.most_common(1)[0][0] if joints else "-"
    early = sum(any(key["early_contact"] for key in r["keys"]) for r in failed)
    slips = _slip(mine, theirs)

    def near(k: int | None) -> str:
        if k is None:
            return "none"
        return (f"{record['key_poses'][k]}: {_number(_at_key(mine, k, 'closest_mm'), 0)} "
                f"({_number(_at_key(theirs, k, 'closest_mm'), 0)})")  # fmt: skip

    margin = (_number(_at_key(mine, worst, "joint_margin"), 2),
              _number(_at_key(theirs, worst, "joint_margin"), 2))  # fmt: skip
    sigma = (_number(_at_key(mine, worst, "sigma_min"), 2),
             _number(_at_key(theirs, worst, "sigma_min"), 2))  # fmt: skip
    grip = "-"
    if slips:
        k = slips[0]
        grip = (f"{record['key_poses'][k]}: {_number(_at_key(mine, k, 'slip_deg'), 0)}° "
                f"{_number(_at_key(mine, k, 'slip_mm'), 0)} mm "
                f"({_number(_at_key(theirs, k, 'slip_deg'), 0)}° "
                f"{_number(_at_key(theirs, k, 'slip_mm'), 0)} mm)")  # fmt: skip
    row = (
        f"| {record['task']} | {record['arm']} | {len(rollouts) - len(failed)}/{len(rollouts)} | "
        + (", ".join(f"{name} {n}" for name, n in unmet.items()) or "-")
        + f" | {near(missed)} | {near(worst)} | {joint} {margin[0]} ({margin[1]}) | "
        f"{sigma[0]} ({sigma[1]}) | {grip} | {early}/{len(failed)} |"
    )
    findings = []
    closest = _at_key(mine, worst, "closest_mm")
    if closest is not None and closest > HELD_MM:
        limit = _at_key(mine, worst, "joint_margin")
        panda_closest = _at_key(theirs, worst, "closest_mm")
        findings.append(
            f"it cannot hold key pose {record['key_poses'][worst]!r}: the tool gets no nearer "
            f"than {closest:.0f} mm ("
            + (f"the Panda {panda_closest:.0f}" if panda_closest is not None
               else "the Panda's rollouts were solved before it")
            + ")"
            + (f", with {joint} {limit:.2f} rad from its limit" if limit is not None
               and limit < NEAR_LIMIT_RAD else "")
        )  # fmt: skip
    if early:
        findings.append(
            f"the open fingers landed on the object of a grasp in {early} of {len(failed)} failures"
        )
    if slips:
        k = slips[0]
        turned, shifted = _at_key(mine, k, "slip_deg"), _at_key(mine, k, "slip_mm")
        panda_turned = _at_key(theirs, k, "slip_deg") or 0.0
        panda_shifted = _at_key(theirs, k, "slip_mm") or 0.0
        if shifted is not None and shifted > panda_shifted + LOST_MM:
            findings.append(f"the object of {record['key_poses'][k]!r} leaves the grip "
                            f"({shifted:.0f} mm from where the grasp had it)")  # fmt: skip
        elif turned is not None and turned > panda_turned + TURNED_DEG:
            findings.append(f"the object of {record['key_poses'][k]!r} turns {turned:.0f}° in "
                            f"the grip (the Panda's {panda_turned:.0f}°)")  # fmt: skip
    reading = (
        f"{record['arm']} on {record['task']}: {len(failed)} of {len(rollouts)} rollouts failed"
        + (f" ({', '.join(f'{name} unmet in {n}' for name, n in unmet.items())})" if failed
           else "")
        + (f"; the first key pose it missed is {near(missed)} mm at best (the Panda's in "
           "brackets)" if missed is not None else "; it missed no key pose")
        + ("; " + "; ".join(findings) if findings else
           "; none of the measures above tells it from the Panda")
        + "."
    )  # fmt: skip
    return row, reading


def _cap(task: str, args: argparse.Namespace) -> int:
    return int(args.max_attempts or MAX_ATTEMPTS[task])


def _rate(record: dict[str, Any] | None) -> float | None:
    if record is None or not record["attempts"]:
        return None
    return float(record["successes"] / record["attempts"])


def _shown(record: dict[str, Any] | None) -> str:
    rate = _rate(record)
    if record is None or rate is None:
        return "pending" if record is None else "-"
    return f"{100 * rate:.0f}% ({record['successes']}/{record['attempts']})"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--arms", nargs="+", default=list(ARMS), choices=ARMS)
    parser.add_argument("--num-demos", type=int, default=50)
    parser.add_argument(
        "--max-attempts", type=int, help=f"attempts per cell, at most (default: {MAX_ATTEMPTS})"
    )
    parser.add_argument(
        "--diagnosis-scenes", type=int, default=10, help="rollouts per arm for the 'why' table"
    )
    parser.add_argument("--quick", action="store_true", help="coffee, 2 arms, 2 demos")
    parser.add_argument(
        "--only-recorded", action="store_true",
        help="make nothing: the table of the records there are, the rest 'pending'",
    )  # fmt: skip
    add_study_options(parser, "arms")
    args = parser.parse_args()
    out = study_paths(args, "arms")
    if args.quick:
        args.tasks, args.arms, args.num_demos, args.max_attempts, args.diagnosis_scenes = (
            ["coffee"],
            ["Panda", "UR5e"],
            2,
            6,
            1,
        )
    start = time.perf_counter()
    records = {
        (task, arm, annotator): cell(task, arm, annotator, args)
        for task in args.tasks
        for arm in dict.fromkeys(["Panda", *args.arms])
        for annotator in ANNOTATORS
    }
    lines = [
        "# One demo, many robots" + (" (QUICK SMOKE RUN: not the study)" if args.quick else ""),
        "",
        *study_header("arms.py", sys.argv[1:], start),
        "",
        f"Source: the scripted Panda demo of seed 0 of each task (d0). Per cell: up to "
        f"{args.num_demos} successes in at most "
        + ", ".join(f"{_cap(task, args)} attempts ({task})" for task in args.tasks)
        + ", run seed 0; "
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
            causes = (", ".join(f"{k} {v}" for k, v in ours["failures"].items()) or "-"
                      if ours is not None else "pending")  # fmt: skip
            lines.append(f"| {task} | {arm} | {_shown(ours)} | {_shown(theirs)} | {ratio} | "
                         f"{causes} |")  # fmt: skip
    arms = list(dict.fromkeys(["Panda", *args.arms]))
    diagnoses = {(task, arm): diagnosis(task, arm, args) for task in args.tasks for arm in arms}
    lines += [
        "",
        "## Why an arm falls short",
        "",
        "The same plan source on every arm, in the scenes of seeds "
        f"{FIRST_SCENE}..{FIRST_SCENE + args.diagnosis_scenes - 1} "
        "(`benchmarks/arm_diagnosis.py`): the heuristic annotation of the Panda demo, placed "
        "by the geometric rules, run open loop. Unmet: the success criteria a failed rollout left "
        "unmet. Then, over the failed rollouts (all, if none failed), each a median, the "
        "Panda's in brackets: the first key pose the tool came more than "
        f"{MISS_MM:g} mm less near to than the Panda's did, and the worst key pose (the one "
        "it came least near to), each with its closest approach [mm]; at the worst, the joint "
        "nearest its limit and its margin [rad], and the smallest singular value of the grip "
        "site's translational Jacobian [m/rad] (near 0: a singular arm); slip in the grip: of "
        "the grasps, the one whose object turned most beyond the Panda's in the tool frame while "
        "held, with that turn [°] and shift [mm] (a pushed lid or a pulled drawer turns in any "
        "hand; a carried mug should not). "
        "Early contact: failed rollouts in which the open fingers touched the object of a "
        "grasp before the close command.",
        "",
        "| task | arm | solved | unmet | first missed key pose [mm] | worst key pose [mm] "
        "| nearest joint limit [rad] | σ_min [m/rad] | slip in the grip | early contact |",
        "| --- | --- | ---: | --- | --- | --- | --- | ---: | --- | ---: |",
    ]
    readings = []
    for task in args.tasks:
        panda = _rate(records[task, "Panda", "heuristic"])
        for arm in arms:
            mine, theirs = diagnoses[task, arm], diagnoses[task, "Panda"]
            if mine is None or theirs is None:
                lines.append(f"| {task} | {arm} | pending |" + " |" * 7)
                continue
            row, reading = diagnosis_rows(mine, theirs)
            lines.append(row)
            rate = _rate(records[task, arm, "heuristic"])
            if rate is not None and panda and rate < 0.8 * panda:
                readings.append(f"- {reading}")
    if readings:
        lines += ["", "Arms below 80% of the Panda's rate, read from the table:", "", *readings]
    lines += [
        "",
        "MimicGen published cross-robot generation (Panda source demos onto Sawyer, IIWA and "
        "UR5e) for Square and Threading only (its Appendix F and its `robot` datasets); it has "
        "no cross-robot figure for coffee, mug cleanup or kitchen, nor for Kinova3 or Jaco, so "
        "none stands beside these rows.",
        "",
    ]
    write_table(out, lines)


if __name__ == "__main__":
    main()
