"""The generation loop (paper §III-D): choose, roll out, keep successes, learn, repeat.

Until ``num_demos`` successes: the bandit picks an annotation (or asks for a new one), a
worker retargets and warps it to a fresh scene and rolls it out, a success is saved at
once, and the outcome updates the bandit. Everything the loop learns is in the run store's
journal, so ``resume`` rebuilds the exact state of a killed run. On a robot the operator
may stop the run (:class:`~demoforge.robot.errors.OperatorAbort`): the attempt under way
is dropped, everything before it is kept, and ``resume`` goes on from there.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from demoforge.annotate.base import SourceRef
from demoforge.annotate.registry import AnnotatorContext, JobKind
from demoforge.annotate.store import load_annotations, save_annotation
from demoforge.core.annotation import Annotation, AnnotationError, validate_against
from demoforge.data.sources import env_kwargs_for
from demoforge.generate import bandit
from demoforge.generate.backends import Backend, InlineBackend, ProcessBackend, RayBackend
from demoforge.generate.config import (
    RESUME_KEYS,
    RESUME_PATHS,
    BackendKind,
    GenerateConfig,
)
from demoforge.generate.sources import load_checked_sources
from demoforge.generate.stats import cost_model, cost_summary, run_stats
from demoforge.generate.store import AttemptRecord, RunFolder, RunStore, RunStoreError
from demoforge.generate.worker import AttemptJob, AttemptOutcome, WorkerSettings
from demoforge.robot.errors import OperatorAbort
from demoforge.text import counted

if TYPE_CHECKING:
    from demoforge.robot.operator import Operator

DECISION_STREAM, SCENE_STREAM, NOISE_STREAM = 10, 11, 12


def attempt_seed(seed: int, stream: int, attempt: int) -> int:
    """A seed for one attempt's choice, independent of every other attempt's."""
    return int(np.random.SeedSequence([seed, stream, attempt]).generate_state(1)[0])


@dataclass
class RunState:
    """What the loop knows: the journal so far, the arms, the bandit posterior."""

    records: list[AttemptRecord] = field(default_factory=list)
    arms: list[str] = field(default_factory=list)
    bandit: bandit.BanditState = field(default_factory=bandit.BanditState)

    @property
    def successes(self) -> int:
        """Successful attempts so far."""
        return sum(r.success for r in self.records)

    def learn(self, record: AttemptRecord) -> None:
        """Fold one finished attempt into the state."""
        self.records.append(record)
        if not record.rolled_out:  # as the paper does: the reply is discarded, ask again
            return
        if record.kind == JobKind.NEW:
            self.bandit = bandit.record_new_annotation(self.bandit, record.success)
            if record.success:
                self.arms.append(record.annotation_id)
        elif record.kind == JobKind.PULL:
            self.bandit = bandit.update(
                self.bandit, self.arms.index(record.annotation_id), record.success
            )

    @classmethod
    def from_records(cls, records: list[AttemptRecord]) -> RunState:
        """Replay a journal."""
        state = cls()
        for record in records:
            state.learn(record)
        return state


@dataclass(frozen=True)
class GenerateResult:
    """Where the run's outputs are and what it achieved (``aborted``: the operator stopped it)."""

    store: RunStore
    stats: dict[str, Any]
    complete: bool
    message: str
    aborted: bool = False


ProgressHook = Callable[[dict[str, Any]], None]


