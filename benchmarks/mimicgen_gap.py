"""Where our MimicGen baseline's D1 rollouts fail, and what changes that (issue 33).

Run from the repository root (needs the ``robosuite`` extra):

    .venv/bin/python benchmarks/mimicgen_gap.py --nice --work WORK  # the study (scratch in WORK)
    .venv/bin/python benchmarks/mimicgen_gap.py --quick             # smoke run
    .venv/bin/python benchmarks/mimicgen_gap.py --table-only        # the table from the records

Writes ``benchmarks/results/mimicgen-gap.md`` from one JSON record a row in
``benchmarks/results/mimicgen-gap/`` (a rerun skips the rows there; ``--table-only`` makes
nothing). robosuite_tasks.md's MimicGen rows, made before the baseline planned each subtask
when it starts and had MimicGen's rotation noise, have coffee D1 at 33-38 % and kitchen D1 at
21 % where MimicGen publishes 63.5 % and 42.7 %, and its D0 rates matched.

Each row is ``--attempts`` attempts of the MimicGen baseline, as ``demoforge generate
--annotator mimicgen`` makes them (run seed 0: the same scenes, source choices and noise, a
subtask at a time, :class:`~demoforge.retarget.mimicgen.MimicGenPlan`), from the first 10
successful expert demos in the D0 scenes of seeds 0.. recorded in the row's env (MimicGen's
sources are D0 demos for every distribution). The baseline rows also run ``generate`` itself
for the same attempts, and the table says whether every attempt came out the same. Each
attempt records:

- the turn: how far the object whose frame the hard subtask follows is turned from its D0
  yaw (coffee: the machine, D0 at -30 deg; kitchen: the bread, D0 at -90 deg);
- whether the arm's wrist (joints 5 to 7) came within 0.01 rad of a joint limit, and in which
  subtask it first did;
- why a failure failed: the wrist at a limit, else the success check's failing parts.

Rows: the baseline on D0 and D1 of coffee, kitchen and mug cleanup, and beside it, one change
each (and, on coffee D1, the three that close most of the gap together: MimicGen's controller,
noise on the position only and 20 interpolation steps):

- 20 interpolation steps instead of MimicGen's 5 (D1): the bridge between two subtasks'
  segments turns the hand by the yaw between their objects, four times slower;
- subtask 1 ended 30-40 steps after the grasp, not 5-10 (coffee D1): the turn made with the
  pod lifted, not on the table;
- MimicGen's controller: every action a step of at most 5 cm and 0.5 rad from where the hand
  is, as MimicGen's clipped delta actions are, for the sources and the generation, at OSC_POSE
  kp 150 (robosuite's default, and now the Panda's own in our tasks: at first ours was 300);
- noise on the position only (coffee, alone and with MimicGen's controller): the baseline's
  noise before it had MimicGen's rotation part;
- slower, more pausing sources: the experts' human style at 0.6x speed, 2x pauses, 2x wobble
  (issue 33's guess that cleaner sources explain the gap);
- kitchen subtask 5 in the stove's frame, planned from the first observation (the baseline
  before it planned each subtask when it starts, in the pot's frame as MimicGen's).

The study's first records, made while our Panda ran OSC_POSE at kp 300, are kept with their
table in ``benchmarks/results/mimicgen-gap-kp300/``; the command above makes every row again
at today's kp 150.

Plan and sizing (2 cores, one used; the compiled control loop): a coffee attempt is about
0.7 s, a kitchen one 1.6 s, 10 sources 15 to 40 s per row; 50 attempts a row, 17 rows and
two ``generate`` checks: about 25 minutes of one core. The five rows added later (the coffee
D1 combination, mug cleanup's four; a mug attempt about 3 s, robosuite_tasks.md's runs): about
15 minutes more.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pickle
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from provenance import add_study_options, study_header, study_paths, write_table
from scipy.spatial.transform import Rotation

from demoforge.annotate import SourceRef
from demoforge.annotate.expert_specs import OFFSETS, mimicgen_annotation
from demoforge.core import Demo, Observation
from demoforge.core.annotation import Annotation
from demoforge.core.seeding import derive_rng
from demoforge.data.sources import EXPERT_STREAM, write_source_dataset
from demoforge.envs import make_env, task_spec
from demoforge.envs.experts import HumanStyle
from demoforge.envs.rollout import EpisodeRecorder, execute_stages
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import DECISION_STREAM, NOISE_STREAM, SCENE_STREAM, attempt_seed
from demoforge.generate.loop import generate as run_generate
from demoforge.plugins import load_object
from demoforge.retarget.mimicgen import MimicGenConfig, MimicGenPlan

SOURCES = 10
WRIST = ("robot0_joint5", "robot0_joint6", "robot0_joint7")
AT_LIMIT = 0.01  # [rad] a joint this near a limit is at it
WRIST_FAILURE = "wrist at a limit"
TURNED = {
    "coffee": ("coffee_machine", -np.pi / 6),
    "kitchen": ("bread", -np.pi / 2),
    "mug-cleanup": ("cabinet", 0.0),
}
BINS = (0.0, 30.0, 60.0, 90.0, 180.0)  # [deg] turn bins of the table
STEP = (0.05, 0.5)  # [m], [rad] MimicGen's largest delta action (OSC_POSE's output_max)
POSITION = (0.05, 0.0)  # noise units: MimicGen's on the position, none on the rotation
SLOW = HumanStyle(speed_range=(0.13, 0.24), time_warp=0.35, noise=0.003, pause_range=(4, 14))


@dataclass(frozen=True)
class Row:
    """One row: a task, and what differs from the baseline."""

    name: str
    task: str
    what: str
    offsets: tuple[int, int] | None = None  # subtask 1's end offset range instead of the spec's
    open_loop_stove: bool = False  # kitchen subtask 5: the stove's frame, all from the first obs
    mimicgen_controller: bool = False
    style: HumanStyle | None = None
    interpolation_steps: int | None = None  # instead of MimicGen's 5
    noise_units: tuple[float, float] | None = None  # instead of MimicGen's (0.05 m, 0.5 rad)
    check_generate: bool = False

    def config(self) -> MimicGenConfig:
        """The row's MimicGen settings: MimicGen's own but where the row says otherwise."""
        base = MimicGenConfig()
        return MimicGenConfig(
            interpolation_steps=self.interpolation_steps or base.interpolation_steps,
            noise_units=self.noise_units or base.noise_units,
        )


ROWS = (
    Row("coffee-base", "coffee", "baseline (D0)"),
    Row(
        "coffee-position-noise",
        "coffee",
        "noise on the position only (D0)",
        noise_units=(0.05, 0.0),
    ),
    Row("coffee-controller", "coffee", "MimicGen's controller (D0)", mimicgen_controller=True),
    Row("coffee-d1-base", "coffee-d1", "baseline", check_generate=True),
    Row("coffee-d1-bridges", "coffee-d1", "20 interpolation steps", interpolation_steps=20),
    Row("coffee-d1-lifted", "coffee-d1", "subtask 1 ends 30-40 steps after the grasp", (30, 40)),
    Row("coffee-d1-controller", "coffee-d1", "MimicGen's controller", mimicgen_controller=True),
    Row("coffee-d1-slow", "coffee-d1", "slower, more pausing sources", style=SLOW),
    Row(
        "coffee-d1-position-noise", "coffee-d1", "noise on the position only", noise_units=POSITION
    ),
    Row(
        "coffee-controller-position-noise",
        "coffee",
        "MimicGen's controller, noise on the position only (D0)",
        mimicgen_controller=True,
        noise_units=POSITION,
    ),
    Row(
        "coffee-d1-controller-position-noise",
        "coffee-d1",
        "MimicGen's controller, noise on the position only",
        mimicgen_controller=True,
        noise_units=POSITION,
    ),
    Row("kitchen-base", "kitchen", "baseline (D0)"),
    Row("kitchen-d1-base", "kitchen-d1", "baseline", check_generate=True),
    Row("kitchen-d1-bridges", "kitchen-d1", "20 interpolation steps", interpolation_steps=20),
    Row(
        "kitchen-d1-stove", "kitchen-d1", "subtask 5: stove frame, open loop", open_loop_stove=True
    ),
    Row("kitchen-d1-controller", "kitchen-d1", "MimicGen's controller", mimicgen_controller=True),
    Row("kitchen-d1-slow", "kitchen-d1", "slower, more pausing sources", style=SLOW),
    Row(
        "coffee-d1-controller-position-noise-bridges",
        "coffee-d1",
        "MimicGen's controller, noise on the position only, 20 interpolation steps",
        mimicgen_controller=True,
        noise_units=POSITION,
        interpolation_steps=20,
    ),
    Row("mug-cleanup-base", "mug-cleanup", "baseline (D0)"),
    Row("mug-cleanup-d1-base", "mug-cleanup-d1", "baseline"),
    Row("mug-cleanup-d1-slow", "mug-cleanup-d1", "slower, more pausing sources", style=SLOW),
    Row(
        "mug-cleanup-d1-controller",
        "mug-cleanup-d1",
        "MimicGen's controller",
        mimicgen_controller=True,
    ),
)


class Watched:
    """A task env that notes the wrist at its joint limits and may limit each step's move.

    ``limited``: each absolute goal becomes at most :data:`STEP` from the hand (MimicGen's
    clipped delta actions on our absolute-goal env); the goals sent are kept in ``sent``.
    """

    def __init__(self, env: Any, *, limited: bool) -> None:
        self.env, self.limited = env, limited
        model = env.sim.model
        self._ids = [model.joint_name2id(j) for j in WRIST]
        self._ranges = model.jnt_range[self._ids]
        self.sent: list[NDArray[np.float64]] = []
        self.at_limit: int | None = None  # the first step that ended with the wrist at a limit
        self._hand: Observation | None = None

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    def reset_to(self, scene: Any) -> Observation:
        self.sent, self.at_limit = [], None
        self._hand = self.env.reset_to(scene)
        return self._hand

    def reset(self, seed: int | None = None) -> Observation:
        self.sent, self.at_limit = [], None
        self._hand = self.env.reset(seed)
        return self._hand

    def step(self, action: ArrayLike) -> Observation:
        goal = np.asarray(action, dtype=np.float64)
        if self.limited and self._hand is not None:
            goal = _limited(goal, self._hand)
        self.sent.append(goal)
        self._hand = self.env.step(goal)
        q = np.array([self.env.sim.data.get_joint_qpos(j) for j in WRIST]).reshape(-1)
        margin = np.minimum(q - self._ranges[:, 0], self._ranges[:, 1] - q)
        if self.at_limit is None and np.any(margin < AT_LIMIT):
            self.at_limit = len(self.sent) - 1
        return self._hand


def _limited(goal: NDArray[np.float64], obs: Observation) -> NDArray[np.float64]:
    """``goal`` as at most one MimicGen delta action from the hand."""
    hand = obs.eef_pose
    move = np.clip(goal[:3] - hand.position, -STEP[0], STEP[0])
    turn = np.clip(
        (Rotation.from_quat(goal[3:7]) * hand.rotation.inv()).as_rotvec(), -STEP[1], STEP[1]
    )
    rotation = Rotation.from_rotvec(turn) * hand.rotation
    return np.concatenate([hand.position + move, rotation.as_quat(), goal[7:]])


def _env(row: Row) -> Watched:
    kwargs: dict[str, Any] = {"render_on_reset": False}
    if row.mimicgen_controller:
        kwargs["stiffness"] = 150.0  # robosuite's OSC_POSE default, MimicGen's
    return Watched(make_env(row.task, **kwargs), limited=row.mimicgen_controller)


def _record(env: Watched, seed: int, scene: Any, style: HumanStyle | None) -> Demo:
    """The task's expert in ``scene`` (its choices drawn from ``seed``), through ``env``."""
    first = env.reset_to(scene)
    expert = load_object(task_spec(scene.task).expert or "", "expert")
    policy = expert(env.scene, first, derive_rng(seed, EXPERT_STREAM), style)
    recorder, obs = EpisodeRecorder(env, first, images=False), first
    for _ in range(2 * env.spec.step_budget):  # slow sources take longer
        if policy.done:
            break
        obs = recorder.step(policy.act(obs))
    demo = recorder.finish("scripted-expert")
    # the goals the env was sent (a limited step's, not the expert's), as MimicGen records them
    actions = np.stack(env.sent)
    return dataclasses.replace(demo, actions=actions)


