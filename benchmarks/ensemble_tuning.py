"""Choose the ensemble's switching rule (paper §III-E) on scenes no evaluation reports.

    python benchmarks/ensemble_tuning.py --nice   # -> benchmarks/results/ensemble-tuning.md

The ensemble runs the feed-forward plan and hands control to the IL policy when the policy
heads where the plan will not go (``demoforge.policy.heading``): its next grasp farther than
``grasp_distance`` from the plan's grasps, or its chunk's end, on the way to a grasp,
farther than ``heading_distance`` from the plan's next goals, for ``window`` steps; or when
the plan has run out unsolved; and only in an episode where the policy placed the plan's
first grasp within ``trust_distance`` when asked at the start. With ``rejoin`` on, it
rejoins at the first plan point whose goal is within ``rejoin_distance`` of the policy's and
from where the plan goes where the policy heads. The paper gives no values.

The grid's first round changes one setting at a time around the point a probe on other
scenes (evaluation seed 301) suggested (:data:`PROBE`); its second combines changes around
the first round's best (:data:`SECOND`); its third judges grasps on the plan's final
approach alone and hands over only on steady disagreement (:data:`THIRD`); its fourth
shortens the window and lets the policy keep control once it has it (:data:`FOURTH`); its
fifth also hands over when an object has moved from where the plan put it (:data:`FIFTH`);
its sixth judges headings only once something has moved (:data:`SIXTH`); its seventh loosens
the trust check (:data:`SEVENTH`). Each point runs the
ensemble of the IL study's stack policies (``benchmarks/il_benchmark.py``: the default
recipe at 25 and 200 demos, training seed 0; trained when missing) with the stack run's best
annotation in three conditions: ``stack``, ``stack-walking`` and ``stack`` with a 5 cm
disturbance (``evaluate --disturb 0.05``); and, from the sixth round on for every point, the
pick-place run's policies and best annotation on ``pick-place``; ``--episodes`` episodes
each, on evaluation seed 300: apart from the IL study's (0-2), the IL ablation's (100-102)
and the probes' (301, 302). IL alone and the plan alone (FF) on the same scenes are the
records the earlier tuning made (same policies, scenes and code paths: remade, they match
episode for episode). The point that falls least short of the better of FF and IL alone,
cell by cell (then: the best mean; then the point that waits longer before it hands over),
becomes :class:`~demoforge.policy.ensemble.EnsembleConfig`'s default. The earlier rule's
records (the similarity rule this one replaced) stand in the table as they were made.

The first six rounds ran on the policies trained on 2026-12-24, which were lost with their
machine; their records stay in ``--results`` and the command above rebuilds their table from
them. Today's training code makes other policies from the same runs, so the seventh round is
a table of its own, on the policies trained again, at four demo counts, beside the sixth's
best (its records are not the earlier rounds'):

    python benchmarks/ensemble_tuning.py --rounds 6,7 --sizes 25,50,100,200 \
        --results benchmarks/results/ensemble-tuning-7 --out benchmarks/results/ensemble-tuning-7.md

Plan of the seventh (measured: about 0.4 s an episode): 3 points x 4 conditions x 4 policies x
30 episodes, with IL alone and the plan alone, 2,520 episodes, about 17 core-minutes.

Per episode each record keeps the switches (step, to whom, plan index, why), the steps under
each agent, the trust check, and the table joins the plan alone's outcome on the same scene.

Plan (measured on this machine: an ensemble episode takes 0.5 s of one core, a pick-place one
about half that): 38 points x 4 conditions x 2 policies x 30 episodes = 9,120 episodes,
about 75 core-minutes (the first round's 12 points took 21; the third round's 36 records,
made again, and the fourth's 36 took 16 minutes on two processes; the fifth's 42, about 30 s
each, 8 minutes on two processes beside two jobs at the lowest priority; the sixth's 85, the
pick-place records of every point among them, 13 minutes on two processes); start it once
per free core
to share it (each record is claimed while it is made). Each record is kept in ``--results``
as it is made and skipped when it is there.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import shlex
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from il_benchmark import DISTURBANCE
from study_cells import (
    STUDY_DEMOS,
    Study,
    add_run_arguments,
    cached_record,
    claim,
    comma_separated_ints,
    count_handovers,
    ensure_policy,
    log,
    save_record,
    study_arguments,
    study_run,
)

from demoforge.policy.ensemble import EnsembleConfig
from demoforge.policy.evaluate import AgentKind, EvaluateConfig, evaluate

SIZES = (25, 200)
TRAIN_SEED = 0
EVAL_SEED = 300
CONDITIONS = ("stack", "stack-walking", "stack, disturbed", "pick-place")
TRAINED_ON = {"pick-place": "pick-place"}
"""The task whose run and policies a condition uses, where it is not stack's."""
PROBE = EnsembleConfig(
    grasp_distance=0.025, heading_distance=0.04, window=5, rejoin=True, rejoin_distance=0.02,
    trust_distance=0.01, approach=None, steadiness=None, moved_distance=None,
    heading_needs_motion=False,
)  # fmt: skip
FIRST = [
    PROBE,
    *(replace(PROBE, grasp_distance=v) for v in (0.02, 0.03)),
    *(replace(PROBE, heading_distance=v) for v in (0.03, 0.06)),
    *(replace(PROBE, window=v) for v in (3, 8)),
    *(replace(PROBE, rejoin_distance=v) for v in (0.01, 0.03)),
    *(replace(PROBE, trust_distance=v) for v in (0.005, 0.02, None)),
]
"""The first round: one setting at a time around the probe's point."""
BEST_FIRST = replace(PROBE, trust_distance=0.005)
SECOND = [
    replace(BEST_FIRST, **changes)
    for changes in (
        {"grasp_distance": 0.02},
        {"grasp_distance": 0.015},
        {"rejoin_distance": 0.01},
        {"rejoin_confirms_grasp": True},
        {"grasp_distance": 0.02, "rejoin_distance": 0.01},
        {"grasp_distance": 0.02, "rejoin_confirms_grasp": True},
    )
]
"""The second round, from the first's best (trust 0.5 cm): a tighter grasp test and rejoin,
which the first round's stack-walking and disturbed cells at 200 demos favoured, alone and
together, and a rejoin that must see the policy confirm a plan grasp ahead."""
BEST_SECOND = replace(BEST_FIRST, grasp_distance=0.02, rejoin_distance=0.01)
THIRD = [
    replace(
        BEST_SECOND, **({"heading_distance": None, "approach": 20, "steadiness": 0.003} | changes)
    )
    for changes in (
        {"window": 3, "grasp_distance": 0.01},
        {"window": 3, "grasp_distance": 0.0075},
        {"window": 3, "grasp_distance": 0.005},
        {"window": 5, "grasp_distance": 0.0075},
        {"window": 5, "grasp_distance": 0.0075, "heading_distance": 0.04},
        {"window": 3, "grasp_distance": 0.01, "heading_distance": 0.04},
    )
]
"""The third round, from the second's best: grasps judged on the plan's final approach alone
(20 steps), a handover only on disagreeing headings that point at one place (within 3 mm of
their mean), no chunk-end test, and tighter grasp tests with a shorter window. A probe on
other scenes (evaluation seed 302, 100 stack-walking episodes) traced the second round's
failures to handovers where the policy, on the plan's route between the blocks, placed grasps
5 to 20 cm from any block, and to plan grasps 1.4 to 2 cm off a walked block that the 2 cm
grasp test let pass. Its last two points keep the chunk-end test (4 cm): added after il.md,
remade with the point chosen without them, showed the ensemble on disturbed stack at 200
demos 10.7 points below the second round's rule (62.0 % against 72.7), and a probe on seed
302 gave the chunk-end test back that loss (75 % against 69, stack-walking 80 against 81).
Its records were made again after a fix to the steadiness test: it had judged the last two or
three disagreeing headings, where it means the window's (a list trimmed by a negative index)."""
BEST_THIRD = THIRD[4]
FOURTH = [
    replace(BEST_THIRD, **changes)
    for changes in (
        {"window": 3},
        {"window": 2},
        {"rejoin": False},
        {"window": 3, "rejoin": False},
        {"window": 2, "rejoin": False},
        {"window": 1, "rejoin": False},
    )
]
"""The fourth round, from the third's best: shorter windows, and a policy that keeps control
once it has it (no rejoin). Forced handovers on other scenes (``forced_handover.py``:
evaluation seed 0, the 200-demo policy, 50 stack-walking episodes, FF up to plan index k,
IL from there) measured
the policy far better from its own start than from the plan's states once the plan has
grasped a walked block (96 % from index 0, 80 % from 40 to 95, 56 % from the second grasp
at 119), while on stack, where no block walks, it made 94-98 % from any of them: a handover
is worth most early, and a plan rejoined in a world it was not placed in leads the hand on to
its stale next grasp, where the policy must take over again, later."""
BEST_FOURTH = FOURTH[4]
FIFTH = [
    replace(BEST_FOURTH, **changes)
    for changes in (
        {"moved_distance": 0.003, "near_distance": 0.06},
        {"moved_distance": 0.006, "near_distance": 0.06},
        {"moved_distance": 0.01, "near_distance": 0.06},
        {"moved_distance": 0.006, "near_distance": 0.04},
        {"moved_distance": 0.006, "near_distance": 0.08},
        {"moved_distance": 0.003, "near_distance": 0.08},
        {"moved_distance": 0.01, "near_distance": 0.08},
    )
]
"""The fifth round, from the fourth's best: the policy also takes over at once when an object
the hand has not come near has moved from where the plan put it (m [cm]; n: how near the hand
must come for the object's moves to be its own [cm]). The fourth round's records showed the
handover coming on the plan's final approach to a walked block, where forced handovers had
measured the policy at 80 % and less against 96 % from the start; a probe on these scenes
(6 mm, 6 cm) moved stack-walking at 200 demos from 96.7 to 100 % and disturbed stack from 80
to 90 %, stack and the 25-demo cells unchanged. 3 and 6 mm tie at every near distance tried
(4, 6 and 8 cm), 1 cm gives back a stack-walking episode; of the points that tie, the
ranking keeps the one that waits longest (6 mm, 8 cm)."""
BEST_FIFTH = FIFTH[4]
SIXTH = [replace(BEST_FIFTH, heading_needs_motion=True)]
"""The sixth round, with pick-place in the grid (every point's records made on it): the
fifth's best with the heading test counting only once an object has moved (x). il.md's
pick-place at 25 demos had lost 10 of the 148 scenes the plan alone solves to a 25-demo
policy that passed the trust check and headed elsewhere early on the plan's approach, with
nothing moved; a probe on the tuning's pick-place scenes gave 100 % with it, 90 without (the
plan 100, the policy 46.7)."""
BEST_SIXTH = SIXTH[0]
SEVENTH = [replace(BEST_SIXTH, trust_distance=v) for v in (0.0075, 0.01)]
"""The seventh round, on the IL study's policies as trained again on 2026-12-25 (the six
rounds' were lost with their machine) and at 25, 50, 100 and 200 demos: the sixth's best with
a looser trust check (t [cm]). The first round chose 0.5 cm on the 25- and 200-demo policies
alone, where it hardly decides (il.md's records of 2026-12-24: 96 % of the 200-demo policies'
stack-walking episodes passed it, 4 % of the 25-demo ones); between them it rejected 27 % at
100 demos and 65 % at 50, whose policies then handed over only once the plan had run out,
and il.md's stack-walking at 100 demos fell 6 points below IL alone. 1 cm wins the round:
stack-walking at 100 demos rises to IL alone's score, disturbed stack at 50 and 100 demos
gains 20.0 and 3.3 points, stack at 25 demos gives back one episode (ensemble-tuning-7.md)."""
ROUNDS = {1: FIRST, 2: SECOND, 3: THIRD, 4: FOURTH, 5: FIFTH, 6: SIXTH, 7: SEVENTH}
"""Each round's points; ``--rounds`` picks the ones a table shows (they share records)."""
EARLIER = "h-0.3_w10_l10_r0.5_z20"
"""The records of the rule this one replaced (similarity below -0.3 for 10 steps, rejoin
above 0.5), as the earlier tuning made them, on stack's three conditions: shown, never made
again (its mean and shortfall are over those)."""