class Generator:
    """One run of the loop; see :func:`generate`."""

    def __init__(
        self, config: GenerateConfig, resume: bool, operator: Operator | None = None
    ) -> None:
        self.config = config
        self.operator = operator
        self.store = RunStore(config.out)
        # demos recorded on a robot have no simulator to replay in
        self.sources = load_checked_sources(config.source, config.task, replay=config.robot is None)
        self.store.lock(create=not resume)  # held until generate() ends
        try:
            self._open(config, resume)
        except BaseException:
            self.store.unlock()
            raise

    def _open(self, config: GenerateConfig, resume: bool) -> None:
        if resume:
            self.store.open_existing(config.identity(), keys=RESUME_KEYS, paths=RESUME_PATHS)
            self.store.write_config(config.to_record())  # e.g. its new --num-demos
        else:
            self.store.create(config.to_record())
        records = self.store.records()
        self.state = RunState.from_records(records)
        self.annotations = self._load_annotations()
        self.next_attempt = max((r.attempt for r in records), default=-1) + 1
        self.bandit_config = bandit.BanditConfig(
            n_virtual_runs=config.bandit_virtual_runs, n_prior_samples=config.bandit_prior_samples
        )
        previous = RunFolder(config.out).stats().get("time_s", {})
        self.previous_wall = float(previous.get("wall", 0.0))
        self.previous_coordinator = float(previous.get("coordinator", 0.0))
        self.previous_startup = float(previous.get("startup", 0.0))
        if config.annotator_entry.uses_bandit:
            bandit.warm_up(self.bandit_config)

    def _load_annotations(self) -> dict[str, Annotation]:
        """The run's saved annotations, each checked against the source demo it names."""
        annotations = {}
        for annotation in load_annotations(self.store.annotations_dir):
            index = annotation.provenance.source_demo
            if index >= len(self.sources):
                raise AnnotationError(
                    f"annotation {annotation.annotation_id} names source demo {index}, "
                    f"but {self.config.source} has {len(self.sources)}"
                )
            validate_against(annotation, self.sources[index])
            annotations[annotation.annotation_id] = annotation
        missing = [a for a in self.state.arms if a not in annotations]
        if missing:
            raise RunStoreError(
                f"{self.store.annotations_dir} lacks the annotations of arms {missing}"
            )
        return annotations

    # -- choosing the next attempt -------------------------------------------------------------
    def next_job(self) -> AttemptJob:
        """Decide what the next attempt does (pending attempts do not count yet)."""
        attempt = self.next_attempt
        self.next_attempt += 1
        rng = np.random.default_rng(attempt_seed(self.config.seed, DECISION_STREAM, attempt))
        scene = attempt_seed(self.config.seed, SCENE_STREAM, attempt)
        noise = attempt_seed(self.config.seed, NOISE_STREAM, attempt)
        if not self.config.annotator_entry.uses_bandit:
            return self._baseline_annotation_job(attempt, rng, scene, noise)
        remaining = self.config.num_demos - self.state.successes
        decision = bandit.decide(
            self.state.bandit, remaining, rng, self.bandit_config, self.annotation_cost()
        )
        if decision.kind is bandit.DecisionKind.NEW_ANNOTATION:  # the worker makes it
            index = int(rng.integers(len(self.sources)))
            return AttemptJob(attempt, JobKind.NEW, "", None, index, scene, noise)
        assert decision.arm is not None
        annotation = self.annotations[self.state.arms[decision.arm]]
        return AttemptJob(
            attempt,
            JobKind.PULL,
            annotation.annotation_id,
            annotation,
            annotation.provenance.source_demo,
            scene,
            noise,
        )

    def cost_model(self) -> bandit.CostModel | None:
        """The run's prices so far (see :func:`~demoforge.generate.stats.cost_model`)."""
        c = self.config
        return cost_model(self.state.records, c.hour_price_usd, c.rollout_cost)

    def annotation_cost(self) -> float:
        """What a new annotation is charged, in rollouts: 0 under the paper's rule."""
        if self.config.bandit is not bandit.BanditRule.COST_AWARE:
            return 0.0
        model = self.cost_model()
        return model.annotation_cost if model is not None else 0.0

    def _baseline_annotation_job(
        self, attempt: int, rng: np.random.Generator, scene: int, noise: int
    ) -> AttemptJob:
        """A baseline's fixed annotation of a source demo picked at random (made once)."""
        index = int(rng.integers(len(self.sources)))
        existing = [a for a in self.annotations.values() if a.provenance.source_demo == index]
        annotation = existing[0] if existing else self._new_annotation_of(index, rng)
        return AttemptJob(
            attempt, JobKind.BASELINE, annotation.annotation_id, annotation, index, scene, noise
        )

    def _new_annotation_of(self, index: int, rng: np.random.Generator) -> Annotation:
        c = self.config
        context = AnnotatorContext(c.task, self.sources, c.task_description)
        annotator = c.annotator_entry.make(context, rng)
        annotation = annotator.annotate(self.sources[index], SourceRef(str(c.source), index), rng)
        save_annotation(annotation, self.store.annotations_dir)
        self.annotations[annotation.annotation_id] = annotation
        return annotation

    # -- recording outcomes --------------------------------------------------------------------
    def record(self, outcome: AttemptOutcome) -> None:
        """Save a success's shard, then journal the attempt, then learn from it."""
        job = outcome.job
        if outcome.annotation is not None:  # saved before the attempt is journaled
            save_annotation(outcome.annotation, self.store.annotations_dir)
            self.annotations[outcome.annotation.annotation_id] = outcome.annotation
        shard = None
        if outcome.success and outcome.demo is not None:
            shard = self.store.save_success(
                job.attempt, outcome.demo, env_kwargs_for(self.config.task, self.config.robot_arm)
            )
        record = AttemptRecord(
            attempt=job.attempt,
            kind=job.kind,
            annotation_id=outcome.annotation_id,
            scene_seed=job.scene_seed,
            success=outcome.success,
            shard=shard,
            failure=outcome.failure,
            sim_s=outcome.sim_s,
            plan_s=outcome.plan_s,
            llm_s=outcome.llm_s,
            extra={
                "source_demo": job.source_index,
                "llm": outcome.llm_usage,
                **(
                    {"annotation_llm": outcome.annotation_usage} if outcome.annotation_usage else {}
                ),  # fmt: skip
                **({"validation": list(outcome.violations)} if outcome.violations else {}),
                **({"scene_moved": list(outcome.scene_moved)} if outcome.scene_moved else {}),
                **({"unmet": list(outcome.unmet)} if outcome.unmet else {}),
            },
        )
        self.store.append(record)
        self.state.learn(record)

    def annotator_gave_up(self) -> bool:
        """The last ``max_annotation_failures`` new annotations all failed to be made at all."""
        news = [r for r in self.state.records if r.kind == JobKind.NEW]
        tail = news[-self.config.max_annotation_failures :]
        return len(tail) == self.config.max_annotation_failures and not any(
            r.rolled_out for r in tail
        )

    def stats(self, wall_s: float, coordinator_s: float, startup_s: float) -> dict[str, Any]:
        """Current statistics (times include earlier sessions of a resumed run)."""
        stats = run_stats(
            self.state.records,
            self.state.arms,
            self.state.bandit,
            self.previous_wall + wall_s,
            self.previous_coordinator + coordinator_s,
            self.config.workers,
            self.previous_startup + startup_s,
        )
        stats.update(
            cost=cost_summary(self.state.records, self.cost_model(), self.config.bandit.value),
            num_demos=self.config.num_demos,
            task=self.config.task,
            annotator=self.config.annotator,
            workers=self.config.workers,
            backend=self.config.backend.value,
        )
        return stats

    def backend(self) -> Backend:
        """The configured execution backend."""
        c = self.config
        settings = WorkerSettings(
            c.task,
            c.source,
            c.images,
            c.annotator,
            c.retarget,
            c.task_description,
            c.llm,
            c.prompt_dir,
            c.llm_annotation_attempts,
            c.robot,
            c.seed,
            llm_max_images=c.llm_max_images,
            robot_arm=c.robot_arm,
            validate_plans=c.validate_plans,
        )
        if c.robot is not None:  # GenerateConfig allows a robot only with one local worker
            return InlineBackend(settings, self.operator)
        if self.config.backend is BackendKind.RAY:
            return RayBackend(
                settings, self.config.workers, self.config.ray_address, self.store.root / "ray"
            )
        if self.config.workers == 1:
            return InlineBackend(settings)
        return ProcessBackend(settings, self.config.workers)