def sources(row: Row, work: Path) -> list[Demo]:
    """The row's source demos (kept in ``work``): the first successes in D0 scenes 0.."""
    kind = "slow" if row.style is not None else "mg" if row.mimicgen_controller else "expert"
    kept = work / f"{row.task}-{kind}-sources.pkl"
    if kept.exists():
        demos: list[Demo] = pickle.loads(kept.read_bytes())
        return demos
    base = row.task.removesuffix("-d1")
    scenes, env = make_env(base, render_on_reset=False), _env(row)
    demos = []
    try:
        for seed in range(4 * SOURCES):
            scenes.reset(seed)  # the D0 scene of the seed, in the row's env
            scene = dataclasses.replace(scenes.scene, task=row.task)
            demo = _record(env, seed, scene, row.style)
            if demo.success:
                demos.append(demo)
            if len(demos) == SOURCES:
                break
    finally:
        env.close()
        scenes.close()
    work.mkdir(parents=True, exist_ok=True)
    kept.write_bytes(pickle.dumps(demos))
    return demos


def _annotation(row: Row, demo: Demo, index: int) -> Annotation:
    annotation = mimicgen_annotation(demo, SourceRef("sources", index))
    ranges = list(annotation.provenance.options[OFFSETS])  # type: ignore[arg-type]
    if row.offsets is not None:
        ranges[0] = list(row.offsets)
    options = {**annotation.provenance.options, OFFSETS: ranges}
    return annotation.model_copy(
        update={"provenance": annotation.provenance.model_copy(update={"options": options})}
    )


