"""Data-generation success rates on the block tasks, beside the paper's Table I.

Run from the repository root:

    .venv/bin/python benchmarks/generation_rates.py               # full study (~15-30 min)
    .venv/bin/python benchmarks/generation_rates.py --quick       # smoke run (5 demos)

Writes a markdown report (default ``benchmarks/results/generation.md``).

For every task one source demo is recorded with the scripted expert (as ``demoforge
record`` does) in the scene of seed 0; for ``pick-place`` a second source is recorded in
the first scene (seed >= 1) whose goal floats above the table, to show what the source's
kind of goal does to generation (a table-goal demo releases the block at table height; an
episode ends at the first solved step, so a block carried through an air goal counts
before that release). Each source is then
given to ``generate`` once per annotator (heuristic + bandit, and the two baselines
``mimicgen`` and ``oneactplay``), with the same run seed, one worker, until
``--num-demos`` successes. Every number in the report is read from the runs' ``stats.json``
and journals; nothing is hard-coded except the paper's Table I figures.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import shlex
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import demoforge
from demoforge.data.sources import record_expert_demos, write_source_dataset
from demoforge.envs import make_env
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate
from demoforge.generate.store import RunStore
from demoforge.llm.config import LLMConfig

TASKS = ["pick-place", "stack", "stack-flipped", "stack-walking"]
ANNOTATORS = ["heuristic", "mimicgen", "oneactplay"]
ALL_ANNOTATORS = ["llm", *ANNOTATORS]  # llm: the paper's method, needs --llm (and a key)
LLM: LLMConfig | None = None  # set from --llm / --llm-base-url
AIR_GOAL_Z = 0.03  # [m] a goal region centre above this is "in the air" (table goals: 0.02)
RUN_SEED = 0

# Table I of the paper (%): No RL, Best Annotation, Total, Baseline. None = not reported.
PAPER: dict[str, tuple[float, float, float, float | None]] = {
    "pick-place": (65.0, 92.0, 84.5, 81.7),
    "stack": (34.0, 89.0, 79.1, 80.0),
    "stack-flipped": (14.0, 58.0, 40.9, None),
}


@dataclass(frozen=True)
class Source:
    """One recorded source demo: its task, scene seed, file and why it was chosen."""

    task: str
    seed: int
    path: Path
    note: str
    goal_z: float
    flipped: bool | None


@dataclass
class Row:
    """One generate run and what it achieved."""

    source: Source
    annotator: str
    stats: dict[str, Any]
    annotations: int
    wall_s: float
    complete: bool
    planning_failures: int
    breakdown: dict[str, tuple[int, int]]  # scene kind -> (successes, attempts)


def scene_info(task: str, seed: int) -> tuple[float, bool | None]:
    """Goal-region height [m] and (stack-flipped) the flip of the scene of ``seed``."""
    env = make_env(task)
    try:
        env.reset(seed)
        goal_z = float(env.scene.object_poses["goal_region"].position[2])
        flipped = env.scene.params.get("flipped")
        return goal_z, None if flipped is None else bool(flipped)
    finally:
        env.close()


def first_air_goal_seed(task: str, start: int = 1, limit: int = 1000) -> int:
    """The first scene seed >= ``start`` whose goal region is above ``AIR_GOAL_Z``."""
    env = make_env(task)
    try:
        for seed in range(start, start + limit):
            env.reset(seed)
            if env.scene.object_poses["goal_region"].position[2] > AIR_GOAL_Z:
                return seed
    finally:
        env.close()
    raise RuntimeError(f"no {task} scene with an air goal among seeds {start}..{start + limit}")


def record_source(task: str, seed: int, work: Path, note: str, reuse: bool) -> Source:
    """Record one scripted-expert demo in the scene of ``seed`` into its own dataset.

    With ``reuse``, a source already in ``work`` is kept (a resumed run checks its
    annotations against it).
    """
    path = work / "sources" / f"{task}_seed{seed}.hdf5"
    path.parent.mkdir(parents=True, exist_ok=True)
    if not (reuse and path.exists()):
        demos = list(record_expert_demos(task, 1, seed))
        if not demos[0].success:
            raise RuntimeError(f"the scripted {task} demo of seed {seed} failed; pick another")
        write_source_dataset(path, task, demos, seed)
    goal_z, flipped = scene_info(task, seed)
    return Source(task, seed, path, note, goal_z, flipped)


def scene_kind(task: str) -> Callable[[Any], str] | None:
    """How to split a task's attempts by scene (None: no split worth showing)."""
    if task == "pick-place":
        return lambda scene: (
            "air goal"
            if scene.object_poses["goal_region"].position[2] > AIR_GOAL_Z
            else "table goal"
        )
    if task == "stack-flipped":
        return lambda scene: "flipped" if scene.params.get("flipped") else "usual order"
    return None


