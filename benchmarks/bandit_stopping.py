"""Stopping the bandit's virtual runs early: how many decisions change, and what it saves.

    python benchmarks/bandit_stopping.py --seeds 4 --goal 100

Bandit runs of the paper's rule on simulated annotations (``bandit_benchmark.py``'s pools,
each population, ``--seeds`` seeds, until ``--goal`` successes) are made with all ``k`` =
1000 virtual runs at every decision (``stop_z`` = inf). At each of their decisions the same
state is decided again, from the same generator, with the runs stopped early at each
``stop_z`` of :data:`STOP_ZS`: a decision that differs is counted, with how far its full
estimate lay from the bar (``(E_add - E_T) / se``; a difference needs it near 0). The
paper-sized decision (20 arms, k = 1000, T = 1000, ``bandit_benchmark.py``'s state) is
timed at each ``stop_z`` too.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from bandit_benchmark import POPULATIONS, AnnotationPool, latency_state, run_full
from provenance import commit_and_date

from demoforge.generate.bandit import BanditConfig, BanditState, Decision, decide

STOP_ZS = (2.0, 3.0, 4.0, 5.0)
FULL = BanditConfig(stop_z=math.inf)


Found = dict[float, list[tuple[bool, float, int]]]  # per stop_z: (changed, z-score, runs used)


def compare_run(population: str, seed: int, goal: int) -> Found:
    """Per ``stop_z``, per decision of one full-k run: (changed, full z-score, runs used)."""
    found: Found = {z: [] for z in STOP_ZS}

    def deciding(
        state: BanditState, n: int, rng: np.random.Generator, config: BanditConfig, cost: float
    ) -> Decision:
        start = rng.bit_generator.state
        full = decide(state, n, rng, config, cost)
        score = (full.e_add - full.e_t) / full.gain_se if full.gain_se > 0 else math.inf
        for z in STOP_ZS:
            again = np.random.default_rng()
            again.bit_generator.state = start  # the same generator, from the same point
            early = decide(state, n, again, replace(config, stop_z=z), cost)
            found[z].append((early.kind != full.kind, score, early.virtual_runs))
        return full

    run_full(AnnotationPool(POPULATIONS[population], seed), goal, seed, FULL, decider=deciding)
    return found


def latency_ms(stop_z: float, repeats: int = 15) -> float:
    """Median time of the paper-sized decision at ``stop_z``."""
    state = latency_state(20)
    n_remaining = math.ceil(1000 * float(state.posterior_means().max()))  # T = 1000
    config = replace(FULL, stop_z=stop_z)
    decide(state, n_remaining, np.random.default_rng(99), config)  # warm-up
    times = []
    for r in range(repeats):
        start = time.perf_counter()
        decide(state, n_remaining, np.random.default_rng(r), config)
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--goal", type=int, default=100)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bandit-stopping.md"))
    args = parser.parse_args()
    found: Found = {z: [] for z in STOP_ZS}
    for population in POPULATIONS:
        for seed in range(args.seeds):
            for z, rows in compare_run(population, seed, args.goal).items():
                found[z] += rows
    full_ms = latency_ms(math.inf)
    table = []
    for z in STOP_ZS:
        rows = found[z]
        changed = [score for diff, score, _ in rows if diff]
        scores = ", ".join(f"{s:+.2f}" for s in sorted(changed, key=abs)) or "-"
        table.append(
            f"| {z:g} | {len(rows)} | {len(changed)} | {scores} "
            f"| {statistics.mean(r for _, _, r in rows):.0f} | {latency_ms(z):.1f} |"
        )
    machine = f"{os.cpu_count()} CPUs, {platform.machine()}, Python {platform.python_version()}"
    lines = [
        "# Stopping the virtual runs early",
        "",
        f"Command: `python benchmarks/bandit_stopping.py --seeds {args.seeds} "
        f"--goal {args.goal}`  ",
        f"Machine: {machine}; {commit_and_date()}.",
        "",
        "Decisions of the paper's rule in bandit runs on simulated annotations "
        f"({', '.join(POPULATIONS)} populations, {args.seeds} seeds each, until "
        f"{args.goal} successes), made with all k = 1000 virtual runs, then again from the "
        "same generator with the runs stopped once "
        "E_add lies more than stop_z standard errors from E_T (looked at every 128 runs from "
        "the 256th on). "
        "A changed decision's full-k z-score (E_add - E_T) / se says how close it was.",
        "",
        "| stop_z | decisions | changed | their full-k z-scores | mean virtual runs "
        "| paper-sized decision [ms] |",
        "| --- | --- | --- | --- | --- | --- |",
        *table,
        "",
        f"The paper-sized decision (20 arms, k = 1000, T = 1000) with all 1000 runs: "
        f"{full_ms:.1f} ms (median of 15).",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
