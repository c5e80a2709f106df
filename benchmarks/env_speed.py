"""Env speed: every task's control steps per second beside its simulator's floor, in one run.

    .venv/bin/python benchmarks/env_speed.py            # writes benchmarks/results/env-speed.md
    .venv/bin/python benchmarks/env_speed.py --quick    # one repeat, two tasks

For each task, one scripted-expert episode (scene seed 0) is recorded and its actions are
replayed from its scene, ``--repeats`` times, the timings interleaved so that a busy
moment of the machine falls on every column alike; each column is the median repeat.

- robosuite tasks: the replay on robosuite's own control loop (its Python controller at
  every physics substep, ``control_loop="robosuite"``) and on the compiled one (the default),
  both through ``env.step`` as a user calls it (the observation included). Floor: the same
  episode's states (``mj_getState`` after each control step of a replay), each followed by
  as many ``mj_step`` calls as a control step has substeps, on the same model, nothing else.
- block tasks: the replay through ``env.step``; floor: the ``stepSimulation`` calls of the
  same replay alone (timed inside it). A profile of one replay says where the rest goes.

Plan and sizing (measured on this machine, 2 cores): a robosuite episode is 150 to 560
control steps, 0.5 to 2 s on robosuite's loop; 6 tasks x 3 repeats x 3 columns takes about
2 minutes; the block tasks about 1.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import shlex
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from provenance import commit_and_date, write_table

from demoforge.core import Demo
from demoforge.data.sources import record_expert_demo
from demoforge.envs import TaskEnv, make_env
from demoforge.envs.robosuite_tasks import compiled_osc

SUITE_TASKS = ["coffee", "coffee-d1", "mug-cleanup", "mug-cleanup-d1", "kitchen", "kitchen-d1"]
BLOCK_TASKS = ["stack", "pick-place", "stack-walking"]


def _replay_seconds(env: TaskEnv, demo: Demo) -> float:
    """Wall time of ``env.step`` over the demo's actions, from its scene (reset not timed)."""
    env.reset_to(demo.scene)
    start = time.perf_counter()
    for action in demo.actions:
        env.step(action)
    return time.perf_counter() - start


def _mujoco_floor(env: TaskEnv, demo: Demo) -> Callable[[], float]:
    """A timer of ``mj_step`` alone over the episode's states, as many a step as it has."""
    import mujoco

    sim = env.sim  # type: ignore[attr-defined]
    model, data = sim.model._model, sim.data._data
    kind = mujoco.mjtState.mjSTATE_INTEGRATION
    substeps = round(env._env.control_timestep / env._env.model_timestep)  # type: ignore[attr-defined]
    env.reset_to(demo.scene)
    states = []
    for action in demo.actions:
        state = np.empty(mujoco.mj_stateSize(model, kind))
        mujoco.mj_getState(model, data, state, kind)
        states.append(state)
        env.step(action)

    def timed() -> float:
        seconds = 0.0
        for state in states:
            mujoco.mj_setState(model, data, state, kind)
            start = time.perf_counter()
            for _ in range(substeps):
                mujoco.mj_step(model, data)
            seconds += time.perf_counter() - start
        return seconds

    return timed


def suite_row(task: str, repeats: int) -> str:
    old, new = (
        make_env(task, render_on_reset=False, control_loop=loop)
        for loop in ("robosuite", "compiled")
    )
    try:
        demo = record_expert_demo(new, 0, images=False)
        floor = _mujoco_floor(new, demo)
        _replay_seconds(new, demo)  # compiles (or loads) the loop before any timing
        times: dict[str, list[float]] = defaultdict(list)
        for _ in range(repeats):
            times["old"].append(_replay_seconds(old, demo))
            with _timed(compiled_osc, "_run_substeps") as substeps:
                times["new"].append(_replay_seconds(new, demo))
            times["substeps"].append(substeps.seconds)
            times["floor"].append(floor())
    finally:
        old.close()
        new.close()
    steps = len(demo.actions)
    rate = {key: steps / float(np.median(value)) for key, value in times.items()}
    return (
        f"| {task} | {steps} | {rate['old']:.0f} | {rate['new']:.0f} | {rate['substeps']:.0f} "
        f"| {rate['floor']:.0f} | {rate['new'] / rate['old']:.1f}x "
        f"| {rate['floor'] / rate['new']:.2f}x | {rate['floor'] / rate['substeps']:.2f}x |"
    )


class _Timer:
    """Calls ``function`` and sums the time spent in it."""

    def __init__(self, function: Callable[..., Any]) -> None:
        self.seconds = 0.0
        self._function = function

    def __call__(self, *args: Any) -> Any:
        start = time.perf_counter()
        try:
            return self._function(*args)
        finally:
            self.seconds += time.perf_counter() - start


@contextmanager
def _timed(owner: Any, name: str) -> Iterator[_Timer]:
    """``owner.name`` replaced by a :class:`_Timer` of it while the block runs."""
    timer = _Timer(getattr(owner, name))
    setattr(owner, name, timer)
    try:
        yield timer
    finally:
        setattr(owner, name, timer._function)


