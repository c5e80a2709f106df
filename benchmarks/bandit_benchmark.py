"""Benchmark the annotation bandit (paper §III-D): decision latency and successes per rollout.

Run from the repository root:

    .venv/bin/python benchmarks/bandit_benchmark.py --nice   # the study (~40 min on 2 cores)
    .venv/bin/python benchmarks/bandit_benchmark.py --quick  # smoke run (~10 s)

Writes a markdown report (default ``benchmarks/results/bandit.md``). Every run is a line of
``benchmarks/results/bandit/runs.jsonl``, written as it ends: a stopped study goes on where it
stopped, and the report is rebuilt from the records (only the latency is measured anew).

Simulated annotations: annotation ``j`` of seed ``s`` has a true success rate drawn from a
population ``Beta(a, b)``; its ``i``-th rollout succeeds iff the ``i``-th uniform of its
own stream is below that rate. All methods see the same annotations in the same order and
the same outcome streams (common random numbers), and run until ``--goal`` successes. Each
decision has a generator of its own step, and a Thompson draw takes each arm's sample from a
uniform of its step and annotation: two rules stay paired until their arms differ.

The cost table prices the paper's rule and the cost-aware one (``--bandit cost-aware``) at
three price ratios (:data:`SCENARIOS`): what a new annotation costs, in rollouts, decides
how often the cost-aware rule asks for one. F's token count is estimated from our own two
prompts on the scripted stack demo (text at 4 characters a token, 255 tokens a 128-pixel
image as GPT-4o counts them); the completion size and the latencies are assumptions, and a
real run measures its own.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from provenance import study_header

from demoforge.generate.bandit import (
    BanditConfig,
    BanditState,
    CostModel,
    Decision,
    VirtualSampler,
    decide,
    record_new_annotation,
    update,
)
from demoforge.generate.bandit.cost import ROBOT_HOUR_PRICE_USD, SIMULATION_HOUR_PRICE_USD
from demoforge.llm.cost import estimate_cost

POPULATIONS: dict[str, tuple[float, float]] = {
    "poor": (1.0, 5.0),  # mean 0.17
    "medium": (1.5, 2.0),  # mean 0.43
    "good": (3.0, 1.6),  # mean 0.65
}
METHODS = ("no_rl", "ts_fixed3", "full")
METHOD_TITLES = {
    "no_rl": "always new annotation (No RL)",
    "ts_fixed3": "TS over 3 fixed annotations",
    "full": "bandit + add decision (full)",
}


F_CALLS = 2  # F's two queries per annotation (no repairs in the simulation)
F_COMPLETION_TOKENS = 1200  # both replies together; an assumption
IMAGE_TOKENS = 255  # a 128 x 128 image at GPT-4o's detail: 85 + 170 for its one tile
SIM_ROLLOUT_S = 0.532  # the median stack rollout of benchmarks/results/throughput.md


def f_prompt_tokens(task: str = "stack") -> int:
    """Estimated prompt tokens of F's two queries on the scripted demo of seed 0."""
    from scipy.spatial.transform import Rotation

    from demoforge.annotate.llm import LLMAnnotatorConfig
    from demoforge.annotate.llm_queries import annotation_query, keyframe_query
    from demoforge.annotate.summary import sample_timesteps
    from demoforge.data.sources import record_expert_demo
    from demoforge.envs import make_env
    from demoforge.llm.prompts import load_prompt

    env = make_env(task, render_on_reset=False)
    try:
        demo = record_expert_demo(env, 0, images=False)
        description = env.spec.description
    finally:
        env.close()
    home, config, last = (
        Rotation.from_quat(demo.eef_poses[0, 3:7]),
        LLMAnnotatorConfig(),
        len(demo) - 1,
    )
    shown = sample_timesteps(len(demo), config.every, config.jitter, np.random.default_rng(0))
    first = keyframe_query(
        load_prompt("keyframes"), demo, shown,
        task_description=description, home=home, every=config.every,
    )  # fmt: skip
    selected = [int(t) for t in np.linspace(0, last, config.max_images).astype(int)]
    second = annotation_query(
        load_prompt("annotation"), demo, selected,
        task_description=description, home=home, max_images=config.max_images,
    )  # fmt: skip
    queries = (first, second)
    characters = sum(len(q.system) + len(q.user) for q in queries)
    return characters // 4 + sum(len(q.image_steps) for q in queries) * IMAGE_TOKENS