def breakdown(task: str, store: RunStore) -> dict[str, tuple[int, int]]:
    """(successes, attempts) per scene kind, from the journal's scene seeds."""
    kind_of = scene_kind(task)
    if kind_of is None:
        return {}
    env = make_env(task)
    table: dict[str, list[int]] = {}
    try:
        for record in store.records():
            env.reset(record.scene_seed)
            cell = table.setdefault(kind_of(env.scene), [0, 0])
            cell[0] += int(record.success)
            cell[1] += 1
    finally:
        env.close()
    return {k: (v[0], v[1]) for k, v in sorted(table.items())}


def run_one(source: Source, annotator: str, num_demos: int, work: Path, resume: bool) -> Row:
    """One ``generate`` run from ``source`` with ``annotator`` (continued, with ``resume``).

    Wall seconds are the run's own (``stats.json``, earlier sessions of a resumed run
    included).
    """
    out = work / "runs" / f"{source.task}_seed{source.seed}_{annotator}"
    config = GenerateConfig(
        task=source.task,
        source=source.path,
        out=out,
        num_demos=num_demos,
        annotator=annotator,
        workers=1,
        seed=RUN_SEED,
        llm=LLM if annotator == "llm" else None,
    )
    result = generate(config, resume=resume and (out / "run.json").exists())
    store = result.store
    records = store.records()
    annotations = len(list(store.annotations_dir.glob("*.json")))
    planning = sum(1 for r in records if (r.failure or "").startswith("planning"))
    stats = json.loads(store.stats_path.read_text())
    return Row(
        source,
        annotator,
        stats,
        annotations,
        float(stats["time_s"]["wall"]),
        result.complete,
        planning,
        breakdown(source.task, store),
    )


def pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}%"


def frac(successes: int, attempts: int) -> str:
    return f"{successes}/{attempts} ({pct(successes / attempts if attempts else None)})"


def rate(cell: tuple[int, int] | None) -> float | None:
    return cell[0] / cell[1] if cell and cell[1] else None


BANDIT_ANNOTATORS = ("llm", "heuristic")  # make annotations and optimise them


def first_try_cell(row: Row) -> str:
    if row.annotator not in BANDIT_ANNOTATORS:
        return "n/a"
    ft = row.stats["first_try"]
    return frac(ft["successes"], ft["attempts"])


def best_cell(row: Row) -> str:
    if row.annotator == "mimicgen":
        return "n/a"
    if row.annotator == "oneactplay":
        return f"{pct(row.stats['success_rate'])} (= total)"
    best = row.stats["best_annotation"]
    if best is None:
        return "none (no arm)"
    return frac(best["successes"], best["attempts"])


def paper_cells(task: str, annotator: str) -> str:
    """Table I beside the row: all four figures on heuristic rows, Baseline on baseline rows."""
    if task not in PAPER:
        return "— | — | — | —"
    no_rl, best, total, baseline = PAPER[task]
    base = "N/A" if baseline is None else f"{baseline}%"
    if annotator in BANDIT_ANNOTATORS:
        return f"{no_rl}% | {best}% | {total}% | {base}"
    return f"— | — | — | {base}"