def block_row(task: str, repeats: int) -> tuple[str, pstats.Stats]:
    env = make_env(task, render_on_reset=False)
    try:
        demo = record_expert_demo(env, 0, images=False)
        wall, floor = [], []
        for _ in range(repeats):
            env.reset_to(demo.scene)  # a reset may rebuild the world: wrap its client after
            with _timed(env.sim.physics_client, "stepSimulation") as physics:  # type: ignore[attr-defined]
                start = time.perf_counter()
                for action in demo.actions:
                    env.step(action)
                wall.append(time.perf_counter() - start)
            floor.append(physics.seconds)
        profile = cProfile.Profile()
        env.reset_to(demo.scene)
        profile.enable()
        for action in demo.actions:
            env.step(action)
        profile.disable()
    finally:
        env.close()
    steps = len(demo.actions)
    rate, floor_rate = steps / float(np.median(wall)), steps / float(np.median(floor))
    row = f"| {task} | {steps} | {rate:.0f} | {floor_rate:.0f} | {floor_rate / rate:.2f}x |"
    return row, pstats.Stats(profile)


# Where a block-task step's time goes. pybullet's functions are called through partials of
# its client, so cProfile books them to the panda-gym function that calls them.
PROFILE_GROUPS = (
    ("pybullet stepSimulation (in panda-gym's `step`)", ("pybullet.py:step",)),
    ("pybullet inverse kinematics", ("pybullet.py:inverse_kinematics",)),
    ("pybullet queries (poses, joints, contacts)", ("pybullet.py:get_", "getContactPoints")),
    ("pybullet commands (motors, resets)", ("pybullet.py:control_joints", "pybullet.py:set_")),
    ("pybullet client's attribute lookups", ("bullet_client.py:",)),
    ("scipy Rotation", ("transform/_rotation",)),
    ("numpy", ("numpy",)),
)


def profile_lines(stats: pstats.Stats) -> list[str]:
    """The profile's own time, grouped as :data:`PROFILE_GROUPS` says; the rest is ours."""
    shares: dict[str, float] = defaultdict(float)
    total = 0.0
    for (filename, _, name), (_, _, own, _, _) in stats.stats.items():  # type: ignore[attr-defined]
        total += own
        where = f"{filename}:{name}"
        group = next(
            (g for g, keys in PROFILE_GROUPS if any(k in where for k in keys)),
            "the rest: demoforge, panda-gym and Python",
        )
        shares[group] += own
    return [
        "| where | share of a step |",
        "| --- | --- |",
        *(
            f"| {group} | {100 * seconds / total:.1f}% |"
            for group, seconds in sorted(shares.items(), key=lambda item: -item[1])
        ),  # fmt: skip
    ]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="one repeat, coffee and stack")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/env-speed.md"))
    args = parser.parse_args()
    repeats = 1 if args.quick else args.repeats
    suite = SUITE_TASKS[:1] if args.quick else SUITE_TASKS
    blocks = BLOCK_TASKS[:1] if args.quick else BLOCK_TASKS
    started = time.perf_counter()
    suite_rows = [suite_row(task, repeats) for task in suite]
    block_results = [block_row(task, repeats) for task in blocks]
    lines = [
        "# Env speed: control steps per second beside the simulator's floor",
        "",
        f"Command: `{shlex.join(['python', 'benchmarks/env_speed.py', *sys.argv[1:]])}`  ",
        f"Machine: 2 CPU cores (other work paused for the run); {commit_and_date()}; one run of "
        f"{time.perf_counter() - started:.0f} s, {repeats} interleaved repeats a task, each "
        "column its median. Steps/s: control steps (50 ms on the robosuite tasks, 40 ms on the "
        "block tasks) of one scripted-expert episode "
        "(scene seed 0) replayed from its scene through `env.step`, observations included, "
        "resets not.",
        "",
        "## robosuite tasks",
        "",
        "robosuite's loop: its Python controller at each of the 25 physics substeps of a "
        "control step. Compiled: the same substeps and equations in one numba-compiled call "
        "(`envs/robosuite_tasks/compiled_osc.py`), the same trajectories bit for bit "
        "(`tests/envs/test_compiled_osc.py`). Floor: `mj_step` alone, 25 a control step, from "
        "each state of the same episode, on the same model. Its substeps alone: the compiled "
        "call's "
        "own time within the compiled replay (MuJoCo and the controller's equations; the rest "
        "of a step is Python: goals, the observation, a forward pass).",
        "",
        "| task | steps | robosuite's loop [steps/s] | compiled [steps/s] | its substeps "
        "alone [steps/s] | MuJoCo floor [steps/s] | speed-up | floor / compiled | "
        "floor / substeps alone |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        *suite_rows,
        "",
        "The compiled substeps stay above the floor by robosuite's own OSC linear algebra at "
        "every substep (`opspace_matrices`: a matrix inverse and three SVD pseudo-inverses), "
        "which bit-identical trajectories keep; the rest of a compiled step is Python: the "
        "goals, the observation and the task's own bookkeeping (kitchen checks its story's "
        "contacts every step).",
        "",
        "## Block tasks",
        "",
        "Floor: the replay's own `stepSimulation` calls (panda-gym's 20 substeps a control "
        "step), timed inside it.",
        "",
        "| task | steps | env [steps/s] | pybullet floor [steps/s] | floor / env |",
        "| --- | --- | --- | --- | --- |",
        *(row for row, _ in block_results),
        "",
        f"Where a {blocks[0]} step's time goes (cProfile's own time over one replay; the "
        "profiler's cost falls on Python calls, so the pybullet share is a lower bound):",
        "",
        *profile_lines(block_results[0][1]),
        "",
    ]
    write_table(args.out, lines)


if __name__ == "__main__":
    main()
