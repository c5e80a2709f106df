"""Generation throughput: successes per minute with 1 and 2 local workers, with and without
camera images, the engine's own overhead, and one bandit decision's latency against a median
rollout; then long runs with images (``demoforge generate`` as a user runs it, its total wall
time and the peak memory of all its processes together), all in one run.

    python benchmarks/throughput.py --num-demos 60 --repeats 3 --long 50 1000

Run it on an otherwise idle machine: the ratios compare timings taken minutes apart.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil
from provenance import commit_and_date

from demoforge.data.sources import record_expert_demos, write_source_dataset
from demoforge.generate.bandit import BanditConfig, BanditState, decide
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate
from demoforge.generate.store import RunStore


def run(
    source: Path, out: Path, task: str, num: int, workers: int, images: bool
) -> dict[str, float]:
    config = GenerateConfig(
        task=task, source=source, out=out, num_demos=num, workers=workers, images=images
    )
    stats = generate(config).stats
    return {
        "workers": workers,
        "images": images,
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


def long_run(source: Path, out: Path, task: str, num: int, workers: int) -> dict[str, float]:
    """``demoforge generate --images`` in a child process: wall time and peak memory.

    Memory is the resident size of the command and all its workers together, sampled every
    0.2 s (each process's own peak would miss that they peak together).
    """
    command = [
        sys.executable, "-m", "demoforge", "generate", "--task", task, "--source", str(source),
        "--num-demos", str(num), "--workers", str(workers), "--images", "--out", str(out),
    ]  # fmt: skip
    start = time.perf_counter()
    process = psutil.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    peak = 0
    while process.poll() is None:
        tree = [process, *process.children(recursive=True)]
        total = 0
        for member in tree:
            with contextlib.suppress(psutil.Error):
                total += member.memory_info().rss
        peak = max(peak, total)
        time.sleep(0.2)
    wall = time.perf_counter() - start
    if process.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed: {process.stderr.read().decode()[-2000:]}")
    stats = json.loads((out / "stats.json").read_text())
    return {
        "demos": num,
        "successes": stats["successes"],
        "attempts": stats["attempts"],
        "command_s": wall,
        "per_min_command": stats["successes"] / wall * 60,
        "per_min": stats["successes_per_minute"],
        "peak_mib": peak / 2**20,
        "dataset_mib": (out / "demos.hdf5").stat().st_size / 2**20,
    }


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
    parser.add_argument(
        "--long", type=int, nargs="*", default=[50, 1000], help="demos of each long images run"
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
            for workers, images in ((1, False), (2, False), (2, True)):
                out = Path(tmp) / f"r{repeat}w{workers}{'i' if images else ''}"
                rows.append(run(source, out, args.task, args.num_demos, workers, images))
                latencies += decision_latencies_s()
                rollouts += rollout_times_s(out) if workers == 1 else []
        long_rows = [
            long_run(source, Path(tmp) / f"long{num}", args.task, num, 2) for num in args.long
        ]
    latency, rollout = statistics.median(latencies), statistics.median(rollouts)
    speedups = [b["per_min"] / a["per_min"] for a, b in zip(rows[::3], rows[1::3], strict=True)]
    speedup = statistics.median(speedups)
    image_ratios = [
        b["per_min"] / a["per_min"] for a, b in zip(rows[1::3], rows[2::3], strict=True)
    ]
    image_ratio = statistics.median(image_ratios)
    command = (
        f"python benchmarks/throughput.py --task {args.task} --num-demos {args.num_demos} "
        f"--repeats {args.repeats} --long {' '.join(map(str, args.long))}"
    )
    machine = f"{os.cpu_count()} CPUs, {platform.machine()}, Python {platform.python_version()}"
    table = [
        f"| {i // 3 + 1} | {r['workers']} | {'128 x 128' if r['images'] else 'none'} "
        f"| {r['successes']} | {r['attempts']} | {r['wall_s']:.1f} "
        f"| {r['per_min']:.1f} | {r['overhead']:.1%} | {r['startup_s']:.1f} |"
        for i, r in enumerate(rows)
    ]
    long_table = [
        f"| {r['demos']} | {r['successes']} | {r['attempts']} | {r['command_s'] / 60:.1f} "
        f"| {r['per_min_command']:.1f} | {r['per_min']:.1f} | {r['peak_mib']:.0f} "
        f"| {r['dataset_mib']:.0f} |"
        for r in long_rows
    ]
    memory = ""
    if len(long_rows) >= 2:
        first, last = long_rows[0], long_rows[-1]
        memory = (
            f"Peak memory of the {last['demos']}-demo run: "
            f"**{last['peak_mib'] / first['peak_mib'] - 1:+.1%}** against the "
            f"{first['demos']}-demo run."
        )
    lines = [
        "# Generation throughput",
        "",
        f"Command: `{command}`  ",
        f"Machine: {machine}; task {args.task}, heuristic annotator, seed 0; {commit_and_date()}.",
        "",
        "| repeat | workers | images | successes | attempts | wall [s] | successes / min "
        "| engine overhead | start-up [s] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        *table,
        "",
        f"Speed-up with 2 workers: **{speedup:.2f}x** successes per minute (median of the "
        f"repeats: {', '.join(f'{x:.2f}x' for x in speedups)}).",
        "",
        f"With images (the overview camera at 128 x 128), 2 workers: **{image_ratio:.2f}** of "
        f"the successes per minute without (median of the repeats: "
        f"{', '.join(f'{x:.2f}' for x in image_ratios)}). Frames are drawn only for the "
        "demos kept, after their rollout, from the pose snapshots it took "
        "(benchmarks/results/rendering.md has the renderer's cost).",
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
        "",
        "## Long runs with images",
        "",
        "`demoforge generate --task stack --images --workers 2` as a user runs it, timed from "
        "the command's start to its end (start-up and writing demos.hdf5 included); memory "
        "is the resident size of the command and its workers together, at its peak.",
        "",
        "| demos | successes | attempts | command [min] | successes / min (command) "
        "| successes / min (generation) | peak memory [MiB] | demos.hdf5 [MiB] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
        *long_table,
        "",
        memory,
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