def scenarios(prompt_tokens: int) -> dict[str, CostModel]:
    """The cost table's three price ratios."""
    gpt4o = estimate_cost("gpt-4o", prompt_tokens, F_COMPLETION_TOKENS)
    assert gpt4o is not None
    return {
        "simulation, GPT-4o": CostModel(
            rollout_s=SIM_ROLLOUT_S, annotation_s=15.0, annotation_usd=gpt4o,
            hour_price_usd=SIMULATION_HOUR_PRICE_USD,
        ),
        "robot (60 s rollouts), GPT-4o": CostModel(
            rollout_s=60.0, annotation_s=15.0, annotation_usd=gpt4o,
            hour_price_usd=ROBOT_HOUR_PRICE_USD,
        ),
        "simulation, free local model": CostModel(
            rollout_s=SIM_ROLLOUT_S, annotation_s=30.0, annotation_usd=0.0,
            hour_price_usd=SIMULATION_HOUR_PRICE_USD,
        ),
    }  # fmt: skip


class AnnotationPool:
    """Annotations made on demand from a Beta population; rollouts with per-annotation CRN."""

    def __init__(self, population: tuple[float, float], seed: int) -> None:
        self._rng = np.random.default_rng([seed, 0])
        self._population = population
        self._seed = seed
        self.rates: list[float] = []
        self._outcomes: list[np.random.Generator] = []

    def new(self) -> int:
        self.rates.append(float(self._rng.beta(*self._population)))
        self._outcomes.append(np.random.default_rng([self._seed, 1, len(self.rates)]))
        return len(self.rates) - 1

    def rollout(self, annotation: int) -> bool:
        return bool(self._outcomes[annotation].random() < self.rates[annotation])

    def thompson(self, state: BanditState, arms: list[int], step: int) -> int:
        """Thompson sampling with per-annotation common random numbers.

        The same draw as :func:`select_arm` in distribution (the argmax of posterior samples),
        but each arm's sample is the Beta quantile of a uniform fixed by the seed, the step
        and the arm's annotation: two rules whose arms differ by one annotation still draw
        the same samples for the arms they share, so their runs stay paired.
        """
        from scipy import stats

        alpha, beta = state.posterior_params()
        u = np.array([np.random.default_rng([self._seed, 2, step, a]).random() for a in arms])
        return int(np.argmax(stats.beta.ppf(u, alpha, beta)))


# method, population, seed, goal, annotation cost, k, max_simulated_steps, charge_z
RunKey = tuple[str, str, int, int, float, int, int, float]


@dataclass(frozen=True)
class RunResult:
    """One run's record (a line of the records' ``runs.jsonl``)."""

    method: str
    population: str
    seed: int
    successes: int
    rollouts: int
    annotations: int
    annotation_cost: float  # what the rule charged a new annotation, in rollouts
    k: int  # the bandit's virtual runs per decision
    max_steps: int  # its max_simulated_steps
    charge_z: float  # the cost-aware rule's noise allowance (BanditConfig.charge_z)

    @property
    def key(self) -> RunKey:
        config = BanditConfig(self.k, max_simulated_steps=self.max_steps, charge_z=self.charge_z)
        return job_key(Job(self.method, self.population, self.seed, self.successes, config,
                           self.annotation_cost))  # fmt: skip

    def cost_per_success(self, cost: float) -> float:
        """Rollouts plus annotations at ``cost`` rollouts each, per success."""
        return (self.rollouts + cost * self.annotations) / self.successes

    @property
    def success_rate(self) -> float:
        return self.successes / self.rollouts


def run_no_rl(pool: AnnotationPool, goal: int, seed: int, config: BanditConfig) -> tuple[int, int]:
    rollouts = successes = 0
    while successes < goal:
        rollouts += 1
        successes += pool.rollout(pool.new())
    return rollouts, len(pool.rates)