def source_label(source: Source) -> str:
    where = "air goal" if source.goal_z > AIR_GOAL_Z else "table goal"
    extra = ""
    if source.flipped is not None:
        extra = ", flipped" if source.flipped else ", usual order"
    return f"{source.seed} ({where}, z={100 * source.goal_z:.1f} cm{extra})"


def code_version() -> str:
    """Where the imported demoforge comes from, and its git commit if it is in a checkout."""
    package = Path(demoforge.__file__).resolve().parent
    where = f"demoforge {demoforge.__version__}"
    try:
        sha = subprocess.run(
            ["git", "-C", str(package), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(package), "status", "--porcelain", "--untracked-files=no", "--", "."],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return where + " (not a git checkout)"
    state = " with uncommitted changes to tracked files" if dirty else " (tracked files clean)"
    return where + f", commit {sha}" + state


def the_command() -> str:
    shown = []  # the work dir is this machine's; leave it out of the published command
    skip = False
    for arg in sys.argv[1:]:
        if skip:
            skip = False
            continue
        if arg == "--work-dir":
            skip = True
            continue
        shown.append(arg)
    return f"python benchmarks/generation_rates.py {shlex.join(shown)}".strip()


def render(rows: list[Row], sources: list[Source], args: argparse.Namespace, total_s: float) -> str:
    date = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# Data-generation success rates (block tasks) vs. the paper's Table I",
        "",
        f"Command: `{the_command()}`  ",
        f"Date: {date}; {platform.machine()}, Python {platform.python_version()}; "
        f"{code_version()}; generation wall time {total_s / 60:.1f} min (sum of the runs)."
        + (
            " Finished runs were reused from `--work-dir` (`--resume`); every figure is read "
            "from their journals and `stats.json`."
            if args.resume
            else ""
        ),
        "",
        f"Each run is `generate --num-demos {args.num_demos} --seed {RUN_SEED} --workers 1` "
        "from ONE scripted-expert source demo (recorded as `demoforge record --num 1 --seed S`). "
        "The heuristic annotator (no LLM, optimised by the bandit) stands in for the paper's "
        "LLM annotator; `mimicgen` and `oneactplay` are the baselines, driven by the hand spec "
        "of each task (`TaskSpec.hand_spec`, `envs/hand_specs.py`). Runs share the run seed, so "
        "attempt *i* of every run of a task is in the same new scene.",
        "",
        "Columns: *attempts*: rollouts until the target; *total*: successes / attempts (the "
        "paper's Total, or Baseline on baseline rows); *first try*: first rollouts of new "
        "annotations (the paper's No RL; the baselines make no new annotations); *best "
        "annotation*: successes / attempts of the arm with the highest posterior mean at the "
        "end, its first try included (One ACT Play has one fixed annotation, so it equals "
        "total); *annotations*: annotations made. Paper columns: Table I's No RL / Best "
        "Annotation / Total / Baseline. Table I has one Baseline figure per block task; the "
        "paper takes these tasks and their demo from One ACT Play, so it is presumably One "
        "ACT Play's rate, shown beside both of our baselines. Wall seconds are indicative only "
        "(a shared 2-core machine; other jobs ran at the same time).",
        "",
        "| task | source seed | annotator | attempts | total | first try (No RL) "
        "| best annotation | annotations | wall s | paper No RL | paper Best | paper Total "
        "| paper Baseline |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in rows:
        s = row.stats
        attempts = f"{s['attempts']}" + ("" if row.complete else " (attempt limit hit)")
        lines.append(
            f"| {row.source.task} | {source_label(row.source)} | {row.annotator} | {attempts} | "
            f"{frac(s['successes'], s['attempts'])} | {first_try_cell(row)} | {best_cell(row)} | "
            f"{row.annotations} | {row.wall_s:.0f} | "
            f"{paper_cells(row.source.task, row.annotator)} |"
        )
    if any(r.breakdown for r in rows):
        lines += [
            "",
            "Success by kind of new scene, same runs (pick-place: goal on the table or in the "
            "air; stack-flipped: usual or flipped stacking order):",
            "",
            "| task | source seed | annotator | by scene kind |",
            "| --- | --- | --- | --- |",
        ]
        for row in rows:
            if row.breakdown:
                kinds = "; ".join(f"{k}: {frac(*v)}" for k, v in row.breakdown.items())
                lines.append(
                    f"| {row.source.task} | {row.source.seed} | {row.annotator} | {kinds} |"
                )
    planning = [r for r in rows if r.planning_failures]
    if planning:
        lines += [
            "",
            "Attempts that failed in planning (no rollout): "
            + ", ".join(
                f"{r.source.task} seed {r.source.seed} {r.annotator}: {r.planning_failures}"
                for r in planning
            )
            + ".",
        ]
    lines += ["", "## Reading the table", "", *reading(rows)]
    lines += [
        "",
        "Sources: " + "; ".join(f"{s.task} seed {s.seed}: {s.note}" for s in sources) + ".",
    ]
    return "\n".join(lines) + "\n"


def _get(rows: list[Row], task: str, annotator: str, seed: int | None = None) -> Row | None:
    for row in rows:
        if row.source.task == task and row.annotator == annotator:
            if seed is None or row.source.seed == seed:
                return row
    return None


def _cmp(ours: float, paper: float) -> str:
    diff = 100 * ours - paper
    if abs(diff) < 0.05:
        return f"{100 * ours:.1f}% vs {paper}% (equal)"
    word = "above" if diff > 0 else "below"
    return f"{100 * ours:.1f}% vs {paper}% ({abs(diff):.1f} points {word})"


def _vs_paper(rows: list[Row]) -> list[str]:
    out = []
    for task, (no_rl, best, total, baseline) in PAPER.items():
        for row in [r for r in rows if r.source.task == task and r.annotator == "heuristic"]:
            parts = [f"total {_cmp(row.stats['success_rate'], total)}"]
            ft = row.stats["first_try"]["success_rate"]
            if ft is not None:
                parts.append(f"first try {_cmp(ft, no_rl)} No RL")
            b = row.stats["best_annotation"]
            if b is not None and b["success_rate"] is not None:
                parts.append(f"best annotation {_cmp(b['success_rate'], best)}")
            for name in ("mimicgen", "oneactplay"):
                base = _get(rows, task, name, row.source.seed)
                if base is not None and baseline is not None:
                    parts.append(f"{name} {_cmp(base.stats['success_rate'], baseline)} Baseline")
            out.append(
                f"- **{task}, source seed {row.source.seed}** vs the paper: "
                + "; ".join(parts)
                + "."
            )
    return out


def _first_tries(rows: list[Row]) -> list[str]:
    above, below = [], []
    for row in rows:
        ft = row.stats["first_try"]["success_rate"]
        if row.annotator != "heuristic" or ft is None or row.source.task not in PAPER:
            continue
        label = f"{row.source.task} (seed {row.source.seed}, {pct(ft)})"
        (above if 100 * ft > PAPER[row.source.task][0] else below).append(label)
    if not above and not below:
        return []
    text = "- **First tries.** "
    if above:
        text += f"Our first-try rate is above the paper's No RL on {', '.join(above)}. "
    if below:
        text += f"It is below on {', '.join(below)}. "
    text += (
        "Our source demos come from a scripted expert: smooth, exact grasps, few spurious "
        "pauses, so key poses found by gripper events and pauses are usually right, and an "
        "unoptimised annotation usually works where the scene permits it. The paper warps one "
        "*human* demo through an LLM's first guess, hence its low No RL column; with first "
        "tries this good the bandit has less to gain, so best annotation and total sit close "
        "together here (where first tries fail, it is the scene, not the annotation; see below)."
    )
    return [text]


def _pick_place(rows: list[Row]) -> list[str]:
    pp = [r for r in rows if r.source.task == "pick-place" and r.breakdown]
    if not pp:
        return []
    air_share = [
        rate((v["air goal"][1], sum(c[1] for c in v.values())))
        for v in (r.breakdown for r in pp)
        if "air goal" in v
    ]
    parts = []
    for row in pp:
        air, table = row.breakdown.get("air goal"), row.breakdown.get("table goal")
        parts.append(
            f"source seed {row.source.seed} {row.annotator}: air goals "
            f"{pct(rate(air))}, table goals {pct(rate(table))}"
        )
    share = f"{pct(min(air_share))}–{pct(max(air_share))}" if air_share else "n/a"
    return [
        "- **pick-place by where the source's goal was.** A table-goal source releases the "
        "block at table height; warped to a goal in the air, the carried block passes through "
        "the goal before that release, and a rollout ends at the first solved step (as an "
        "evaluation episode does), so the release does not undo it. An air-goal source "
        "releases the block in the air. Success by goal kind: "
        f"{'; '.join(parts)}. Air goals were {share} of the attempted scenes."
    ]


def _flipped(rows: list[Row]) -> list[str]:
    fl = [r for r in rows if r.source.task == "stack-flipped" and r.breakdown]
    if not fl:
        return []
    parts = []
    for row in fl:
        parts.append(
            f"{row.annotator}: usual order {pct(rate(row.breakdown.get('usual order')))}, "
            f"flipped {pct(rate(row.breakdown.get('flipped')))}"
        )
    shares = [
        r.breakdown.get("usual order", (0, 0))[1] / sum(c[1] for c in r.breakdown.values())
        for r in fl
    ]
    text = (
        "- **stack-flipped.** The flip is only in the image: the heuristic annotator and both "
        "hand specs follow the source demo's order (blue first), so they cannot succeed on "
        f"flipped scenes. Success by order: {'; '.join(parts)}. Scenes in the usual order were "
        f"{pct(min(shares))}–{pct(max(shares))} of the attempts here (half in expectation), and "
        "that share is the ceiling of every non-LLM annotator: about 50% is the bar the LLM "
        "annotator must clear by reading the image. The paper's 58% best / 40.9% total is only "
        "modestly above that bar."
    )
    heuristic = _get(rows, "stack-flipped", "heuristic")
    if heuristic is not None and heuristic.stats["best_annotation"] is not None:
        best = heuristic.stats["best_annotation"]
        if best["success_rate"] > max(shares) and len(heuristic.stats["arms"]) > 1:
            text += (
                f" The heuristic's best arm ({frac(best['successes'], best['attempts'])}) beats "
                "the usual-order share only by scene luck: every arm is flip-blind, and the "
                "reported arm is the one with the highest posterior mean among "
                f"{len(heuristic.stats['arms'])}, which favours the luckiest (the same "
                "selection inflates any best-annotation figure, the paper's included)."
            )
    return [text]


def _walking(rows: list[Row]) -> list[str]:
    out, costs = [], []
    for name in ANNOTATORS:
        walk, still = _get(rows, "stack-walking", name), _get(rows, "stack", name)
        if walk is not None and still is not None:
            w, st = walk.stats["success_rate"], still.stats["success_rate"]
            out.append(f"{name} {pct(w)} (stack: {pct(st)})")
            costs.append(st - w)
    if not out:
        return []
    text = (
        "- **stack-walking** has no Table I row; the paper uses it as a dynamic-scene test (its "
        "feedforward LLM agent reaches 14% there as a *policy*). Here the blocks take a random "
        "0.4 mm step every physics step (20 per control step: about 2.4 cm RMS over an "
        "episode) until touched, and generation plans open loop from the first "
        f"observation: {'; '.join(out)}. "
    )
    if max(costs) <= 0.05:
        text += (
            "Walking costs at most 5 points against the static task for every annotator: the "
            "blocks wander less than the grasp tolerates, and a failed rollout is not kept."
        )
    else:
        text += (
            f"Walking costs up to {100 * max(costs):.0f} points against the static task, "
            "from blocks that moved between the first observation and the grasp."
        )
    return [text]


def _baselines(rows: list[Row]) -> list[str]:
    pairs = []
    for row in rows:
        if row.annotator != "mimicgen":
            continue
        oap = _get(rows, row.source.task, "oneactplay", row.source.seed)
        if oap is not None:
            pairs.append(
                f"{row.source.task} seed {row.source.seed}: mimicgen "
                f"{pct(row.stats['success_rate'])}, oneactplay {pct(oap.stats['success_rate'])}"
            )
    text = (
        "- **Baselines.** The paper's Baseline column comes from the baselines' own papers / "
        "code, on their simulators with human demos; ours are re-implementations on panda-gym "
        "from one scripted demo, so the comparison is indicative, not like for like."
    )
    if pairs:
        text += (
            " MimicGen vs One ACT Play here: " + "; ".join(pairs) + ". MimicGen replays each "
            "source segment rigidly in its object's frame with Gaussian action noise (its "
            "published defaults), while One ACT Play warps through its anchor key poses "
            "without noise. Its stack-family rates are low for a reason outside the noise "
            "(traced by hand, not measured by this script): the 'grasp green' subtask ends "
            "10-20 steps after the close (MimicGen's published offset), while the scripted "
            "expert still pauses at the grasp, so the next segment starts with the block at "
            "table height, and the 5-step straight-line bridge to it drags the carried green "
            "block along the table, where it can knock the placed blue block away."
        )
    return [text]


def reading(rows: list[Row]) -> list[str]:
    """The 'Reading the table' bullets; every figure in them is computed from the rows."""
    return [
        *_vs_paper(rows),
        *_first_tries(rows),
        *_pick_place(rows),
        *_flipped(rows),
        *_walking(rows),
        *_baselines(rows),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--num-demos", type=int, default=50, help="successes per run")
    parser.add_argument("--tasks", nargs="+", default=TASKS, choices=TASKS)
    parser.add_argument("--annotators", nargs="+", default=ANNOTATORS, choices=ALL_ANNOTATORS)
    parser.add_argument("--llm", default="gpt-4o", help="model for --annotators llm")
    parser.add_argument(
        "--llm-base-url", default=None, help="OpenAI-compatible server (default OpenAI)"
    )
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/generation.md"))
    parser.add_argument(
        "--work-dir", type=Path, default=None, help="run folders (default: a new temp dir)"
    )
    parser.add_argument("--quick", action="store_true", help="smoke run: 5 demos per run")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="reuse the sources in --work-dir and continue its runs (finished ones are reused)",
    )
    args = parser.parse_args()
    global LLM
    LLM = LLMConfig(model=args.llm, base_url=args.llm_base_url)
    if args.quick:
        args.num_demos = 5
    if args.work_dir is None:
        args.work_dir = Path(tempfile.mkdtemp(prefix="demoforge-generation-"))
    args.work_dir.mkdir(parents=True, exist_ok=True)
    print(f"run folders in {args.work_dir}; {code_version()}", flush=True)

    sources: list[Source] = []
    for task in args.tasks:
        sources.append(record_source(task, 0, args.work_dir, "scene seed 0", args.resume))
        if task == "pick-place":
            seed = first_air_goal_seed(task)
            note = f"first seed >= 1 whose goal is above z = {100 * AIR_GOAL_Z:.0f} cm"
            sources.append(record_source(task, seed, args.work_dir, note, args.resume))
    rows: list[Row] = []
    for source in sources:
        for annotator in args.annotators:
            row = run_one(source, annotator, args.num_demos, args.work_dir, args.resume)
            rows.append(row)
            s = row.stats
            print(
                f"{source.task} seed {source.seed} {annotator}: {s['successes']}/"
                f"{s['attempts']} = {pct(s['success_rate'])}, first try {first_try_cell(row)}, "
                f"best {best_cell(row)}, {row.annotations} annotations, {row.wall_s:.0f} s",
                flush=True,
            )
    text = render(rows, sources, args, sum(r.wall_s for r in rows))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