REPORT_EVERY_S = 0.5  # stats.json and the progress hook, at most this often (and at the end)


def generate(
    config: GenerateConfig,
    *,
    resume: bool = False,
    on_progress: ProgressHook | None = None,
    operator: Operator | None = None,
) -> GenerateResult:
    """Generate ``config.num_demos`` successful demos into ``config.out`` (see module doc).

    Start-up (checking the sources, starting the workers) is timed apart from the run. With
    parallel workers the next attempt is decided while they run, so a worker that returns
    gets its next attempt at once; that decision counts the running attempts as pending.
    ``operator``: who is in the loop of a robot run (default: the terminal).
    """
    launch = time.perf_counter()
    run = Generator(config, resume, operator)
    try:
        return _run(run, config, launch, on_progress)
    finally:
        run.store.unlock()


def _run(
    run: Generator, config: GenerateConfig, launch: float, on_progress: ProgressHook | None
) -> GenerateResult:
    stopped: OperatorAbort | None = None
    waiting = 0.0
    attempts_left = config.attempt_limit - len(run.state.records)
    with run.backend() as backend:
        backend.start()
        start = last_report = time.perf_counter()
        startup = start - launch
        spare: AttemptJob | None = None  # decided ahead, for the next free worker
        while run.state.successes < config.num_demos:
            needed = config.num_demos - run.state.successes
            while backend.has_room and backend.in_flight < needed and attempts_left > 0:
                backend.submit(spare or run.next_job())
                spare = None
                attempts_left -= 1
            if backend.in_flight == 0 or run.annotator_gave_up():
                break
            if backend.capacity > 1 and spare is None and attempts_left > 0:
                spare = run.next_job()
            wait_start = time.perf_counter()
            try:
                outcome = backend.next_outcome()
            except OperatorAbort as exc:  # the attempt under way is dropped, not journaled
                stopped = exc
                break
            waiting += time.perf_counter() - wait_start
            needed -= outcome.success
            if spare is not None and 0 < needed and backend.in_flight < needed and backend.has_room:
                backend.submit(spare)  # before saving the outcome: the worker is free now
                spare = None
                attempts_left -= 1
            run.record(outcome)
            now = time.perf_counter()
            if now - last_report >= REPORT_EVERY_S:
                stats = run.stats(now - start, now - start - waiting, startup)
                run.store.write_stats(stats)
                if on_progress is not None:
                    on_progress(stats)
                last_report = now
    wall = time.perf_counter() - start
    stats = run.stats(wall, wall - waiting, startup)
    if on_progress is not None:
        on_progress(stats)
    complete = run.state.successes >= config.num_demos
    count = 0
    if run.state.successes:
        count = run.store.assemble_dataset(
            config.task, env_kwargs_for(config.task, config.robot_arm), config.seed
        )
    run.store.write_stats(stats)
    message = _summary(run, config, complete, count, stopped)
    return GenerateResult(run.store, stats, complete, message, stopped is not None)


def _summary(
    run: Generator,
    config: GenerateConfig,
    complete: bool,
    count: int,
    stopped: OperatorAbort | None = None,
) -> str:
    """One line on how the run ended."""
    if complete:
        return f"{counted(count, 'demo')} in {run.store.dataset_path}"
    attempts = len(run.state.records)
    if stopped is not None:
        ended = (
            f"{stopped} after {counted(attempts, 'attempt')}; continue it with --resume --out "
            f"{run.store.root}"
        )
    elif run.annotator_gave_up():
        last = next(r.failure for r in reversed(run.state.records) if r.kind == JobKind.NEW)
        ended = (
            f"stopped: the annotator gave no usable annotation {config.max_annotation_failures} "
            f"times in a row (last: {last})"
        )
    else:
        ended = (
            f"stopped after {counted(attempts, 'attempt')} (--max-attempts {config.attempt_limit})"
        )
    if count:
        return (
            f"{ended}; kept {count} of {counted(config.num_demos, 'demo')} in "
            f"{run.store.dataset_path}"
        )
    return f"{ended}; no successful demo"