def run_ts_fixed(
    pool: AnnotationPool, goal: int, seed: int, config: BanditConfig
) -> tuple[int, int]:
    arms = [pool.new() for _ in range(3)]
    state = BanditState((0,) * 3, (0,) * 3)
    rollouts = successes = 0
    while successes < goal:
        arm = pool.thompson(state, arms, rollouts)
        ok = pool.rollout(arms[arm])
        state = update(state, arm, ok)
        rollouts += 1
        successes += ok
    return rollouts, len(arms)


def run_full(
    pool: AnnotationPool,
    goal: int,
    seed: int,
    config: BanditConfig,
    annotation_cost: float = 0.0,
    decider: Callable[..., Decision] = decide,
) -> tuple[int, int]:
    """The paper's bandit; ``decider``: :func:`decide`, or one that looks at its decisions."""
    arms: list[int] = []
    state = BanditState()
    rollouts = successes = 0
    while successes < goal:
        # A generator per step: two rules in the same state decide alike.
        rng = np.random.default_rng([seed, 3, rollouts])
        decision = decider(state, goal - successes, rng, config, annotation_cost)
        if decision.arm is None:
            annotation = pool.new()
            ok = pool.rollout(annotation)
            state = record_new_annotation(state, ok)
            if ok:
                arms.append(annotation)
        else:
            arm = pool.thompson(state, arms, rollouts)
            ok = pool.rollout(arms[arm])
            state = update(state, arm, ok)
        rollouts += 1
        successes += ok
    return rollouts, len(pool.rates)


RUNNERS: dict[str, Callable[[AnnotationPool, int, int, BanditConfig], tuple[int, int]]] = {
    "no_rl": run_no_rl,
    "ts_fixed3": run_ts_fixed,
    "full": run_full,
}


@dataclass(frozen=True)
class Job:
    """One run to make: a method on a population's seed, until ``goal`` successes."""

    method: str
    population: str
    seed: int
    goal: int
    config: BanditConfig
    annotation_cost: float = 0.0


def job_key(job: Job) -> RunKey:
    """What identifies a run among the records (the cost rounded: it is recomputed)."""
    return (job.method, job.population, job.seed, job.goal, round(job.annotation_cost, 6),
            job.config.n_virtual_runs, job.config.max_simulated_steps,
            job.config.charge_z)  # fmt: skip


def run_one(job: Job) -> RunResult:
    pool = AnnotationPool(POPULATIONS[job.population], job.seed)
    if job.annotation_cost:
        rollouts, annotations = run_full(pool, job.goal, job.seed, job.config, job.annotation_cost)
    else:
        rollouts, annotations = RUNNERS[job.method](pool, job.goal, job.seed, job.config)
    return RunResult(job.method, job.population, job.seed, job.goal, rollouts, annotations,
                     job.annotation_cost, job.config.n_virtual_runs,
                     job.config.max_simulated_steps, job.config.charge_z)  # fmt: skip


def read_records(path: Path) -> dict[RunKey, RunResult]:
    """The runs recorded at ``path``, by key; a line torn by a crash is skipped, and so is
    one of an older layout."""
    records = {}
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                result = RunResult(**json.loads(line))
            except (json.JSONDecodeError, TypeError):
                continue
            records[result.key] = result
    return records


def append_record(path: Path, result: RunResult) -> None:
    """Add one run to the records, on disk before the next one starts."""
    with path.open("a") as f:
        f.write(json.dumps(asdict(result)) + "\n")
        f.flush()
        os.fsync(f.fileno())


# -- latency -------------------------------------------------------------------------------


def latency_state(n_arms: int, seed: int = 0) -> BanditState:
    rng = np.random.default_rng(seed)
    s = tuple(int(v) for v in rng.integers(0, 30, n_arms))
    f = tuple(int(v) for v in rng.integers(0, 30, n_arms))
    return BanditState(s, f, annotation_attempts=n_arms + 5, annotation_successes=n_arms)


