"""Choose the ensemble's switching rule (paper §III-E) on scenes no evaluation reports.

    python benchmarks/ensemble_tuning.py        # -> benchmarks/results/ensemble-tuning.md

The ensemble runs the feed-forward plan and hands control to the IL policy when their
agreement (the best similarity over the plan's next ``lookahead`` goals) stays below
``handover_tau`` for ``window`` steps, or when the plan has run out unsolved; it rejoins the
plan at the first point near the plan's index whose attach and recorded actions agree with
the policy beyond ``rejoin_tau``. The paper gives no values. This grid runs the ensemble of
the IL study's stack policies (``benchmarks/il_benchmark.py``: the default recipe at 25 and
200 demos, training seed 0; trained when missing) with the stack run's best annotation in
three conditions: ``stack``, ``stack-walking`` and ``stack`` with a 5 cm disturbance
(``evaluate --disturb 0.05``), ``--episodes`` episodes each, all on evaluation seed 300:
apart from the IL study's (0-2), the IL ablation's (100-102) and the earlier tuning's
(200-201). IL alone and the plan alone (FF) run on the same scenes for reference. Of the grid
and the earlier rule's settings (one τ = -0.3 for both decisions, window 10, no lookahead;
with today's plan-ended handover, fresh-goal comparison and first-point rejoin), the point
that falls least short of the better of FF and IL alone, cell by cell (then: the best mean),
becomes :class:`~demoforge.policy.ensemble.EnsembleConfig`'s default; if it has a
lookahead, the same point without one stands beside it.

Plan (measured: an episode takes about 0.7 s of one core): 22 points x 3 conditions x 2
policies x 30 episodes and the two baselines, about 100 core-minutes; start it once per free
core to share it (each record is claimed while it is made). Each record is kept in
``--results`` and skipped when it is there.
"""

from __future__ import annotations

import argparse
import itertools
import os
import shlex
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from il_benchmark import (
    DISTURBANCE,
)
from study_cells import (
    STUDY_DEMOS,
    Study,
    add_run_arguments,
    cached_record,
    claim,
    ensure_policy,
    log,
    save_record,
    study_run,
)

from demoforge.policy.ensemble import EnsembleConfig
from demoforge.policy.evaluate import AgentKind, EvaluateConfig, evaluate

SIZES = (25, 200)
TRAIN_SEED = 0
EVAL_SEED = 300
CONDITIONS = ("stack", "stack-walking", "stack, disturbed")
GRID = [
    EnsembleConfig(handover_tau=tau, window=window, rejoin_tau=rejoin, lookahead=10)
    for window, tau, rejoin in [
        *itertools.product((10, 20, 5, 3), (0.2, 0.3), (0.5, 0.95)),
        # the first 16 ranked the most reluctant to hand over best: below them, too
        *itertools.product((10, 20), (-0.3, 0.0), (0.5,)),
    ]
]
EARLIER = EnsembleConfig(handover_tau=-0.3, window=10, lookahead=0, rejoin_tau=-0.3)


Key = tuple[str, str, int]
"""A record's agent (``ff``, ``il`` or a grid point's name), condition and policy size."""


def point_name(config: EnsembleConfig) -> str:
    """A grid point's name: h handover_tau, w window, l lookahead, r rejoin_tau, z horizon."""
    c = config
    return (f"h{c.handover_tau:g}_w{c.window}_l{c.lookahead}_r{c.rejoin_tau:g}"
            f"_z{c.rejoin_horizon}")  # fmt: skip