def conditions_of(agent: str) -> tuple[str, ...]:
    """The conditions ``agent`` has records of: all but pick-place for the earlier rule."""
    return CONDITIONS[:3] if agent == EARLIER else CONDITIONS


Key = tuple[str, str, int]
"""A record's agent (``ff``, ``il`` or a point's name), condition and policy size."""


def point_name(config: EnsembleConfig) -> str:
    """A point's name: g grasp, h heading, r rejoin distance [cm], w window, t trust [cm];
    c: the rejoin confirms a plan grasp ahead; a approach [steps], s steadiness [cm];
    stay: no rejoin (the policy keeps control once it has it); m moved, n near [cm]; x: the
    heading test counts only once an object has moved."""
    c = config
    trust = "off" if c.trust_distance is None else f"{100 * c.trust_distance:g}"
    heading = "off" if c.heading_distance is None else f"{100 * c.heading_distance:g}"
    return (f"g{100 * c.grasp_distance:g}_h{heading}_w{c.window}"
            f"_r{100 * c.rejoin_distance:g}_t{trust}"
            + ("_c" if c.rejoin_confirms_grasp else "")
            + ("" if c.approach is None else f"_a{c.approach}")
            + ("" if c.steadiness is None else f"_s{100 * c.steadiness:g}")
            + ("" if c.rejoin else "_stay")
            + ("" if c.moved_distance is None
               else f"_m{100 * c.moved_distance:g}n{100 * c.near_distance:g}")
            + ("_x" if c.heading_needs_motion else ""))  # fmt: skip


