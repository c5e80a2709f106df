"""The run folder: what a generation run has done, on disk, safe against ``kill -9``.

Layout of ``DIR``:

- ``run.json`` — the run's configuration. ``--resume`` checks that it names the same run
  (task, source, seed, ...) and then writes its own settings: a run extended to more demos
  says so.
- ``annotations/<id>.json`` — every annotation tried, saved before its first rollout.
- ``shards/attempt_<n>.hdf5`` — each successful demo, written atomically the moment it
  succeeds (one small file per demo, so memory stays flat and nothing is rewritten).
- ``journal.jsonl`` — one line per finished attempt, appended and fsync'd *after* its
  shard is in place. The journal is the truth: a shard without a journal line is an
  attempt that did not finish (it is removed and the attempt runs again on resume); a torn
  last line is ignored the same way.
- ``demos.hdf5`` — the dataset, assembled from the journal's shards in attempt order when
  the run completes (and again on resume).
- ``stats.json`` — the run's statistics, rewritten atomically as the run goes.
- ``.lock`` — held (an advisory lock, with the holder's pid) by the one process running the
  run; the kernel drops it when that process ends, however it ends.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from demoforge.annotate.registry import annotator_entry
from demoforge.annotate.store import load_annotation
from demoforge.core import Demo
from demoforge.core.annotation import Annotation, validate_against
from demoforge.data.atomic import fsync_directory, write_text_atomic
from demoforge.data.hdf5_layout import read_demo
from demoforge.data.hdf5_writer import DatasetWriter, write_demos
from demoforge.errors import DemoforgeError

LOCK_NAME = ".lock"
ANNOTATION_FAILURE = "annotation"  # the failure cause of an attempt whose annotation failed
INVALID_PLAN = "invalid_plan"  # the failure cause of a plan the validator refused to roll out
_SHARD = re.compile(r"shards/attempt_\d{6,}\.hdf5")  # what save_success names, nothing else


class RunStoreError(DemoforgeError):
    """A run folder that cannot be created, resumed or read."""


@dataclass(frozen=True)
class AttemptRecord:
    """One finished rollout attempt, as the journal keeps it.

    ``kind`` is ``"pull"`` (an existing arm) or ``"new"`` (the first try of a new
    annotation). Times are wall seconds spent in each part of the attempt.
    """

    attempt: int
    kind: str
    annotation_id: str
    scene_seed: int
    success: bool
    shard: str | None = None
    failure: str | None = None
    sim_s: float = 0.0
    plan_s: float = 0.0
    llm_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def rolled_out(self) -> bool:
        """False for a new annotation the annotator could not make: nothing was tried.

        A plan the validator refused counts as tried (a failure of its annotation), though
        it never moved: see :attr:`refused`.
        """
        return not (self.failure or "").startswith(f"{ANNOTATION_FAILURE}:")

    @property
    def refused(self) -> bool:
        """The validator refused the plan before it moved: no rollout ran."""
        return (self.failure or "").startswith(f"{INVALID_PLAN}:")

    @property
    def ran(self) -> bool:
        """A rollout ran: the attempt was tried and its plan was not refused."""
        return self.rolled_out and not self.refused


class RunStore:
    """Reads and writes one run folder (see the module docstring for its layout)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.annotations_dir = self.root / "annotations"
        self.shards_dir = self.root / "shards"
        self.journal_path = self.root / "journal.jsonl"
        self.config_path = self.root / "run.json"
        self.stats_path = self.root / "stats.json"
        self.dataset_path = self.root / "demos.hdf5"
        self.lock_path = self.root / LOCK_NAME
        self._lock: IO[str] | None = None

    # -- one process per run folder ------------------------------------------------------------
    def lock(self, *, create: bool) -> None:
        """Hold the run folder for this process; refuses one another process holds.

        ``create`` makes the folder first (a new run); a resumed run's folder must exist.
        """
        if not create and not self.root.is_dir():
            raise RunStoreError(f"{self.root} holds no run to resume (no such folder)")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            handle = open(self.lock_path, "a+", encoding="utf-8")  # noqa: SIM115 - held
        except OSError as exc:
            raise RunStoreError(f"cannot create the run folder {self.root}: {exc}") from exc
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "unknown"
            handle.close()
            raise RunStoreError(
                f"{self.root} is in use by another demoforge process (pid {holder}); wait for "
                "it to end, or stop it, before running here"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        self._lock = handle

    def unlock(self) -> None:
        """Let the run folder go (a no-op when this process does not hold it)."""
        if self._lock is not None:
            self._lock.close()  # closing the file drops the lock
            self._lock = None

    # -- opening -------------------------------------------------------------------------------
    def create(self, config: Mapping[str, Any]) -> None:
        """Start a new run; refuses a folder that holds one, or holds anything else."""
        if self.config_path.exists() or self.journal_path.exists():
            raise RunStoreError(
                f"{self.root} already holds a run; pass --resume to continue it "
                "or choose another --out"
            )
        present = sorted(p.name for p in self.root.iterdir() if p.name != LOCK_NAME)
        if present:
            shown = ", ".join(present[:3]) + (", ..." if len(present) > 3 else "")
            raise RunStoreError(
                f"{self.root} is not empty ({shown}) and holds no run: choose a new --out, "
                "or empty it first"
            )
        self.write_config(config)  # first: a run killed before its folders exist can resume
        try:
            self.annotations_dir.mkdir(exist_ok=True)
            self.shards_dir.mkdir(exist_ok=True)
        except OSError as exc:
            raise RunStoreError(f"cannot create the run folder {self.root}: {exc}") from exc
        fsync_directory(self.root)

    def write_config(self, config: Mapping[str, Any]) -> None:
        """Replace ``run.json`` atomically (a resumed run's settings, once it is opened)."""
        write_text_atomic(self.config_path, json.dumps(dict(config), indent=2, sort_keys=True))

    def open_existing(
        self, config: Mapping[str, Any], *, keys: tuple[str, ...], paths: tuple[str, ...] = ()
    ) -> None:
        """Resume: the stored config must agree with ``config`` on ``keys``.

        ``paths`` (among ``keys``) name files relative to the run folder (or absolutely, as
        runs before that convention did): they agree when they name the same file.
        """
        if not self.config_path.exists():
            raise RunStoreError(f"{self.root} holds no run to resume (no run.json)")
        try:
            stored = json.loads(self.config_path.read_text())
        except (OSError, ValueError) as exc:
            raise RunStoreError(f"{self.config_path} is unreadable: {exc}") from exc

        def same(key: str) -> bool:
            ours, theirs = stored.get(key), config.get(key)
            if key in paths and ours is not None and theirs is not None:
                return (self.root / ours).resolve() == (self.root / theirs).resolve()
            return bool(ours == theirs)

        differ = [k for k in keys if not same(k)]
        if differ:
            pairs = ", ".join(
                f"{k}: run has {stored.get(k)!r}, asked {config.get(k)!r}" for k in differ
            )
            raise RunStoreError(f"cannot resume {self.root} with different settings ({pairs})")
        self.shards_dir.mkdir(exist_ok=True)
        self.annotations_dir.mkdir(exist_ok=True)
        self._drop_unjournaled_shards()

    # -- the journal ---------------------------------------------------------------------------
    def records(self) -> list[AttemptRecord]:
        """Every journaled attempt, in journal order; a torn last line is skipped."""
        if not self.journal_path.exists():
            return []
        records = []
        lines = self.journal_path.read_text().splitlines()
        for number, line in enumerate(lines, start=1):
            try:
                records.append(AttemptRecord(**json.loads(line)))
            except (ValueError, TypeError, RecursionError) as exc:
                if number == len(lines):  # killed mid-append: that attempt never finished
                    break
                raise RunStoreError(f"{self.journal_path} line {number} is corrupt: {exc}") from exc
            shard = records[-1].shard
            if shard is not None and not _SHARD.fullmatch(str(shard)):
                raise RunStoreError(
                    f"{self.journal_path} line {number} names the shard {shard!r}; a run's "
                    "shards are shards/attempt_<n>.hdf5 inside its folder"
                )
        return records

    def save_success(self, attempt: int, demo: Demo, env_kwargs: Mapping[str, Any]) -> str:
        """Write a successful demo's shard (atomically) and return its relative path."""
        relative = f"shards/attempt_{attempt:06d}.hdf5"
        write_demos(self.root / relative, [demo], env_kwargs, np.random.default_rng(0))
        return relative

    def append(self, record: AttemptRecord) -> None:
        """Append one attempt to the journal, durably (its shard is durable already)."""
        line = json.dumps(asdict(record), sort_keys=True)
        new = not self.journal_path.exists()
        with open(self.journal_path, "a", encoding="utf-8") as journal:
            journal.write(line + "\n")
            journal.flush()
            os.fsync(journal.fileno())
        if new:  # the journal's own directory entry
            fsync_directory(self.root)

    def _drop_unjournaled_shards(self) -> None:
        self._repair_torn_journal()
        kept = {r.shard for r in self.records() if r.shard}
        for shard in self.shards_dir.iterdir():
            relative = f"shards/{shard.name}"
            if relative not in kept:  # an attempt killed between its shard and its journal line
                shard.unlink()

    def _repair_torn_journal(self) -> None:
        """Cut a torn last line, so the next append starts on a line of its own."""
        if not self.journal_path.exists():
            return
        text = self.journal_path.read_text()
        if text and not text.endswith("\n"):
            write_text_atomic(self.journal_path, text[: text.rfind("\n") + 1])

    # -- outputs -------------------------------------------------------------------------------
    def write_stats(self, stats: Mapping[str, Any]) -> None:
        """Replace ``stats.json`` atomically."""
        write_text_atomic(self.stats_path, json.dumps(dict(stats), indent=2, sort_keys=True))

    def successful_shards(self) -> Iterator[Path]:
        """The shards of the journal's successful demos, in attempt order."""
        for record in sorted(self.records(), key=lambda r: r.attempt):
            if record.success and record.shard:
                yield self.root / record.shard

    def successful_demos(self) -> Iterator[Demo]:
        """The journal's successful demos, in attempt order, one at a time."""
        for shard in self.successful_shards():
            yield read_demo(shard, 0)

    def assemble_dataset(self, env_name: str, env_kwargs: Mapping[str, Any], seed: int) -> int:
        """Write ``demos.hdf5`` from the shards (atomically); return how many demos."""
        rng = np.random.default_rng(np.random.SeedSequence([seed, 3]))
        with DatasetWriter(self.dataset_path, env_kwargs, rng, env_name=env_name) as writer:
            for shard in self.successful_shards():
                writer.add_copy(shard)
        return writer.n_demos


# Settings only an LLM annotator reads: a run of another annotator records them, unused.
LLM_SETTINGS = (
    "llm",
    "retarget",
    "description",
    "prompt_dir",
    "llm_annotation_attempts",
    "llm_max_images",
)


def settings_in_use(record: Mapping[str, Any]) -> dict[str, Any]:
    """A ``run.json`` record without the settings its annotator does not read."""
    name = record.get("annotator")
    if not isinstance(name, str) or annotator_entry(name).needs_llm:
        return dict(record)
    return {key: value for key, value in record.items() if key not in LLM_SETTINGS}


def recorded_source(root: Path, config: Mapping[str, Any]) -> Path | None:
    """The source dataset the run in ``root`` was generated from (``None``: none recorded).

    ``run.json`` names it relative to the run folder (see ``GenerateConfig.identity``), so
    it is found from any working folder, and after the run and its source moved together.
    """
    if not config.get("source"):
        return None
    return root / str(config["source"])


@dataclass(frozen=True, eq=False)
class BestAnnotation:
    """A run's best annotation, its source demo (from ``source_file``), the run's scene seeds."""

    annotation: Annotation
    source: Demo
    posterior_mean: float
    run_dir: Path
    scene_seeds: tuple[int, ...]
    source_file: Path


class RunFolder:
    """A generation run folder, read only: the one reader of its files outside the loop.

    ``config`` (``run.json``), ``stats`` (``stats.json``), ``records`` (the journal),
    ``annotations``, ``source`` and :meth:`best_annotation`; every problem is a
    :class:`RunStoreError` naming the file. ``root`` may also be the run's ``annotations/``.
    """

    def __init__(self, root: str | os.PathLike[str]) -> None:
        path = Path(root)
        if path.name == "annotations" and (path.parent / "run.json").exists():
            path = path.parent
        if not path.is_dir():
            raise RunStoreError(f"run folder {path} not found (expected the --out of `generate`)")
        self.root = path
        self.store = RunStore(path)

    def _json(self, path: Path, what: str, *, required: bool) -> dict[str, Any]:
        if not path.exists():
            if required:
                raise RunStoreError(
                    f"{self.root} is not a generation run folder: it has no {path.name} ({what})"
                )
            return {}
        try:
            value = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise RunStoreError(f"{path} is unreadable: {exc}") from None
        if not isinstance(value, dict):
            raise RunStoreError(f"{path} must hold a JSON object, got {type(value).__name__}")
        return value

    def config(self) -> dict[str, Any]:
        """``run.json``: the run's settings."""
        return self._json(self.store.config_path, "the run's settings", required=True)

    def stats(self, *, required: bool = False) -> dict[str, Any]:
        """``stats.json`` (``{}`` before the first is written, unless ``required``)."""
        return self._json(self.store.stats_path, "written by demoforge generate", required=required)

    def records(self) -> list[AttemptRecord]:
        """The journal's attempts."""
        return self.store.records()

    def annotations(self) -> dict[str, Annotation]:
        """Every annotation the run saved, by id."""
        found: dict[str, Annotation] = {}
        if self.store.annotations_dir.is_dir():
            for path in sorted(self.store.annotations_dir.glob("*.json")):
                annotation = load_annotation(path)
                found[annotation.annotation_id] = annotation
        return found

    def settings(self) -> dict[str, Any]:
        """``run.json`` without the settings its annotator does not read."""
        return settings_in_use(self.config())

    def source(self) -> Path | None:
        """The source dataset the run was generated from (``None``: no ``run.json`` names one)."""
        if not self.store.config_path.exists():
            return None
        return recorded_source(self.root, self.config())

    def best_annotation(self) -> BestAnnotation:
        """The arm with the highest posterior mean (``stats.json``'s ``best_annotation``).

        The source demo is read from the run's recorded source file, else from the
        annotation's provenance.
        """
        best = self.stats(required=True).get("best_annotation")
        if best is None:
            raise RunStoreError(
                f"run {self.root} has no annotation that ever succeeded; nothing to replay"
            )
        try:
            best_id, mean = str(best["annotation_id"]), float(best["posterior_mean"])
        except (KeyError, TypeError, ValueError) as exc:
            raise RunStoreError(
                f"{self.store.stats_path} has no usable best annotation: {exc!r}"
            ) from None
        annotation = load_annotation(self.store.annotations_dir / f"{best_id}.json")
        source = self.source() or Path(annotation.provenance.source_file)
        demo = read_demo(source, annotation.provenance.source_demo)
        validate_against(annotation, demo)
        seeds = tuple(r.scene_seed for r in self.records())
        return BestAnnotation(annotation, demo, mean, self.root, seeds, source)