class Grid:
    """The tuning's records: made (or read from ``results``) as they are asked for."""

    def __init__(self, study: Study, results: Path, episodes: int) -> None:
        self.study, self.results, self.episodes = study, results, episodes
        self.records: dict[Key, dict[str, Any] | None] = {}
        self.skipped: list[str] = []
        self._run: Path | None = None  # made (or found) only when a record must be made

    def _inputs(self, size: int) -> tuple[Path, Path]:
        """The stack run and the policy of ``size`` demos, made when missing."""
        if self._run is None:
            self._run = study_run("stack", self.study.results, self.study.work)
        policy = ensure_policy("stack", self._run, size, TRAIN_SEED, self.study, checkpoint=True)
        return self._run, self.study.work / policy["policy"]

    def record(self, agent: str, condition: str, size: int) -> dict[str, Any] | None:
        """One agent in one condition with one policy (None: another process makes it)."""
        if agent == "ff":
            size = SIZES[0]  # the plan has no policy: one record per condition
        key = (agent, condition, size)
        if key not in self.records:
            self.records[key] = self._make(key)
        return self.records[key]

    def _make(self, key: Key) -> dict[str, Any] | None:
        agent, condition, size = key
        name = "-".join([agent, condition.replace(", ", "-")] + ([] if agent == "ff" else
                                                                 [str(size)]))  # fmt: skip
        path = self.results / f"{name}.json"
        if (cached := cached_record(path)) is not None:
            return cached
        kind = AgentKind(agent) if agent in ("ff", "il") else AgentKind.ENSEMBLE
        run, policy = self._inputs(size)
        config = EvaluateConfig(
            task=condition.split(",")[0], agent=kind, episodes=self.episodes,
            seeds=(EVAL_SEED,), policy=policy if kind.needs_policy else None,
            annotations=run if kind.needs_annotations else None,
            disturb=DISTURBANCE if "disturbed" in condition else None,
            ensemble=POINTS.get(agent, EnsembleConfig()),
        )  # fmt: skip
        with claim(f"tuning-{name}", self.study, self.skipped) as held:
            if not held:
                return None
            if (cached := cached_record(path)) is not None:  # made while this process waited
                return cached
            log(f"evaluating {name}")
            start = time.perf_counter()
            report = evaluate(config)
            switches = [e.log.get("switches", []) for e in report.episodes]
            return save_record(path, {
                "success_rate": report.mean,
                "seconds": time.perf_counter() - start,
                "switches_per_episode": float(np.mean([len(s) for s in switches])),
                "episodes": [{"scene_seed": e.scene_seed, "success": e.success, "steps": e.steps,
                              "switches": [[s["step"], s["to"], s["reason"]] for s in sw]}
                             | ({"disturbance": e.log["disturbance"]}
                                if "disturbance" in e.log else {})
                             for e, sw in zip(report.episodes, switches, strict=True)],
            })  # fmt: skip

    def success(self, agent: str) -> float:
        """Mean success over conditions and policies (NaN while a record is elsewhere)."""
        rates = [self.record(agent, c, s) for c, s in itertools.product(CONDITIONS, SIZES)]
        return float(np.mean([r["success_rate"] if r else np.nan for r in rates]))

    def shortfall(self, agent: str) -> float:
        """Mean over cells of how far the agent falls short of the better of FF and IL alone.

        The ensemble is meant to be at least as good as the better of its two parts in every
        condition; a cell where it is better counts 0, not as credit for another.
        """
        gaps = []
        for condition, size in itertools.product(CONDITIONS, SIZES):
            cells = [self.record(a, condition, size) for a in (agent, "ff", "il")]
            if any(c is None for c in cells):
                return np.nan
            ours, ff, il = (c["success_rate"] for c in cells if c is not None)
            gaps.append(min(0.0, ours - max(ff, il)))
        return float(np.mean(gaps))

    def score(self, agent: str) -> tuple[float, float]:
        """What the grid maximises: the shortfall first, then the mean success."""
        return self.shortfall(agent), self.success(agent)


POINTS = {point_name(p): p for p in [*GRID, EARLIER]}


def run_grid(grid: Grid) -> list[str]:
    """Every record: the baselines, the grid, the earlier rule, the best without lookahead.

    Returns the agents of the table: the baselines, then the points best first.
    """
    for agent in ("ff", "il"):
        grid.success(agent)
    scores = {point_name(p): grid.score(point_name(p)) for p in GRID}
    scores[point_name(EARLIER)] = grid.score(point_name(EARLIER))
    best = POINTS[max(scores, key=lambda n: tuple(np.nan_to_num(scores[n], nan=-np.inf)))]
    if best.lookahead:
        blind = EnsembleConfig(**{**asdict(best), "lookahead": 0})
        POINTS[point_name(blind)] = blind
        scores[point_name(blind)] = grid.score(point_name(blind))
    ranked = sorted(scores, key=lambda n: tuple(np.nan_to_num(scores[n], nan=-np.inf)))
    return ["ff", "il", *reversed(ranked)]