class _Counted:
    """A staged plan that notes the step each stage starts at (``env`` counts the steps).

    ``open_loop``: every stage made from the first observation and kitchen subtask 5 in the
    stove's frame, as the baseline planned before it planned each subtask when it starts.
    """

    def __init__(
        self, plan: MimicGenPlan, env: Watched, first: Observation, open_loop: bool
    ) -> None:
        self.plan, self.env, self.first, self.open_loop = plan, env, first, open_loop
        self.starts: list[int] = []
        if open_loop:
            plan.subtasks[4] = dataclasses.replace(plan.subtasks[4], object="stove")

    @property
    def stages(self) -> int:
        return self.plan.stages

    def stage(self, index: int, obs: Observation) -> NDArray[np.float64]:
        self.starts.append(len(self.env.sent))
        return self.plan.stage(index, self.first if self.open_loop else obs)

    def subtask_at(self, step: int) -> int:
        """The (1-based) subtask that step ``step`` belongs to."""
        return int(np.searchsorted(self.starts, step, side="right"))

    def preview(self, first: Observation) -> NDArray[np.float64]:
        return self.plan.preview(first)


def _turn(task: str, first: Observation) -> float:
    """[deg] the row's turned object from its D0 yaw."""
    name, d0 = TURNED[task.removesuffix("-d1")]
    return float(np.degrees(first.object_poses[name].rotation.as_euler("xyz")[2] - d0))


