"""Generation throughput: successes per minute with 1 and 2 local workers, the engine's own
overhead, and one bandit decision's latency against a median rollout, all in one run.

    python benchmarks/throughput.py --num-demos 60 --repeats 2

Run it on an otherwise idle machine: the ratios compare timings taken minutes apart.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from demoforge.data.sources import record_expert_demos, write_source_dataset
from demoforge.generate.bandit import BanditConfig, BanditState, decide
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate
from demoforge.generate.store import RunStore


def run(source: Path, out: Path, task: str, num: int, workers: int) -> dict[str, float]:
    result = generate(
        GenerateConfig(task=task, source=source, out=out, num_demos=num, workers=workers)
    )
    stats = result.stats
    return {
        "workers": workers,
        "successes": stats["successes"],
        "attempts": stats["attempts"],
        "wall_s": stats["time_s"]["wall"],
        "per_min": stats["successes_per_minute"],
        "overhead": stats["engine_overhead_fraction"],
        "startup_s": stats["time_s"]["startup"],
    }


def rollout_times_s(out: Path) -> list[float]:
    """Wall time of each attempt (reset + plan + execute) of a run."""
    return [r.sim_s + r.plan_s + r.llm_s for r in RunStore(out).records()]


def decision_latencies_s(repeats: int = 7) -> list[float]:
    rng = np.random.default_rng(0)
    state = BanditState(
        successes=tuple(rng.integers(0, 30, 20)),
        failures=tuple(rng.integers(0, 30, 20)),
        annotation_attempts=25,
        annotation_successes=20,
    )
    config = BanditConfig(n_virtual_runs=1000, max_simulated_steps=1000)
    times = []
    for i in range(repeats):
        start = time.perf_counter()
        decision = decide(state, 1000, np.random.default_rng(i), config)  # T = 1000 / max(P)
        times.append(time.perf_counter() - start)
    assert decision.horizon >= 1000
    return times


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", default="stack")
    parser.add_argument("--num-demos", type=int, default=60)
    parser.add_argument(
        "--repeats", type=int, default=2, help="1- and 2-worker runs, alternated, this many times"
    )
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/throughput.md"))
    args = parser.parse_args()
    decide(BanditState((1,), (1,)), 10, np.random.default_rng(0))  # load the compiled kernel
    latencies = decision_latencies_s()  # sampled before, between and after the runs
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / "source.hdf5"
        write_source_dataset(source, args.task, record_expert_demos(args.task, 1, 0), 0)
        rows, rollouts = [], []
        for repeat in range(args.repeats):
            for workers in (1, 2):
                out = Path(tmp) / f"r{repeat}w{workers}"
                rows.append(run(source, out, args.task, args.num_demos, workers))
                latencies += decision_latencies_s()
                rollouts += rollout_times_s(out) if workers == 1 else []
    latency, rollout = statistics.median(latencies), statistics.median(rollouts)
    speedups = [b["per_min"] / a["per_min"] for a, b in zip(rows[::2], rows[1::2], strict=True)]
    speedup = statistics.median(speedups)
    command = (
        f"python benchmarks/throughput.py --task {args.task} --num-demos {args.num_demos} "
        f"--repeats {args.repeats}"
    )
    machine = f"{os.cpu_count()} CPUs, {platform.machine()}, Python {platform.python_version()}"
    table = [
        f"| {i // 2 + 1} | {r['workers']} | {r['successes']} | {r['attempts']} "
        f"| {r['wall_s']:.1f} "
        f"| {r['per_min']:.1f} | {r['overhead']:.1%} | {r['startup_s']:.1f} |"
        for i, r in enumerate(rows)
    ]
    lines = [
        "# Generation throughput",
        "",
        f"Command: `{command}`  ",
        f"Machine: {machine}; task {args.task}, heuristic annotator, seed 0, no images.",
        "",
        "| repeat | workers | successes | attempts | wall [s] | successes / min "
        "| engine overhead | start-up [s] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
        *table,
        "",
        f"Speed-up with 2 workers: **{speedup:.2f}x** successes per minute (median of the "
        f"repeats: {', '.join(f'{x:.2f}x' for x in speedups)}).",
        "",
        "Engine overhead = 1 - (env stepping + LLM time, summed over workers) / "
        "(workers x wall time): the share of the workers' time spent on anything else "
        "(planning, waiting for the coordinator's decisions and saves, passing results, "
        "idling at the end). Start-up (checking the source, starting the workers) is not "
        "in the wall time; it is reported apart.",
        "",
        f"One bandit decision at 20 arms, k = 1000, T = 1000: median {latency * 1000:.0f} ms "
        f"({len(latencies)} decisions before, between and after the runs); "
        f"median rollout of the 1-worker runs: {rollout * 1000:.0f} ms; "
        f"ratio **{latency / rollout:.1%}**.",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