def round_points(rounds: tuple[int, ...]) -> dict[str, EnsembleConfig]:
    """The points of ``rounds``, by name (a point in two rounds once)."""
    return {point_name(p): p for r in rounds for p in ROUNDS[r]}


ROUND_NOTES = {
    1: "The first six rounds ran on the policies trained on 2026-12-24, lost with their "
    f"machine since. The first round changes one setting at a time from {point_name(PROBE)}.",
    2: f"The second combines changes around the first's best, {point_name(BEST_FIRST)}; c: "
    "the rejoin needs the policy's grasp to confirm a plan grasp ahead.",
    3: f"The third, from the second's best ({point_name(BEST_SECOND)}), judges grasps only on "
    "the plan's final approach (a: steps before a plan grasp), hands over only when the "
    "window's disagreeing headings lie within s [cm] of their mean, and has no chunk-end test "
    "(h off); its records were made again after a fix to the steadiness test, which had "
    "judged the last two or three headings, not the window's.",
    4: f"The fourth, from the third's best ({point_name(BEST_THIRD)}), shortens the window and "
    "lets the policy keep control once it has it (stay: no rejoin).",
    5: f"The fifth, from the fourth's best ({point_name(BEST_FOURTH)}), also hands over at once "
    "when an object the hand has not come within n [cm] of has moved m [cm] from where the "
    "plan put it (the state policy sees every object's pose).",
    6: f"The sixth, from the fifth's best ({point_name(BEST_FIFTH)}), judges the policy's "
    "heading only once an object has moved m from where the plan put it (x); pick-place's "
    "records were made for every point with it.",
    7: f"The seventh, on the IL study's policies as trained again on 2026-12-25 (the first six "
    f"rounds' policies were lost with their machine), loosens the sixth's best "
    f"({point_name(BEST_SIXTH)}) trust check.",
}
"""What each round changes, as its table says it."""