def attempts(row: Row, demos: list[Demo], n: int) -> Iterator[dict[str, Any]]:
    """``n`` attempts of the baseline as ``generate`` makes them (run seed 0), each noted."""
    annotations = [_annotation(row, d, i) for i, d in enumerate(demos)]
    env = _env(row)
    try:
        for attempt in range(n):
            decision = np.random.default_rng(attempt_seed(0, DECISION_STREAM, attempt))
            index = int(decision.integers(len(demos)))
            first = env.reset(attempt_seed(0, SCENE_STREAM, attempt))
            noise = np.random.default_rng(attempt_seed(0, NOISE_STREAM, attempt))
            plan = MimicGenPlan(demos[index], annotations[index], noise, row.config())
            counted = _Counted(plan, env, first, row.open_loop_stove)
            demo = execute_stages(env, env.scene, counted, first=first, until_success=True)
            limit = env.at_limit
            wrist = None if limit is None else counted.subtask_at(limit)
            failing = ", ".join(k for k, ok in env.success_report().items() if not ok)
            yield {
                "attempt": attempt,
                "source": index,
                "success": bool(demo.success),
                "turn_deg": round(_turn(row.task, first), 2),
                "wrist_subtask": wrist,
                "failure": None if demo.success else WRIST_FAILURE if wrist else failing,
            }
    finally:
        env.close()


