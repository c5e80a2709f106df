"""Which failed rollouts are put down to a scene that moved on its own."""

from __future__ import annotations

import numpy as np

from demoforge.core import Demo, Pose, Scene
from demoforge.generate.causes import moved_before_touched

STEPS = 20
STILL = np.array([0.0, 0.0, 0.0, 1.0])  # xyzw


def path(start: list[float], end: list[float], start_step: int = 0) -> np.ndarray:
    """Positions that stand at ``start``, then move to ``end`` from ``start_step`` on."""
    s = np.clip((np.arange(STEPS) - start_step) / max(STEPS - 1 - start_step, 1), 0.0, 1.0)
    xyz = (1 - s)[:, None] * np.asarray(start) + s[:, None] * np.asarray(end)
    return np.concatenate([xyz, np.tile(STILL, (STEPS, 1))], axis=1)


def demo(tool: np.ndarray, **objects: np.ndarray) -> Demo:
    scene = Scene("stack", {k: Pose.from_pos_quat(v[0]) for k, v in objects.items()})
    actions = np.concatenate([tool, np.zeros((STEPS, 1))], axis=1)
    return Demo("stack", scene, tool, np.zeros(STEPS), actions, objects)


def test_a_block_that_walks_off_before_the_arm_comes_moved_on_its_own() -> None:
    tool = path([0.5, 0.0, 0.2], [0.0, 0.0, 0.05], 10)
    walking = path([0.0, 0.0, 0.02], [0.0, 0.1, 0.02])
    assert moved_before_touched(demo(tool, green=walking), ["green"]) == ("green",)


def test_a_block_knocked_by_the_tool_or_by_the_block_it_carries_was_touched() -> None:
    tool = path([0.1, 0.0, 0.05], [-0.1, 0.0, 0.05])  # the tool sweeps through
    knocked = path([0.0, 0.0, 0.02], [-0.1, 0.0, 0.02], 10)
    assert moved_before_touched(demo(tool, green=knocked), ["green"]) == ()
    carried = path([0.2, 0.0, 0.02], [0.0, 0.0, 0.02])  # dragged along the table
    tool = carried + [0.0, 0.0, 0.03, 0.0, 0.0, 0.0, 0.0]  # holding it 3 cm below
    knocked = path([0.0, 0.0, 0.02], [-0.05, 0.0, 0.02], 15)  # the carried block arrives
    assert np.linalg.norm(tool[15, :3] - knocked[15, :3]) > 0.05  # the tool itself is not near
    assert moved_before_touched(demo(tool, blue=carried, green=knocked), ["blue", "green"]) == ()


def test_each_failed_rollout_names_the_criteria_it_left_unmet(source_file, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """The journal and stats.json say where a task's rollouts go wrong (real pybullet runs)."""
    import json

    from demoforge.envs import make_env
    from demoforge.generate.config import GenerateConfig
    from demoforge.generate.loop import generate

    out = tmp_path / "run"
    config = GenerateConfig(
        task="stack-walking", source=source_file("stack-walking"), out=out, num_demos=3,
        annotator="heuristic", images=False,
    )  # fmt: skip
    generate(config)
    records = [json.loads(line) for line in (out / "journal.jsonl").read_text().splitlines()]
    env = make_env("stack-walking")
    env.reset(0)
    criteria = set(env.success_report())
    env.close()
    failed = [r for r in records if r["failure"] == "rollout did not succeed"]
    assert failed, "seed 0's run has failed rollouts to name"
    counts: dict[str, int] = {}
    for r in records:
        unmet = r["extra"].get("unmet", [])
        assert bool(unmet) == (r in failed) and set(unmet) <= criteria
        for name in unmet:
            counts[name] = counts.get(name, 0) + 1
    assert json.loads((out / "stats.json").read_text())["unmet_criteria"] == counts
