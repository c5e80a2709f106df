"""The generation engine end to end: real rollouts, real files, real processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

from demoforge.core import Demo
from demoforge.core.annotation import Annotation, AnnotationError
from demoforge.data.hdf5_layout import dataset_summary, iter_demos, read_demo
from demoforge.data.sources import replay_demo, write_source_dataset
from demoforge.envs import make_env
from demoforge.errors import DatasetError
from demoforge.generate.config import GenerateConfig
from demoforge.generate.loop import generate
from demoforge.generate.store import RunStoreError

SourceFile = Callable[[str, int], Path]


def _config(source: Path, out: Path, **kw: object) -> GenerateConfig:
    fields: dict[str, object] = {"task": "stack", "source": source, "out": out, "num_demos": 4}
    fields.update(kw)
    return GenerateConfig(**fields)  # type: ignore[arg-type]


def _scene_seeds(path: Path) -> list[int | None]:
    return [d.scene.seed for d in iter_demos(path)]


def test_generate_saves_exactly_n_demos_that_replay(
    source_file: SourceFile, tmp_path: Path
) -> None:
    result = generate(_config(source_file("stack", 0), tmp_path / "run", num_demos=5))
    assert result.complete
    stats = json.loads(result.store.stats_path.read_text())
    assert stats["successes"] == 5
    journal = result.store.journal_path.read_text().splitlines()
    assert stats["attempts"] == len(journal) >= 5
    assert stats["first_try"]["attempts"] >= 1
    assert set(stats["time_s"]) >= {"wall", "simulation", "planning", "llm"}
    summary = dataset_summary(result.store.dataset_path)
    assert summary.n_demos == 5 and summary.n_successful == 5
    env = make_env("stack")
    try:
        for demo in iter_demos(result.store.dataset_path):
            assert replay_demo(env, demo).success
    finally:
        env.close()
    seeds = _scene_seeds(result.store.dataset_path)
    assert len(set(seeds)) == 5  # every demo its own scene
    assert any(p.suffix == ".json" for p in result.store.annotations_dir.iterdir())


def test_pick_place_from_a_table_goal_keeps_goals_in_the_air(
    source_file: SourceFile, tmp_path: Path
) -> None:
    """Seed 0's goal is on the table; most scenes' goals float. Each rollout ends at its solved
    step, so the air-goal scenes are kept, and every kept demo ends solved and replays."""
    source = source_file("pick-place", 0)
    run = tmp_path / "run"
    result = generate(_config(source, run, task="pick-place", num_demos=8))
    assert result.complete
    stats = json.loads(result.store.stats_path.read_text())
    assert stats["successes"] / stats["attempts"] >= 0.75
    demos = list(iter_demos(result.store.dataset_path))
    assert any(d.scene.object_poses["goal_region"].position[2] > 0.05 for d in demos)
    env = make_env("pick-place")
    try:
        for demo in demos:
            assert replay_demo(env, demo).success
    finally:
        env.close()


def test_same_seed_same_run(source_file: SourceFile, tmp_path: Path) -> None:
    first = generate(_config(source_file("stack", 0), tmp_path / "a", num_demos=3))
    second = generate(_config(source_file("stack", 0), tmp_path / "b", num_demos=3))
    strip = ("sim_s", "plan_s", "llm_s")
    a = [
        {k: v for k, v in json.loads(line).items() if k not in strip}
        for line in first.store.journal_path.read_text().splitlines()
    ]
    b = [
        {k: v for k, v in json.loads(line).items() if k not in strip}
        for line in second.store.journal_path.read_text().splitlines()
    ]
    assert [r["scene_seed"] for r in a] == [r["scene_seed"] for r in b]
    assert [r["success"] for r in a] == [r["success"] for r in b]


@pytest.mark.parametrize("annotator", ["mimicgen", "oneactplay"])
def test_baselines_run_on_the_same_engine(
    annotator: str, source_file: SourceFile, tmp_path: Path
) -> None:
    result = generate(
        _config(
            source_file("stack", 0),
            tmp_path / annotator,
            num_demos=2,
            annotator=annotator,
            max_attempts=30,
        )
    )
    stats = result.stats
    assert stats["successes"] == 2 and stats["annotator"] == annotator
    assert stats["first_try"]["attempts"] == 0  # baselines make no new annotations


def test_two_workers_make_the_same_kind_of_dataset(source_file: SourceFile, tmp_path: Path) -> None:
    result = generate(_config(source_file("stack", 0), tmp_path / "par", num_demos=4, workers=2))
    assert dataset_summary(result.store.dataset_path).n_demos == 4
    assert len(set(_scene_seeds(result.store.dataset_path))) == 4


def test_ray_backend_on_a_local_instance(source_file: SourceFile) -> None:
    pytest.importorskip("ray")
    import shutil
    import tempfile

    short = Path(tempfile.mkdtemp(prefix="dfr", dir="/tmp"))  # Ray's sockets need short paths
    try:
        result = generate(
            _config(source_file("stack", 0), short / "run", num_demos=2, workers=2, backend="ray")
        )
        assert dataset_summary(result.store.dataset_path).n_demos == 2
        assert (short / "run" / "ray").is_dir()  # Ray's temp dir stays inside the run folder
    finally:
        shutil.rmtree(short, ignore_errors=True)


def test_max_attempts_stops_and_keeps_what_it_has(source_file: SourceFile, tmp_path: Path) -> None:
    result = generate(
        _config(source_file("stack", 0), tmp_path / "cap", num_demos=50, max_attempts=3)
    )
    assert not result.complete
    assert result.stats["attempts"] == 3
    assert "--max-attempts 3" in result.message
    if result.stats["successes"]:
        assert dataset_summary(result.store.dataset_path).n_demos == result.stats["successes"]


def test_source_for_another_task_writes_nothing(source_file: SourceFile, tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="holds demos of task 'pick-place', not 'stack'"):
        generate(_config(source_file("pick-place", 0), tmp_path / "run"))
    assert not (tmp_path / "run").exists()


def test_source_that_fails_replay_is_refused(source_file: SourceFile, tmp_path: Path) -> None:
    good = read_demo(source_file("stack", 0), 0)
    frozen = np.tile(good.actions[0], (len(good), 1))  # never moves: cannot succeed on replay
    bad = Demo(
        good.task,
        good.scene,
        good.eef_poses,
        good.gripper_widths,
        frozen,
        dict(good.object_poses),
        success=True,
        source="tampered",
    )
    path = tmp_path / "bad.hdf5"
    write_source_dataset(path, "stack", [bad], 0)
    with pytest.raises(DatasetError, match="demo_0 .* does not replay to success"):
        generate(_config(path, tmp_path / "run"))
    assert not (tmp_path / "run").exists()


def test_resume_refuses_other_settings_and_bad_annotations(
    source_file: SourceFile, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    generate(_config(source_file("stack", 0), out, num_demos=1))
    with pytest.raises(RunStoreError, match="already holds a run"):
        generate(_config(source_file("stack", 0), out, num_demos=1))
    with pytest.raises(RunStoreError, match="seed: run has 0, asked 5"):
        generate(_config(source_file("stack", 0), out, num_demos=2, seed=5), resume=True)
    saved = next((out / "annotations").iterdir())
    (out / "annotations" / "broken.json").write_text("{not json")
    with pytest.raises(AnnotationError, match="broken.json"):
        generate(_config(source_file("stack", 0), out, num_demos=2), resume=True)
    (out / "annotations" / "broken.json").unlink()
    original = Annotation.model_validate_json(saved.read_text())
    keys = [
        *original.key_poses[:-1],
        original.key_poses[-1].model_copy(update={"timestep": original.num_steps + 499}),
    ]
    stretched = Annotation.build(
        task=original.task,
        num_steps=original.num_steps + 500,
        key_poses=keys,
        provenance=original.provenance,
        description=original.description,
    )
    saved.write_text(stretched.model_dump_json())  # points past the end of its demo
    with pytest.raises(AnnotationError, match="outside the demo|num_steps"):
        generate(_config(source_file("stack", 0), out, num_demos=2), resume=True)


def test_sigkill_then_resume_loses_and_duplicates_nothing(
    source_file: SourceFile, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    source = source_file("stack", 0)
    cmd = [
        sys.executable,
        "-m",
        "demoforge",
        "generate",
        "--task",
        "stack",
        "--source",
        str(source),
        "--num-demos",
        "12",
        "--out",
        str(out),
        "--seed",
        "3",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    journal = out / "journal.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if journal.exists() and len(journal.read_text().splitlines()) >= 4:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_after = len(journal.read_text().splitlines())
    assert 4 <= killed_after < 12, "the run must be killed mid-way"
    assert not (out / "demos.hdf5").exists()
    done = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    records = [json.loads(line) for line in journal.read_text().splitlines()]
    attempts = [r["attempt"] for r in records]
    assert len(attempts) == len(set(attempts)) >= 12
    shards = sorted((out / "shards").iterdir())
    assert len(shards) == sum(r["success"] for r in records) == 12
    with h5py.File(out / "demos.hdf5", "r") as f:
        assert len(f["data"]) == 12
    seeds = _scene_seeds(out / "demos.hdf5")
    assert len(set(seeds)) == 12  # nothing duplicated
    stats = json.loads((out / "stats.json").read_text())
    assert stats["successes"] == 12 and stats["attempts"] == len(records)