def measure_latency(n_arms: int, sampler: VirtualSampler, repeats: int) -> dict[str, float]:
    state = latency_state(n_arms)
    config = BanditConfig(n_virtual_runs=1000, max_simulated_steps=1000, sampler=sampler)
    n_remaining = math.ceil(1000 * float(state.posterior_means().max()))  # T = 1000
    decide(state, n_remaining, np.random.default_rng(99), config)  # warm-up (tables, caches)
    times, e_t, e_add = [], [], []
    for r in range(repeats):
        start = time.perf_counter()
        d = decide(state, n_remaining, np.random.default_rng(r), config)
        times.append(time.perf_counter() - start)
        e_t.append(d.e_t)
        e_add.append(d.e_add)
        assert d.simulated_steps == 1000, d
    return {
        "median_ms": 1e3 * statistics.median(times),
        "min_ms": 1e3 * min(times),
        "e_t": statistics.mean(e_t),
        "e_add_minus_e_t": statistics.mean(a - b for a, b in zip(e_add, e_t, strict=True)),
    }


# -- report --------------------------------------------------------------------------------


def machine_description() -> str:
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = Path("/proc/loadavg").read_text().split()[0]
    except OSError:
        load = "unknown"
    return (
        f"{os.cpu_count()} logical CPUs (nproc), {model}; Python {platform.python_version()}, "
        f"numpy {np.__version__}, {platform.system()} {platform.release()}; "
        f"1-min load average when the report was written: {load}"
    )


def dollars(values: list[float]) -> str:
    """Mean ± std of USD amounts, to two significant digits of the mean."""
    mean = statistics.mean(values)
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    digits = max(2, 1 - math.floor(math.log10(abs(mean)))) if mean else 2
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def mean_std(values: list[float], digits: int = 3) -> str:
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.mean(values):.{digits}f} ± {std:.{digits}f}"


def render(
    arguments: Sequence[str],
    args: argparse.Namespace,
    latency: list[tuple[int, VirtualSampler, int, dict[str, float]]],
    results: list[RunResult],
    started: float,
    prices: dict[str, CostModel],
    prompt_tokens: int,
) -> str:
    lines = [
        "# Annotation bandit benchmark (paper §III-D)"
        + (" (QUICK SMOKE RUN: not the study)" if args.quick else ""),
        "",
        *study_header("bandit_benchmark.py", arguments, started),
        "",
        "## Decision latency",
        "",
        f"Measured by this invocation on {machine_description()}. "
        "One `decide()` call (k = 1000 virtual runs, T = 1000 simulated steps, m = 200 prior "
        "samples), arms with random counts s, f in [0, 30); median of the repeats, one process.",
        "",
        "| arms | virtual sampler | repeats | median [ms] | min [ms] | E_T | E_add - E_T |",
        "|---:|---|---:|---:|---:|---:|---:|",
    ]
    for n_arms, sampler, repeats, row in latency:
        lines.append(
            f"| {n_arms} | {sampler.value} | {repeats} | {row['median_ms']:.0f} | "
            f"{row['min_ms']:.0f} | {row['e_t']:.1f} | {row['e_add_minus_e_t']:+.2f} |"
        )
    lines += [
        "",
        "## Successes per rollout",
        "",
        f"Each run continues until {args.goal} successes; mean ± std over {args.seeds} seeds "
        "(seeds 0..n-1, the same annotations and outcome streams for every method). "
        "Success rate = successes / rollouts; rollouts include every new annotation's first "
        "try. 'annotations' counts the annotations made (LLM calls) by the full method.",
        "",
        "| population (true rates) | mean rate | "
        + " | ".join(METHOD_TITLES[m] for m in METHODS)
        + " | full: annotations | full: rollouts |",
        "|---|---:|" + "---:|" * len(METHODS) + "---:|---:|",
    ]
    for population, (a, b) in POPULATIONS.items():
        cells = []
        for method in METHODS:
            rates = [
                r.success_rate for r in results if (r.method, r.population) == (method, population)
            ]
            cells.append(mean_std(rates))
        full = [r for r in results if (r.method, r.population) == ("full", population)]
        annotations = mean_std([float(r.annotations) for r in full], 1)
        rollouts = mean_std([float(r.rollouts) for r in full], 1)
        lines.append(
            f"| {population}: Beta({a:g}, {b:g}) | {a / (a + b):.3f} | "
            + " | ".join(cells)
            + f" | {annotations} | {rollouts} |"
        )
    lines += [
        "",
        f"Bandit config for the full method: k = {args.k}, m = 200, "
        f"max_simulated_steps = {args.max_steps}, sampler = logit_normal.",
        "",
        *cost_table(args, results, prices, prompt_tokens),
        *noise_allowance_table(args, results, prices),
    ]
    return "\n".join(lines)