def generation_agrees(
    row: Row, demos: list[Demo], records: list[dict[str, Any]], work: Path
) -> bool:
    """Whether ``generate`` itself, on the same sources and seeds, had the same outcomes."""
    source = work / f"{row.task}-sources.hdf5"
    write_source_dataset(source, row.task, demos, 0)
    out = work / f"{row.name}-generate"
    n = len(records)
    config = GenerateConfig(
        task=row.task,
        source=source,
        out=out,
        num_demos=n,
        annotator="mimicgen",
        seed=0,
        max_attempts=n,
    )
    result = run_generate(config)
    journal = [json.loads(line) for line in result.store.journal_path.read_text().splitlines()]
    outcomes = {r["attempt"]: bool(r["success"]) for r in journal}
    return all(outcomes.get(r["attempt"]) == r["success"] for r in records)


def make_row(row: Row, n: int, work: Path) -> dict[str, Any]:
    start = time.perf_counter()
    demos = sources(row, work)
    records = list(attempts(row, demos, n))
    kept: dict[str, Any] = {"row": dataclasses.asdict(row)}
    kept["sources"] = len(demos)
    kept["attempts"] = records
    if row.check_generate:
        kept["generate_agrees"] = generation_agrees(row, demos, records, work)
    kept["wall_s"] = round(time.perf_counter() - start, 1)
    return kept


def _rate(records: list[dict[str, Any]]) -> str:
    ok = sum(r["success"] for r in records)
    return f"{ok}/{len(records)}" if records else "-"


def table_row(row: Row, kept: dict[str, Any]) -> str:
    records = kept["attempts"]
    ok = sum(r["success"] for r in records)
    by_turn = [
        _rate([r for r in records if lo <= abs(r["turn_deg"]) < hi])
        for lo, hi in zip(BINS, BINS[1:], strict=False)
    ]
    failures = [r for r in records if not r["success"]]
    wrist = [r for r in failures if r["failure"] == WRIST_FAILURE]
    subtasks = sorted({r["wrist_subtask"] for r in wrist})
    other: dict[str, int] = {}
    for r in failures:
        if r["failure"] != WRIST_FAILURE:
            other[r["failure"]] = other.get(r["failure"], 0) + 1
    others = "; ".join(f"{k}: {v}" for k, v in sorted(other.items(), key=lambda kv: -kv[1])) or "-"
    check = kept.get("generate_agrees")
    agrees = "" if check is None else "yes" if check else "no"
    cells = [row.task, row.what, str(kept["sources"]), f"{ok}/{len(records)}"]
    cells += [f"{ok / len(records):.0%}", *by_turn]
    cells += [f"{len(wrist)} (subtask {', '.join(map(str, subtasks)) or '-'})", others, agrees]
    return "| " + " | ".join(cells) + " |"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--attempts", type=int, default=50)
    parser.add_argument(
        "--rows", nargs="+", choices=[r.name for r in ROWS], default=[r.name for r in ROWS]
    )
    parser.add_argument(
        "--quick", action="store_true", help="4 attempts of two rows, in a temp folder"
    )
    parser.add_argument(
        "--table-only", action="store_true", help="the table from the records, making nothing"
    )
    add_study_options(parser, "mimicgen-gap")
    args = parser.parse_args()
    started = time.perf_counter()
    out = study_paths(args, "mimicgen-gap")
    if args.quick:
        args.attempts, args.rows = 4, ["coffee-d1-base", "kitchen-d1-stove"]
    lines: list[str] = []
    for row in (r for r in ROWS if r.name in args.rows):
        path = args.results / f"{row.name}-{args.attempts}.json"
        if not path.exists():
            if args.table_only:
                lines.append(f"| {row.task} | {row.what} | not made yet |")
                continue
            kept = make_row(row, args.attempts, args.work)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(kept, indent=1))
        lines.append(table_row(row, json.loads(path.read_text())))
    # the command that makes the rows (its scratch folder, wherever it is, changes nothing)
    made_by = [a for a in sys.argv[1:] if a != "--table-only"]
    if "--work" in made_by:
        at = made_by.index("--work")
        made_by[at : at + 2] = ["--work", "WORK"]
    header = study_header("mimicgen_gap.py", made_by, started)
    kept = {
        r.name: json.loads(path.read_text())
        for r in ROWS
        if (path := args.results / f"{r.name}-{args.attempts}.json").exists()
    }
    write_table(out, [*TABLE_HEAD, *header, "", *COLUMNS, *lines, "", *findings(kept)])