def markdown(grid: Grid, agents: list[str], command: str) -> str:
    """The table: every agent's success per condition and policy, the points best first."""
    head = " | ".join(f"{c}, {s} demos" for c in CONDITIONS for s in SIZES)
    lines = [
        "# The ensemble's switching rule",
        "",
        f"Command: `{command}`  ",
        f"The ensemble of the IL study's stack policies (the default recipe at {SIZES[0]} and "
        f"{SIZES[1]} demos, training seed {TRAIN_SEED}) with the stack run's best annotation; "
        f"{grid.episodes} episodes per cell on evaluation seed {EVAL_SEED}, apart from every "
        f"reported evaluation's. Disturbed: one block moved {DISTURBANCE.distance * 100:g} cm "
        "before the robot touches it (`evaluate --disturb`). Success [%], switches per episode in "
        "brackets. A point's name: h `handover_tau`, w `window`, l `lookahead`, r "
        f"`rejoin_tau`, z `rejoin_horizon`. Shortfall: the mean over the cells of how far the "
        "ensemble falls below the better of FF and IL alone (a cell above counts 0); the "
        "points are ranked by it, then by their mean. The default: "
        f"{point_name(EnsembleConfig())}; the earlier rule: {point_name(EARLIER)}.",
        "",
        f"| agent | {head} | mean | shortfall |",
        "|---|" + "---:|" * (len(CONDITIONS) * len(SIZES) + 2),
    ]
    for agent in agents:
        cells = []
        for condition, size in itertools.product(CONDITIONS, SIZES):
            r = grid.record(agent, condition, size)
            assert r is not None
            switches = f" ({r['switches_per_episode']:.1f})" if agent in POINTS else ""
            cells.append(f"{100 * r['success_rate']:.1f}{switches}")
        shortfall = f"{100 * grid.shortfall(agent):.1f}" if agent in POINTS else "-"
        lines.append(
            f"| {agent} | {' | '.join(cells)} | {100 * grid.success(agent):.1f} | {shortfall} |"
        )
    return "\n".join(lines + ["", *handovers(grid, point_name(EnsembleConfig()))]) + "\n"


def handovers(grid: Grid, agent: str) -> list[str]:
    """When ``agent`` switches: per cell, on the scenes where the plan alone fails or succeeds."""
    lines = [
        f"## When the default ({agent}) switches",
        "",
        "Switches per episode (to IL and back) on the scenes where the plan alone fails and "
        "where it succeeds (the FF record's outcome on the same scene; episodes in brackets), "
        "why control went to IL, and how often the ensemble then succeeded where the plan "
        "alone failed.",
        "",
        "| cell | plan fails | plan succeeds | to IL: disagreement / plan ended | rescued |",
        "|---|---:|---:|---:|---:|",
    ]
    for condition, size in itertools.product(CONDITIONS, SIZES):
        ours, ff = grid.record(agent, condition, size), grid.record("ff", condition, size)
        assert ours is not None and ff is not None
        plan = {e["scene_seed"]: e["success"] for e in ff["episodes"]}
        split: dict[bool, list[int]] = {False: [], True: []}
        reasons = [s[2] for e in ours["episodes"] for s in e["switches"] if s[1] == "il"]
        for e in ours["episodes"]:
            split[plan[e["scene_seed"]]].append(len(e["switches"]))
        rescued = sum(e["success"] and not plan[e["scene_seed"]] for e in ours["episodes"])
        cells = [f"{np.mean(v):.2f} ({len(v)})" if v else "-" for v in (split[False], split[True])]
        lines.append(
            f"| {condition}, {size} demos | {' | '.join(cells)} | "
            f"{reasons.count('disagreement')} / {reasons.count('plan ended')} | "
            f"{rescued} of {len(split[False])} |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=30, help="episodes per cell")
    parser.add_argument("--results", type=Path, default=Path("benchmarks/results/ensemble-tuning"))
    add_run_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/ensemble-tuning.md"))
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    args = parser.parse_args()
    if args.nice:
        os.nice(19)
    study = Study(("stack",), (STUDY_DEMOS,), (TRAIN_SEED,), args.episodes, None, None,
                  args.study, args.work, False)  # fmt: skip
    grid = Grid(study, args.results, args.episodes)
    agents = run_grid(grid)
    if grid.skipped:
        raise SystemExit(
            f"{len(grid.skipped)} records are being made by other processes: rerun later"
        )
    command = shlex.join(["python", "benchmarks/ensemble_tuning.py", *sys.argv[1:]])
    text = markdown(grid, agents, command)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