def runs_of(
    results: list[RunResult], method: str, population: str, cost: float = 0.0, z: float = 0.0
) -> list[RunResult]:
    """One cell's runs by seed: the paper's (``full``) or the cost-aware rule's at ``cost``
    and ``charge_z`` ``z``."""
    if method == "full":
        cell = [r for r in results if (r.method, r.population) == ("full", population)]
    else:
        cell = [r for r in results if (r.method, r.population, r.annotation_cost, r.charge_z)
                == (method, population, cost, z)]  # fmt: skip
    return sorted(cell, key=lambda r: r.seed)


def paired_change(
    aware: list[RunResult], paper: list[RunResult], cost: float
) -> tuple[list[float], float, float]:
    """Each seed's change of cost per success [%], the cost-aware rule against the paper's;
    their mean and its standard error."""
    change = [100 * (o.cost_per_success(cost) / t.cost_per_success(cost) - 1)
              for o, t in zip(aware, paper, strict=True)]  # fmt: skip
    error = statistics.stdev(change) / math.sqrt(len(change)) if len(change) > 1 else 0.0
    return change, statistics.mean(change), error


def cost_table(
    args: argparse.Namespace,
    results: list[RunResult],
    prices: dict[str, CostModel],
    prompt_tokens: int,
) -> list[str]:
    """The paper's rule against the cost-aware one at each price ratio."""
    lines = [
        "## What it costs: the paper's rule against the cost-aware rule",
        "",
        f"The same runs as above (until {args.goal} successes, {args.seeds} seeds), the "
        "cost-aware rule (`--bandit cost-aware`: a new annotation iff "
        "E_add > E_T + max(0, c r - 2 σ), c its cost in rollouts, r what one more pull returns "
        "at the end of the horizon, σ the Monte-Carlo error of E_add - E_T) beside the "
        "paper's. An annotation is "
        f"{F_CALLS} LLM calls (F's two queries) of about {prompt_tokens} prompt tokens "
        f"(estimated from our prompts on the stack demo) and {F_COMPLETION_TOKENS} completion "
        "tokens (assumed), at the list prices of `llm/cost.py`, plus its latency (assumed: "
        "15 s for GPT-4o, 30 s for a local model), during which the rollouts wait. Rollouts: "
        f"{SIM_ROLLOUT_S * 1000:.0f} ms in simulation (the median of throughput.md) at "
        f"${SIMULATION_HOUR_PRICE_USD:g} an hour, or 60 s of an operator's time at "
        f"${ROBOT_HOUR_PRICE_USD:g} an hour. Cost per success: rollouts plus annotations, in "
        "USD; mean ± std over the seeds, and the paired change's mean ± its standard error.",
        "",
        "| population | prices | annotation [rollouts] | cost / success, paper [USD] "
        "| cost / success, cost-aware [USD] | cost-aware - paper, paired [%] | seeds that differ "
        "| LLM calls, paper | LLM calls, cost-aware "
        "| success / rollout, paper | success / rollout, cost-aware |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    changes: list[tuple[float, float]] = []  # each cell's paired change [%]: mean, its SE
    cheap: list[int] = []  # per seed where an annotation costs less than a rollout: 1 if differ
    worst_loss = 0.0
    for population in POPULATIONS:
        paper = runs_of(results, "full", population)
        for name, model in prices.items():
            cost = model.annotation_cost
            aware = runs_of(results, "cost_aware", population, cost, BanditConfig().charge_z)
            if not aware:
                continue
            usd = model.usd(model.rollout_cost_s)
            ours = [usd * r.cost_per_success(cost) for r in aware]
            theirs = [usd * r.cost_per_success(cost) for r in paper]
            change, mean, error = paired_change(aware, paper, cost)
            changes.append((mean, error))
            if cost < 1:
                cheap += [c != 0 for c in change]
            loss = statistics.mean(r.success_rate for r in paper) - statistics.mean(
                r.success_rate for r in aware
            )
            worst_loss = max(worst_loss, loss)
            lines.append(
                f"| {population} | {name} | {cost:.3g} | {dollars(theirs)} | "
                f"{dollars(ours)} | {mean:+.2f} ± {error:.2f} | "
                f"{sum(c != 0 for c in change)} / {len(change)} | "
                f"{mean_std([F_CALLS * r.annotations for r in paper], 1)} | "
                f"{mean_std([F_CALLS * r.annotations for r in aware], 1)} | "
                f"{mean_std([r.success_rate for r in paper])} | "
                f"{mean_std([r.success_rate for r in aware])} |"
            )
    below = sum(mean <= 0 for mean, _ in changes)
    ties = [(mean, error) for mean, error in changes if 0 < mean <= 2 * error]
    dearer = len(changes) - below - len(ties)
    lines += [
        "",
        "Paired by seed (each seed's change of cost per success), the cost-aware rule "
        + (
            "is at or below the paper's cost in every cell: "
            if not dearer
            else f"costs more than the paper's, beyond the noise, in {dearer} of {len(changes)} "
            "cells; "
        )
        + f"its mean change is at most 0 in {below} of {len(changes)}"
        + (
            f", and in {len(ties)} above 0 by less than two standard errors (a tie: at most "
            f"{max(mean + 2 * error for mean, error in ties):+.2f} % at two standard errors)"
            if ties
            else ""
        )
        + ". "
        + (
            f"Where an annotation costs less than a rollout, the two rules make different runs "
            f"in {sum(cheap)} of {len(cheap)} seeds: most of the charge lies within the "
            "Monte-Carlo error of E_add - E_T, and there the paper's decision stands. "
            if cheap
            else ""
        )
        + "Its "
        f"largest loss of success per rollout is {100 * worst_loss:.1f} points, "
        + (
            "within 1 point: it could be the default."
            if worst_loss <= 0.01
            else "more than 1 point, so `--bandit paper` stays the default: where annotations are "
            "dear, the cost-aware rule buys its savings with more, cheaper rollouts."
        ),  # fmt: skip
        "",
    ]
    return lines


def noise_allowance_table(
    args: argparse.Namespace, results: list[RunResult], prices: dict[str, CostModel]
) -> list[str]:
    """The ablation: where annotations cost less than a rollout, the rule with and without
    its allowance for the estimate's noise, each against the paper's rule."""
    cheap = {name: model.annotation_cost for name, model in prices.items()
             if model.annotation_cost < 1}  # fmt: skip
    rows = []
    for population in POPULATIONS:
        paper = runs_of(results, "full", population)
        for name, cost in cheap.items():
            for z in sorted({r.charge_z for r in results if r.method == "cost_aware"}):
                aware = runs_of(results, "cost_aware", population, cost, z)
                if not aware:
                    continue
                change, mean, error = paired_change(aware, paper, cost)
                rows.append(
                    f"| {population} | {name} | {z:g} | {mean:+.2f} ± "
                    f"{error:.2f} | {sum(c != 0 for c in change)} / {len(change)} | "
                    f"{sum(c < 0 for c in change)} | {sum(c > 10 for c in change)} | "
                    f"{max(change):+.1f} |"
                )
    if not rows:
        return []
    return [
        "## Why the charge allows for the estimate's noise",
        "",
        f"Where an annotation costs less than a rollout, the cost-aware rule with its charge "
        f"lessened by charge_z standard errors of E_add - E_T (the default, "
        f"{BanditConfig().charge_z:g}) and with the bare charge (0), each against the paper's "
        f"rule on the same {args.seeds} seeds: the paired change of cost per success [%], "
        "mean ± its standard error, how many seeds differ from the paper's run, are cheaper, "
        "or dearer by more than 10 %, and the worst seed.",
        "",
        "| population | prices | charge_z | cost-aware - paper, paired [%] | seeds that differ "
        "| cheaper | dearer by > 10 % | worst seed [%] |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
        *rows,
        "",
    ]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="small smoke run (~10 s)")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per cell (default 200)")
    parser.add_argument("--goal", type=int, default=None, help="successes per run")
    parser.add_argument("--k", type=int, default=1000, help="virtual runs per decision")
    parser.add_argument("--max-steps", type=int, default=1000, help="max_simulated_steps")
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--nice", action="store_true", help="run at the lowest CPU priority")
    parser.add_argument(
        "--results", type=Path,
        help="the records, a run a line, read back and added to (default: results/bandit/)",
    )  # fmt: skip
    parser.add_argument("--out", type=Path, help="the report (default: results/bandit.md)")
    args = parser.parse_args(argv)
    if args.nice:
        os.nice(19)
    args.seeds = args.seeds or (3 if args.quick else 200)
    args.goal = args.goal or (30 if args.quick else 100)
    scratch = Path(tempfile.gettempdir()) / "demoforge-bandit-quick"
    results_dir = args.results or (scratch if args.quick else Path("benchmarks/results/bandit"))
    out = args.out or (
        scratch / "bandit.md" if args.quick else Path("benchmarks/results/bandit.md")
    )
    start = time.perf_counter()
    print(f"machine: {machine_description()}", flush=True)

    latency = []
    for n_arms in (5, 20):
        for sampler, repeats in (
            (VirtualSampler.LOGIT_NORMAL, 3 if args.quick else 9),
            (VirtualSampler.BETA, 1 if args.quick else 3),
        ):
            row = measure_latency(n_arms, sampler, repeats)
            latency.append((n_arms, sampler, repeats, row))
            print(f"latency {n_arms} arms {sampler.value}: {row['median_ms']:.0f} ms", flush=True)

    prompt_tokens = f_prompt_tokens()
    prices = scenarios(prompt_tokens)
    config = BanditConfig(n_virtual_runs=args.k, max_simulated_steps=args.max_steps)
    jobs = [
        Job(m, p, s, args.goal, config)
        for p in POPULATIONS
        for s in range(args.seeds)
        for m in reversed(METHODS)
    ]  # the slow full runs first
    jobs += [
        Job("cost_aware", p, s, args.goal, config, model.annotation_cost)
        for p in POPULATIONS
        for model in prices.values()
        for s in range(args.seeds)
    ]
    bare = BanditConfig(config.n_virtual_runs, max_simulated_steps=config.max_simulated_steps,
                        charge_z=0.0)  # fmt: skip
    jobs += [  # the ablation: the bare charge, where annotations cost less than a rollout
        Job("cost_aware", p, s, args.goal, bare, model.annotation_cost)
        for p in POPULATIONS
        for model in prices.values()
        if model.annotation_cost < 1
        for s in range(args.seeds)
    ]
    results_dir.mkdir(parents=True, exist_ok=True)
    records_path = results_dir / "runs.jsonl"
    records = read_records(records_path)
    pending = [job for job in jobs if job_key(job) not in records]
    print(f"{len(jobs) - len(pending)} of {len(jobs)} runs recorded in {records_path}", flush=True)
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        for i, result in enumerate(ex.map(run_one, pending), 1):
            append_record(records_path, result)
            records[result.key] = result
            print(
                f"[{i}/{len(pending)}] {result.method} {result.population} seed {result.seed}: "
                f"{result.success_rate:.3f} ({result.rollouts} rollouts)",
                flush=True,
            )
    results = [records[job_key(job)] for job in jobs]
    arguments = argv if argv is not None else sys.argv[1:]
    report = render(arguments, args, latency, results, start, prices, prompt_tokens)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(report)
    print(report)


if __name__ == "__main__":
    main()
