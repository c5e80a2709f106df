"""One process per run folder, nothing replaced that is not a run's, and durable writes.

Fault injection: a second process on a running run, a folder holding someone's files,
fsync watched call by call, SIGTERM and SIGKILL to a coordinator with two workers.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from clitools import assert_one_error_line, run_cli, with_ctrl_c
from demoforge.data import dataset_summary, iter_demos
from demoforge.data.hdf5_layout import read_demo
from demoforge.generate.store import AttemptRecord, RunStore, RunStoreError

SourceFile = Callable[[str, int], Path]


def _generate(source: Path, out: Path, *extra: str, demos: int = 400) -> list[str]:
    return [sys.executable, "-m", "demoforge", "generate", "-t", "stack", "-s", str(source),
            "-n", str(demos), "-o", str(out), *extra]  # fmt: skip


def _wait_for(ready: Callable[[], bool], process: subprocess.Popen[str], seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while not ready():
        assert process.poll() is None, "the run ended before the test could act"
        assert time.monotonic() < deadline, "the run made no progress"
        time.sleep(0.1)


def _successes(out: Path) -> int:
    journal = out / "journal.jsonl"
    if not journal.exists():
        return 0
    return sum(json.loads(line)["success"] for line in journal.read_text().splitlines())


def _children(pid: int) -> set[int]:
    """Processes whose parent is ``pid`` (Linux /proc)."""
    kids = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.add(int(stat.parent.name))
    return kids


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(pid)
    return alive


def test_a_second_process_on_a_running_run_is_refused(
    source_file: SourceFile, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    first = subprocess.Popen(_generate(source_file("stack", 0), out), stderr=subprocess.PIPE,
                             stdout=subprocess.DEVNULL, text=True,
                             preexec_fn=with_ctrl_c)  # fmt: skip
    try:
        _wait_for(lambda: _successes(out) >= 1, first, 120)
        second = run_cli(*_generate(source_file("stack", 0), out, "--resume")[3:])
        assert_one_error_line(second, f"in use by another demoforge process (pid {first.pid})")
        journal = (out / "journal.jsonl").read_text().splitlines()
        attempts = [json.loads(line)["attempt"] for line in journal]
        assert len(attempts) == len(set(attempts))
    finally:
        first.send_signal(signal.SIGINT)
        first.communicate(timeout=120)
    store = RunStore(out)  # the first process is gone: the folder is free again
    store.lock(create=False)
    store.unlock()


def test_the_lock_names_its_holder_in_one_process_too(tmp_path: Path) -> None:
    holder, other = RunStore(tmp_path / "run"), RunStore(tmp_path / "run")
    holder.lock(create=True)
    with pytest.raises(
        RunStoreError, match=rf"in use by another demoforge process \(pid {os.getpid()}\)"
    ):  # noqa: E501
        other.lock(create=True)
    holder.unlock()
    other.lock(create=True)
    other.unlock()
    with pytest.raises(RunStoreError, match="holds no run to resume"):
        RunStore(tmp_path / "nothing").lock(create=False)
    assert not (tmp_path / "nothing").exists()


def test_a_folder_that_holds_no_run_is_never_written_into(
    source_file: SourceFile, tmp_path: Path
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "demos.hdf5").write_bytes(b"my own data")
    (out / "stats.json").write_text("{}")
    done = run_cli(*_generate(source_file("stack", 0), out)[3:])
    assert_one_error_line(done, "is not empty (demos.hdf5, stats.json) and holds no run")
    assert (out / "demos.hdf5").read_bytes() == b"my own data"
    assert sorted(p.name for p in out.iterdir()) == [".lock", "demos.hdf5", "stats.json"]


def test_a_shard_and_its_folder_are_durable_before_its_journal_line(
    source_file: SourceFile, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    store = RunStore(tmp_path / "run")
    store.lock(create=True)
    store.create({"task": "stack"})
    synced: list[str] = []
    real_fsync = os.fsync

    def watched(fd: int) -> None:
        synced.append(os.readlink(f"/proc/self/fd/{fd}"))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", watched)
    demo = read_demo(source_file("stack", 0), 0)
    shard = store.save_success(0, demo, {})
    store.append(AttemptRecord(0, "new", "a", 0, True, shard=shard))
    store.unlock()
    root = str(store.root.resolve())
    shard_file = str((store.root / shard).resolve())
    journal = str(store.journal_path.resolve())
    temp = next(i for i, p in enumerate(synced) if ".attempt_000000.hdf5." in p)
    assert synced[temp + 1 :] == [f"{root}/shards", journal, root]
    assert shard_file not in synced  # synced under its temporary name, then renamed
    assert synced.index(f"{root}/shards") < synced.index(journal)


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGKILL], ids=["sigterm", "sigkill"])
def test_the_workers_end_with_their_coordinator(
    source_file: SourceFile, tmp_path: Path, stop: signal.Signals
) -> None:
    out = tmp_path / "run"
    coordinator = subprocess.Popen(
        _generate(source_file("stack", 0), out, "--workers", "2"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    _wait_for(lambda: _successes(out) >= 2, coordinator, 180)
    workers = _children(coordinator.pid)
    assert len(workers) >= 2  # the two workers (and the resource tracker)
    coordinator.send_signal(stop)
    _, stderr = coordinator.communicate(timeout=120)
    if stop == signal.SIGTERM:
        assert coordinator.returncode == 130
        assert stderr.strip().endswith("of 400 demos; rerun with --resume to continue"), stderr
    deadline = time.monotonic() + 20
    while _alive(workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not _alive(workers), "a worker outlived its coordinator"


@pytest.mark.parametrize(
    "shard", ["../../elsewhere.hdf5", "/etc/passwd", "shards/../../x.hdf5", "annotations/a.json"]
)
def test_a_journal_cannot_name_a_shard_outside_the_run(tmp_path: Path, shard: str) -> None:
    store = RunStore(tmp_path / "run")
    store.lock(create=True)
    store.create({"task": "stack"})
    store.append(AttemptRecord(0, "new", "a", 0, True, shard=shard))
    with pytest.raises(RunStoreError, match="line 1 names the shard .* inside its folder"):
        list(store.successful_demos())
    store.unlock()


def test_an_annotation_that_could_not_be_made_is_no_rollout() -> None:
    from demoforge.generate.loop import RunState
    from demoforge.generate.stats import run_stats

    made = AttemptRecord(0, "new", "a", 0, True, shard="shards/attempt_000000.hdf5", llm_s=1.5)
    unmade = AttemptRecord(
        1, "new", "b", 1, False, failure="annotation: no usable reply", llm_s=2.0
    )
    state = RunState.from_records([made, unmade])
    assert state.bandit == RunState.from_records([made]).bandit  # P_add untouched
    stats = run_stats(state.records, state.arms, state.bandit, 1.0, 0.1, 1)
    assert stats["attempts"] == 1 and stats["annotation_failures"] == 1
    assert stats["success_rate"] == 1.0 and stats["first_try"]["success_rate"] == 1.0
    assert stats["failures"] == {"annotation": 1}
    assert stats["time_s"]["llm"] == 3.5  # the failed annotation's LLM calls took time too


def test_the_local_ray_instance_asks_a_token_of_whoever_connects(
    source_file: SourceFile,
) -> None:
    pytest.importorskip("ray")
    pytest.importorskip("ray._private.authentication")
    import shutil
    import tempfile

    import ray

    from demoforge.generate.backends import RayBackend
    from demoforge.generate.worker import WorkerSettings

    short = Path(tempfile.mkdtemp(prefix="dfr", dir="/tmp"))  # Ray's sockets need short paths
    before = os.environ.get("RAY_AUTH_MODE")
    try:
        backend = RayBackend(WorkerSettings("stack", source_file("stack", 0), False), 1, None,
                             short / "ray")  # fmt: skip
        try:
            address = ray.get_runtime_context().gcs_address
            env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_AUTH")}
            intruder = subprocess.run(
                [sys.executable, "-c", f"import ray; ray.init(address={address!r})"],
                env=env, capture_output=True, text=True, timeout=120,
            )  # fmt: skip
            assert intruder.returncode != 0 and "token" in intruder.stderr.lower()
        finally:
            backend.close()
        assert os.environ.get("RAY_AUTH_MODE") == before  # the run's token leaves with it
    finally:
        shutil.rmtree(short, ignore_errors=True)


def test_a_ray_node_lost_mid_run_loses_and_duplicates_nothing(source_file: SourceFile) -> None:
    """Two nodes on this machine (a head and one joining it), the second killed mid-run.

    Not on 127.0.0.1: Ray 2.61 turns a loopback address into the machine's network address
    before it connects (ray-project/ray#59110), where a loopback-only cluster does not listen.
    """
    pytest.importorskip("ray")
    import shutil
    import tempfile

    from ray.cluster_utils import Cluster

    short = Path(tempfile.mkdtemp(prefix="dfc", dir="/tmp"))  # Ray's sockets need short paths
    cluster = Cluster(enable_token_auth=False)
    try:
        cluster.add_node(num_cpus=1)
        second = cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        out = short / "run"
        ray_run = ("--workers", "2", "--backend", "ray", "--ray-address", cluster.address)
        command = _generate(source_file("stack", 0), out, *ray_run, demos=10)
        run = subprocess.Popen(
            command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )
        _wait_for(lambda: _successes(out) >= 3, run, 300)
        cluster.remove_node(second, allow_graceful=False)
        _, stderr = run.communicate(timeout=600)
        assert run.returncode == 0, stderr
        assert "a Ray worker was lost" in stderr  # the second node's, mid-attempt
        journal = [json.loads(x) for x in (out / "journal.jsonl").read_text().splitlines()]
        attempts = [r["attempt"] for r in journal]
        assert len(attempts) == len(set(attempts))  # no attempt journaled twice
        shards = sorted(p.name for p in (out / "shards").iterdir())
        assert len(shards) == sum(r["success"] for r in journal) == 10
        assert dataset_summary(out / "demos.hdf5").n_demos == 10
        seeds = [d.scene.seed for d in iter_demos(out / "demos.hdf5")]
        assert len(set(seeds)) == 10
    finally:
        cluster.shutdown()
        shutil.rmtree(short, ignore_errors=True)