def record_name(agent: str, condition: str, size: int) -> str:
    parts = [agent, condition.replace(", ", "-")] + ([] if agent == "ff" else [str(size)])
    return "-".join(parts)


class Grid:
    """The tuning's records: made (or read from ``results``) as they are asked for."""

    def __init__(
        self,
        study: Study,
        results: Path,
        episodes: int,
        rounds: tuple[int, ...],
        sizes: tuple[int, ...] = SIZES,
    ) -> None:
        self.study, self.results, self.episodes = study, results, episodes
        self.rounds, self.sizes = rounds, sizes
        self.points = round_points(rounds)
        self.records: dict[Key, dict[str, Any] | None] = {}
        self.skipped: list[str] = []
        self._runs: dict[str, Path] = {}  # made (or found) only when a record must be made

    def _inputs(self, condition: str, size: int) -> tuple[Path, Path]:
        """The condition's run and its policy of ``size`` demos, made when missing."""
        task = TRAINED_ON.get(condition, "stack")
        if task not in self._runs:
            self._runs[task] = study_run(task, self.study.results, self.study.work)
        run = self._runs[task]
        policy = ensure_policy(task, run, size, TRAIN_SEED, self.study, checkpoint=True)
        return run, self.study.work / policy["policy"]

    @property
    def shows_earlier_rule(self) -> bool:
        """Whether the earlier rule's records stand in the table: beside the first round's."""
        return 1 in self.rounds

    def record(self, agent: str, condition: str, size: int) -> dict[str, Any] | None:
        """One agent in one condition with one policy (None: another process makes it)."""
        if agent == "ff":
            size = self.sizes[0]  # the plan has no policy: one record per condition
        key = (agent, condition, size)
        if key not in self.records:
            self.records[key] = self._make(key)
        return self.records[key]

    def _make(self, key: Key) -> dict[str, Any] | None:
        agent, condition, size = key
        name = record_name(agent, condition, size)
        path = self.results / f"{name}.json"
        if (cached := cached_record(path)) is not None:
            return cached
        if agent == EARLIER or agent not in (*self.points, "ff", "il"):
            raise SystemExit(f"{path} is missing; {agent!r} records are not made any more")
        kind = AgentKind(agent) if agent in ("ff", "il") else AgentKind.ENSEMBLE
        with claim(f"tuning-{name}", self.study, self.skipped) as held:
            if not held:
                return None
            if (cached := cached_record(path)) is not None:  # made while this process waited
                return cached
            run, policy = self._inputs(condition, size)
            config = EvaluateConfig(
                task=condition.split(",")[0], agent=kind, episodes=self.episodes,
                seeds=(EVAL_SEED,), policy=policy if kind.needs_policy else None,
                annotations=run if kind.needs_annotations else None,
                disturb=DISTURBANCE if "disturbed" in condition else None,
                ensemble=self.points.get(agent, EnsembleConfig()),
            )  # fmt: skip
            log(f"evaluating {name}")
            start = time.perf_counter()
            report = evaluate(config)
            return save_record(path, {
                "success_rate": report.mean,
                "seconds": time.perf_counter() - start,
                "switches_per_episode": float(np.mean(
                    [len(e.log.get("switches", [])) for e in report.episodes])),
                "episodes": [_episode(e.scene_seed, e.success, e.steps, e.log)
                             for e in report.episodes],
            })  # fmt: skip

    def success(self, agent: str) -> float:
        """Mean success over conditions and policies (NaN while a record is elsewhere)."""
        cells = itertools.product(conditions_of(agent), self.sizes)
        rates = [self.record(agent, c, s) for c, s in cells]
        return float(np.mean([r["success_rate"] if r else np.nan for r in rates]))

    def shortfall(self, agent: str) -> float:
        """Mean over cells of how far the agent falls short of the better of FF and IL alone.

        The ensemble is meant to be at least as good as the better of its two parts in every
        condition; a cell where it is better counts 0, not as credit for another.
        """
        gaps = []
        for condition, size in itertools.product(conditions_of(agent), self.sizes):
            cells = [self.record(a, condition, size) for a in (agent, "ff", "il")]
            if any(c is None for c in cells):
                return np.nan
            ours, ff, il = (c["success_rate"] for c in cells if c is not None)
            gaps.append(min(0.0, ours - max(ff, il)))
        return float(np.mean(gaps))

    def score(self, agent: str) -> tuple[float, float, int, float, float]:
        """What the grid maximises: the shortfall first, then the mean success, then of two
        points that tie the one that waits longer before it hands over: the longer window,
        the larger moved distance (none: no such test), the larger near distance."""
        point = self.points[agent]
        moved = math.inf if point.moved_distance is None else point.moved_distance
        return (self.shortfall(agent), self.success(agent), point.window, moved,
                point.near_distance)  # fmt: skip

    def plan_alone(self, condition: str) -> dict[int, bool]:
        """Whether the plan alone succeeds on each scene of ``condition``."""
        ff = self.record("ff", condition, self.sizes[0])
        assert ff is not None
        return {e["scene_seed"]: e["success"] for e in ff["episodes"]}