def findings(kept: dict[str, dict[str, Any]]) -> list[str]:
    """What the rows say, in sentences whose figures are read from the records."""

    def rate(name: str) -> str:
        records = kept[name]["attempts"]
        ok = sum(r["success"] for r in records)
        return f"{ok}/{len(records)} ({ok / len(records):.0%})"

    def wrist(name: str) -> str:
        failed = [r for r in kept[name]["attempts"] if not r["success"]]
        return f"{sum(r['failure'] == WRIST_FAILURE for r in failed)} of its {len(failed)} failures"

    def first_in(name: str, subtask: int) -> int:
        return sum(
            r["wrist_subtask"] == subtask for r in kept[name]["attempts"] if not r["success"]
        )

    def turned(name: str, low: float, high: float = 360.0) -> str:
        return _rate([r for r in kept[name]["attempts"] if low <= abs(r["turn_deg"]) < high])

    cabinet_bins = (0.0, 10.0, 20.0)  # [deg] the cabinet turns by ±30 deg: one column of BINS

    def by_ten_degrees(name: str) -> str:
        return ", ".join(f"{turned(name, lo, lo + 10)} at {lo:.0f}-{lo + 10:.0f}"
                         for lo in cabinet_bins)  # fmt: skip

    def uniform_turns() -> float:
        """Mug cleanup D1's baseline rate reweighted to a third of its scenes in each 10 deg."""
        attempts = kept["mug-cleanup-d1-base"]["attempts"]
        bins = [[r["success"] for r in attempts if lo <= abs(r["turn_deg"]) < lo + 10]
                for lo in cabinet_bins]  # fmt: skip
        return float(np.mean([np.mean(b) for b in bins]))

    needed = {r.name for r in ROWS}
    if not needed <= set(kept):
        return ["Findings: written once every row is made."]
    same = all(kept[n].get("generate_agrees") for n in ("coffee-d1-base", "kitchen-d1-base"))
    agree = "yes" if same else "no"
    return [
        "## Findings",
        "",
        f"- The study's attempts are generation's: `demoforge generate` on the same sources and "
        f"seeds came out the same at every attempt of both D1 baselines: {agree}.",
        f"- Kitchen D1: the baseline {rate('kitchen-d1-base')}, the wrist at a joint limit in "
        f"{wrist('kitchen-d1-base')}, {first_in('kitchen-d1-base', 4)} first in subtask 4 "
        "(the bread's grasp: its bridge "
        "turns the hand by the bread's turn from D0, up to 180 deg, in 5 steps); the bread "
        f"turned 90 deg or more: {turned('kitchen-d1-base', 90)}. With MimicGen's controller "
        f"{rate('kitchen-d1-controller')} ({wrist('kitchen-d1-controller')}), with 20 "
        f"interpolation steps {rate('kitchen-d1-bridges')}; MimicGen publishes 42.7 %. D0: "
        f"{rate('kitchen-base')} (MimicGen: 100 %).",
        f"- Coffee D0: the baseline {rate('coffee-base')} with MimicGen's noise, "
        f"{rate('coffee-position-noise')} with its position part only; MimicGen publishes "
        "78.2 % with both. MimicGen's rotation noise (0.025 rad a step) is what our coffee "
        "cannot take (the pod goes into its holder with 0.7 mm to spare, and the lid shuts on "
        "it); MimicGen's own coffee takes it.",
        f"- Coffee D1: the baseline {rate('coffee-d1-base')}, the wrist at a joint limit in "
        f"{wrist('coffee-d1-base')}, {first_in('coffee-d1-base', 2)} first in subtask 2 "
        "(its bridge turns the held pod by the "
        f"machine's turn from D0, up to 90 deg, in 5 steps); the machine turned 60 deg or more: "
        f"{turned('coffee-d1-base', 60)}. 20 interpolation steps: {rate('coffee-d1-bridges')} "
        f"({wrist('coffee-d1-bridges')}); MimicGen's controller {rate('coffee-d1-controller')} "
        f"({wrist('coffee-d1-controller')}); that controller and the position noise only "
        f"{rate('coffee-d1-controller-position-noise')} (at D0: "
        f"{rate('coffee-controller-position-noise')}); with 20 interpolation steps besides "
        f"{rate('coffee-d1-controller-position-noise-bridges')} "
        f"({wrist('coffee-d1-controller-position-noise-bridges')}); MimicGen publishes 63.5 %.",
        f"- Mug cleanup: D0 {rate('mug-cleanup-base')} (MimicGen publishes 29.5 %), the wrist "
        f"at a joint limit in {wrist('mug-cleanup-base')}, "
        f"{first_in('mug-cleanup-base', 2)} first in subtask 2 (the mug's grasp, at any yaw); "
        f"D1 {rate('mug-cleanup-d1-base')} (17.0 %), the wrist in "
        f"{wrist('mug-cleanup-d1-base')}. Neither slower, more pausing sources "
        f"({rate('mug-cleanup-d1-slow')}) nor MimicGen's controller "
        f"({rate('mug-cleanup-d1-controller')}) brings D1 down to MimicGen's rate. D1's rate "
        "falls with the cabinet's turn, the one thing D1 adds that D0 never shows (by 10 deg "
        f"of turn: {by_ten_degrees('mug-cleanup-d1-base')}; with MimicGen's controller "
        f"{by_ten_degrees('mug-cleanup-d1-controller')}), and at turns under 10 deg it is "
        "above D0's: D1's other changes (the cabinet moved, the mug's wider range) do not make "
        "ours harder. These 50 scenes drew fewer large turns than D1's uniform ±30 deg; with a "
        f"third of the scenes in each bin the baseline would make {uniform_turns():.0%}. "
        "What makes MimicGen's D1 harder than its D0 beyond the turn is not measured here.",
        f"- Not the sources' cleanness: slower, more pausing sources make coffee D1 "
        f"{rate('coffee-d1-slow')} and kitchen D1 {rate('kitchen-d1-slow')}. Nor kitchen "
        "subtask 5's frame: in the stove's, planned from the first observation, "
        f"{rate('kitchen-d1-stove')}.",
    ]


TABLE_HEAD = ["# Our MimicGen baseline's D1 failures (issue 33)", ""]
COLUMNS = [
    f"Turn: the {TURNED['coffee'][0]} (coffee), the {TURNED['kitchen'][0]} (kitchen) or the "
    f"{TURNED['mug-cleanup'][0]} (mug cleanup) from its D0 yaw, by bins [deg]. Wrist: failed "
    "attempts whose joints 5-7 came within 0.01 rad of a limit (and the subtask in which one "
    "first did). Other: the other failures by the success check's failing parts. generate: "
    "whether `demoforge generate` on the same sources and seeds had the same outcome every "
    "attempt.",
    "",
    "| task | variant | sources | successes | rate | turn 0-30 | 30-60 | 60-90 | 90-180 | wrist "
    "| other | generate |",
    "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
]

if __name__ == "__main__":
    main()