def _episode(scene: int, success: bool, steps: int, log: dict[str, Any]) -> dict[str, Any]:
    """What a record keeps of one episode."""
    kept = {"scene_seed": scene, "success": success, "steps": steps,
            "switches": [[s["step"], s["to"], s["plan_index"], s["reason"]]
                         for s in log.get("switches", [])]}  # fmt: skip
    for field in ("il_steps", "ff_steps", "trust", "disturbance"):
        if field in log:
            kept[field] = log[field]
    return kept


def run_grid(grid: Grid) -> list[str]:
    """Every record: the baselines, the grid. Returns the table's agents, points best first."""
    for agent in ("ff", "il"):
        grid.success(agent)
    scores = {name: grid.score(name) for name in grid.points}
    ranked = sorted(scores, key=lambda n: tuple(np.nan_to_num(scores[n], nan=-np.inf)))
    return ["ff", "il", *reversed(ranked), *([EARLIER] if grid.shows_earlier_rule else [])]


def markdown(grid: Grid, agents: list[str], command: str) -> str:
    """The table: every agent's success per condition and policy, the points best first."""
    head = " | ".join(f"{c}, {s} demos" for c in CONDITIONS for s in grid.sizes)
    default = point_name(EnsembleConfig())
    lines = [
        "# The ensemble's switching rule",
        "",
        f"Command: `{command}`  ",
        f"The ensemble of the IL study's stack policies (the default recipe at "
        f"{', '.join(map(str, grid.sizes[:-1]))} and {grid.sizes[-1]} demos, training seed "
        f"{TRAIN_SEED}) with the stack "
        f"run's best annotation; {grid.episodes} episodes per cell on evaluation seed "
        f"{EVAL_SEED}, apart from every reported evaluation's; pick-place: the pick-place run's "
        "policies and best annotation. Disturbed: one block moved "
        f"{DISTURBANCE.distance * 100:g} cm before the robot touches it (`evaluate "
        "--disturb`). Success [%], switches per episode in brackets. A point's name: g "
        "`grasp_distance`, h `heading_distance`, r `rejoin_distance` [cm], w `window` "
        "[steps], t `trust_distance` [cm] (off: no trust check); the others at their defaults"
        " (lookahead 60, lookback 20, rejoin horizon 20, cooldown 5, trust lead 10). "
        "Shortfall: the mean over the cells of how far the ensemble falls below the better of"
        " FF and IL alone (a cell above counts 0); the "
        "points are ranked by it, then by their mean, then by the longer window, the larger "
        "m, the larger n (the point that waits longer before it hands over). "
        + " ".join(ROUND_NOTES[r] for r in grid.rounds)
        + f" The default: {default}."
        + (
            f" Last row: the rule this one replaced ({EARLIER}: the similarity of the two "
            "actions below -0.3 for 10 steps, over a 10-goal lookahead), its records as the "
            "earlier tuning made them."
            if grid.shows_earlier_rule
            else ""
        ),
        "",
        f"| agent | {head} | mean | shortfall |",
        "|---|" + "---:|" * (len(CONDITIONS) * len(grid.sizes) + 2),
    ]
    for agent in agents:
        cells = []
        for condition, size in itertools.product(CONDITIONS, grid.sizes):
            if condition not in conditions_of(agent):
                cells.append("-")
                continue
            r = grid.record(agent, condition, size)
            assert r is not None
            switches = "" if agent in ("ff", "il") else f" ({r['switches_per_episode']:.2f})"
            cells.append(f"{100 * r['success_rate']:.1f}{switches}")
        ensemble = agent not in ("ff", "il")
        shortfall = f"{100 * grid.shortfall(agent):.1f}" if ensemble else "-"
        shown = f"**{agent}**" if agent == default else agent
        lines.append(
            f"| {shown} | {' | '.join(cells)} | {100 * grid.success(agent):.1f} | {shortfall} |"
        )
    # the default's doings, or, in a table of rounds without it, those of the table's best
    shown = default if default in grid.points else agents[2]
    return "\n".join(lines + ["", *handovers(grid, shown, shown == default)]) + "\n"


def handovers(grid: Grid, agent: str, default: bool) -> list[str]:
    """What ``agent`` did per cell, on the scenes where the plan alone fails or succeeds."""
    lines = [
        f"## What {'the default' if default else 'the best point'} ({agent}) did",
        "",
        "Per cell, on the scenes where the plan alone fails and where it succeeds (the FF "
        "record's outcome on the same scene; episodes in brackets): switches per episode (to "
        "IL and back), steps under IL and under the plan per episode, why control went to IL "
        "(disagreement / plan ended / object moved), the episodes whose policy passed the "
        "trust check (and how far from the plan's first grasp the policy placed it [cm]: "
        "median, 90th percentile), and how often the ensemble succeeded where the plan alone "
        "failed, and failed where it succeeded.",
        "",
        "| cell | switches, plan fails | switches, plan succeeds | IL / plan steps | to IL: "
        "disagreement / plan ended / object moved | trusted | trust distance | rescued | lost |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for condition, size in itertools.product(CONDITIONS, grid.sizes):
        ours = grid.record(agent, condition, size)
        assert ours is not None
        plan = grid.plan_alone(condition)
        episodes = ours["episodes"]
        h = count_handovers(episodes, [plan[e["scene_seed"]] for e in episodes])
        reasons = [s[3] for e in episodes for s in e["switches"] if s[1] == "il"]
        placed = [e["trust"]["distance"] for e in episodes if e["trust"]["distance"] is not None]
        spread = f"{100 * np.median(placed):.2f}, {100 * np.percentile(placed, 90):.2f}"
        il = np.mean([e["il_steps"] for e in episodes])
        ff = np.mean([e["ff_steps"] for e in episodes])
        cells = [
            f"{np.mean(v):.2f} ({len(v)})" if v else "-"
            for v in (h.switches[False], h.switches[True])
        ]
        lines.append(
            f"| {condition}, {size} demos | {' | '.join(cells)} | {il:.0f} / {ff:.0f} | "
            f"{reasons.count('disagreement')} / {reasons.count('plan ended')} / "
            f"{reasons.count('object moved')} | "
            f"{h.trusted} of {len(episodes)} | {spread} | {h.rescued} of {len(h.switches[False])} "
            f"| {h.lost} of {len(h.switches[True])} |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=30, help="episodes per cell")
    parser.add_argument(
        "--rounds",
        type=comma_separated_ints,
        default=(1, 2, 3, 4, 5, 6),
        help="the rounds whose points the table shows (default 1-6: the "
        "first six, on the policies of 2026-12-24; 7 is made with --sizes "
        "25,50,100,200 into its own --results and --out, see the doc)",
    )
    parser.add_argument(
        "--sizes",
        type=comma_separated_ints,
        default=SIZES,
        help="the policies' demo counts (default 25,200)",
    )
    parser.add_argument("--results", type=Path, default=Path("benchmarks/results/ensemble-tuning"))
    add_run_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/ensemble-tuning.md"))
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    args = parser.parse_args()
    if unknown := sorted(set(args.rounds) - set(ROUNDS)):
        parser.error(f"--rounds: no round {unknown}; the rounds are {sorted(ROUNDS)}")
    if args.nice:
        os.nice(19)
    study = Study(("stack", "pick-place"), (STUDY_DEMOS,), (TRAIN_SEED,), args.episodes,
                  None, None, args.study, args.work, False)  # fmt: skip
    grid = Grid(study, args.results, args.episodes, args.rounds, args.sizes)
    agents = run_grid(grid)
    if grid.skipped:
        raise SystemExit(
            f"{len(grid.skipped)} records are being made by other processes: rerun later"
        )
    command = shlex.join(["python", "benchmarks/ensemble_tuning.py", *study_arguments()])
    text = markdown(grid, agents, command)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
