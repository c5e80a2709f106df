"""One rollout attempt: (annotate,) reset a scene, retarget, warp, execute, judge.

The same :func:`run_attempt` runs inline, in a local process pool, or on a Ray actor; it
holds its env, source demos, annotator and retargeter in an :class:`AttemptRunner` built
once per process. New annotations are made here too, so LLM calls run in parallel with
other workers' rollouts.

With a robot set-up the env is a :class:`~demoforge.robot.hardware_env.HardwareTaskEnv`
(inline only): a plan is checked against the safety limits before anything moves, and a
refused plan or command is a failed attempt with the reason.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from demoforge.annotate.base import Annotator, SourceRef
from demoforge.annotate.llm import DEFAULT_MAX_IMAGES
from demoforge.annotate.registry import AnnotatorContext, JobKind, annotator_entry
from demoforge.core import Demo, Observation
from demoforge.core.annotation import Annotation
from demoforge.data.hdf5_layout import iter_demos
from demoforge.envs import make_env
from demoforge.envs.base import PlanShaped, TaskEnv
from demoforge.envs.rollout import execute_actions, execute_stages
from demoforge.errors import DemoforgeError
from demoforge.generate.causes import moved_before_touched
from demoforge.generate.store import ANNOTATION_FAILURE, INVALID_PLAN
from demoforge.geometry.boxes import PlanGeometry
from demoforge.retarget.base import Retargeter, RetargetMode
from demoforge.retarget.geometric import GeometricRetargeter
from demoforge.retarget.plan import Plan, PlanContext, planner, preview
from demoforge.retarget.validate import ValidateMode, Violation, check_plan
from demoforge.robot.errors import UnsafeCommandError

if TYPE_CHECKING:
    from demoforge.llm.config import LLMConfig
    from demoforge.robot.hardware_env import HardwareTaskEnv
    from demoforge.robot.operator import Operator


log = logging.getLogger(__name__)


@dataclass(frozen=True)
class WorkerSettings:
    """What every worker process needs to know, fixed for the run."""

    task: str
    source: Path
    images: bool
    annotator: str = "heuristic"
    retarget: RetargetMode = RetargetMode.LLM
    description: str = ""
    llm: LLMConfig | None = None
    prompt_dir: Path | None = None
    llm_annotation_attempts: int = 3
    robot: Path | None = None
    seed: int = 0
    llm_max_images: int = DEFAULT_MAX_IMAGES
    robot_arm: str | None = None
    validate_plans: ValidateMode = ValidateMode.OFF

    @property
    def validate_mode(self) -> ValidateMode:
        """``validate_plans``; on a robot a faulty plan is always refused."""
        return ValidateMode.REJECT if self.robot is not None else self.validate_plans


@dataclass(frozen=True)
class AttemptJob:
    """One attempt to make.

    ``kind``: try an existing ``annotation`` (``pull``, ``baseline``), or make one of source
    demo ``source_index`` first, then try it (``new``: ``annotation`` is ``None``).
    ``noise_seed`` seeds the attempt's own random choices (a new annotation's options,
    MimicGen's offsets and noise).
    """

    attempt: int
    kind: JobKind
    annotation_id: str
    annotation: Annotation | None
    source_index: int
    scene_seed: int
    noise_seed: int


@dataclass(frozen=True)
class AttemptOutcome:
    """What an attempt produced: ``demo`` only when it succeeded; ``annotation`` when new.

    ``llm_usage`` is the attempt's LLM use (F and G); ``annotation_usage`` the part of it
    that made the new annotation (F), empty for a pull or an annotator without an LLM.
    ``violations``: what the plan validator found (``--validate warn`` rolls such a plan
    out anyway; ``reject`` refuses it, and ``failure`` says why). ``scene_moved``: with
    ``warn``, the objects of a failed rollout that moved before the arm came near them.
    ``unmet``: the success criteria a failed simulated rollout left unmet at its end
    (the env's ``success_report``), which says where a task's rollouts go wrong.
    """

    job: AttemptJob
    success: bool
    demo: Demo | None
    failure: str | None
    sim_s: float
    plan_s: float
    llm_s: float = 0.0
    annotation: Annotation | None = None
    llm_usage: dict[str, float] = field(default_factory=dict)
    annotation_usage: dict[str, float] = field(default_factory=dict)
    violations: tuple[str, ...] = ()
    scene_moved: tuple[str, ...] = ()
    unmet: tuple[str, ...] = ()

    @property
    def annotation_id(self) -> str:
        """The id of the annotation tried ("" when a new one could not be made)."""
        if self.annotation is not None:
            return self.annotation.annotation_id
        return self.job.annotation_id


class AttemptRunner:
    """A task env, the source demos, an annotator and a retargeter, kept across attempts.

    With ``settings.robot`` the env is that robot's, with ``operator`` in the loop (the
    terminal's :class:`~demoforge.robot.operator.ConsoleOperator` when none is given).
    """

    def __init__(self, settings: WorkerSettings, operator: Operator | None = None) -> None:
        self.settings = settings
        self.entry = annotator_entry(settings.annotator)
        self.sources = list(iter_demos(settings.source))
        self.client: Any = None
        if settings.llm is not None:
            from demoforge.llm.client import LLMClient

            self.client = LLMClient(settings.llm)
        self.retargeter = self._retargeter()
        self._unchecked_said = False  # whether the env's lack of plan shapes was logged
        # G looks at the new scene's image; other retargeting only at object poses
        looks = settings.images or self.retargeter.name == "llm"
        self.hardware: HardwareTaskEnv | None = None
        if settings.robot is None:
            self.env: TaskEnv = make_env(
                settings.task, arm=settings.robot_arm, render_on_reset=looks
            )
        else:
            self.hardware = _hardware_env(settings, operator, looks)
            self.env = self.hardware

    def _retargeter(self) -> Retargeter:
        if self.entry.needs_llm and self.settings.retarget is RetargetMode.LLM:
            from demoforge.retarget.llm import LLMRetargeter

            return LLMRetargeter(
                self.client,
                self.settings.description,
                self.sources[0].eef_pose(0).rotation,
                self.settings.prompt_dir,
            )
        return GeometricRetargeter()  # the heuristic's, the baselines', compiled LLM ones'

    def annotator(self, rng: np.random.Generator) -> Annotator:
        """The annotator of a new annotation (a heuristic one draws its options from ``rng``)."""
        s = self.settings
        context = AnnotatorContext(
            s.task, self.sources, s.description, self.client, s.prompt_dir,
            s.llm_annotation_attempts, s.llm_max_images,
        )  # fmt: skip
        return self.entry.make(context, rng)

    def plan(self, job: AttemptJob, annotation: Annotation, first: Observation) -> Plan:
        """The plan for the new scene whose first observation is ``first``."""
        context = PlanContext(
            self.retargeter, self.env.spec.workspace, np.random.default_rng(job.noise_seed)
        )
        plan = planner(self.entry.planner)
        return plan(annotation, self.sources[job.source_index], first, context)

    def run(self, job: AttemptJob) -> AttemptOutcome:
        """Roll out ``job``; an annotation or planning error is a failed attempt, not a crash."""
        usage_before = self._usage()
        annotation, llm_s = job.annotation, 0.0
        if job.kind is JobKind.NEW:
            start = time.perf_counter()
            try:
                rng = np.random.default_rng(job.noise_seed)
                source = SourceRef(str(self.settings.source), job.source_index)
                annotation = self.annotator(rng).annotate(
                    self.sources[job.source_index], source, rng
                )
            except DemoforgeError as exc:
                failed = self._failed(
                    job,
                    f"{ANNOTATION_FAILURE}: {exc}",
                    0.0,
                    0.0,
                    time.perf_counter() - start,
                    None,
                    usage_before,
                )
                return replace(failed, annotation_usage=failed.llm_usage)
            llm_s = time.perf_counter() - start if self.client is not None else 0.0
            made = self._usage_since(usage_before)
            outcome = self._roll_out(job, annotation, llm_s, usage_before)
            return replace(outcome, annotation_usage=made)
        if annotation is None:
            raise ValueError(f"a {job.kind} job needs its annotation")
        return self._roll_out(job, annotation, llm_s, usage_before)

    def _roll_out(
        self,
        job: AttemptJob,
        annotation: Annotation,
        llm_s: float,
        usage_before: dict[str, float],
    ) -> AttemptOutcome:
        start = time.perf_counter()
        first = self.env.reset(job.scene_seed)
        reset_s = time.perf_counter() - start
        try:
            actions = self.plan(job, annotation, first)
            planned_actions = preview(actions, first)  # a staged plan: as seen from first
        except DemoforgeError as exc:
            plan_s = time.perf_counter() - start - reset_s
            return self._failed(
                job, f"planning: {exc}", reset_s, plan_s, llm_s, annotation, usage_before
            )
        planned = time.perf_counter()
        plan_s = planned - start - reset_s
        if self.client is not None and self.retargeter.name == "llm":
            llm_s, plan_s = llm_s + plan_s, 0.0  # G's time is the LLM call
        violations: tuple[str, ...] = ()
        solids: tuple[str, ...] = ()  # the objects whose moves a failure is put down to
        if self.settings.validate_mode is not ValidateMode.OFF:
            geometry = self._plan_geometry()
            if geometry is not None:
                violations = tuple(map(str, self._check(planned_actions, geometry)))
                if self.settings.validate_mode is ValidateMode.WARN:  # the validation study's
                    solids = tuple(box.name for box in geometry.boxes)
            plan_s += time.perf_counter() - planned  # the validator's time is planning's
        if violations and self.settings.validate_mode is ValidateMode.REJECT:
            refused = self._failed(
                job, f"{INVALID_PLAN}: {violations[0]}", reset_s, plan_s, llm_s, annotation,
                usage_before,
            )  # fmt: skip
            return replace(refused, violations=violations)
        outcome = self._execute_plan(job, annotation, actions, first, (reset_s, plan_s, llm_s),
                                     usage_before, solids)  # fmt: skip
        return replace(outcome, violations=violations) if violations else outcome

    def _plan_geometry(self) -> PlanGeometry | None:
        """The env's shapes for the validator (``None``, said once, when it has none)."""
        if isinstance(self.env, PlanShaped):
            return self.env.plan_geometry()
        # said only to whoever asked for the check: on a robot it is on by default
        if self.settings.validate_plans is not ValidateMode.OFF and not self._unchecked_said:
            log.warning("%s has no shapes for the plan validator: its plans go unchecked",
                        self.settings.task)  # fmt: skip
            self._unchecked_said = True
        return None

    def _check(self, actions: NDArray[np.float64], geometry: PlanGeometry) -> tuple[Violation, ...]:
        """The validator's findings on the goals as the env will command them (clipped)."""
        commanded = actions.copy()
        commanded[:, :3] = self.env.spec.workspace.clip(actions[:, :3])
        return check_plan(commanded, geometry)

    def _execute_plan(
        self,
        job: AttemptJob,
        annotation: Annotation,
        actions: Plan,
        first: Observation,
        times: tuple[float, float, float],
        usage_before: dict[str, float],
        solids: tuple[str, ...] = (),
    ) -> AttemptOutcome:
        """Roll the plan out.

        ``times``: the reset's, planning's and the LLM's seconds so far; ``solids``: the
        objects a failed rollout may name as moved before the arm came near them.
        """
        reset_s, plan_s, llm_s = times
        start = time.perf_counter()
        try:
            demo = self._execute(actions, first, annotation)
        except DemoforgeError as exc:  # unsafe, or a stage of a staged plan not made
            cause = "unsafe" if isinstance(exc, UnsafeCommandError) else "planning"
            return self._failed(
                job,
                f"{cause}: {exc}",
                reset_s + time.perf_counter() - start,
                plan_s,
                llm_s,
                annotation,
                usage_before,
            )
        sim_s = reset_s + time.perf_counter() - start
        if not demo.success:
            failed = self._failed(
                job, "rollout did not succeed", sim_s, plan_s, llm_s, annotation, usage_before
            )
            if self.hardware is None:  # on a robot the verdict is the operator's, not a report
                report = self.env.success_report()
                failed = replace(failed, unmet=tuple(k for k, met in report.items() if not met))
            if solids:
                return replace(failed, scene_moved=moved_before_touched(demo, solids))
            return failed
        return AttemptOutcome(
            job,
            True,
            demo,
            None,
            sim_s,
            plan_s,
            llm_s,
            _new(job, annotation),
            self._usage_since(usage_before),
        )

    def _execute(self, plan: Plan, first: Observation, annotation: Annotation) -> Demo:
        """Roll ``plan`` out from ``first``; on a robot the whole plan is checked first.

        A staged plan is checked as made from ``first`` (:func:`preview`); each command it
        then sends is checked again as it goes.
        """
        if self.hardware is not None:
            try:
                self.hardware.check_plan(preview(plan, first))
            except UnsafeCommandError as exc:
                raise UnsafeCommandError(f"plan refused before moving: {exc}") from None
        options: dict[str, Any] = {
            "first": first,
            "images": self.settings.images,
            "source": f"generated:{annotation.annotation_id}",
            # on a robot, success is the operator's verdict at the end, not a per-step read
            "until_success": self.hardware is None,
            "images_of_failures": False,
        }
        if isinstance(plan, np.ndarray):
            return execute_actions(self.env, self.env.scene, plan, **options)
        return execute_stages(self.env, self.env.scene, plan, **options)

    def _failed(
        self,
        job: AttemptJob,
        reason: str,
        sim_s: float,
        plan_s: float,
        llm_s: float,
        annotation: Annotation | None,
        usage_before: dict[str, float],
    ) -> AttemptOutcome:
        return AttemptOutcome(
            job,
            False,
            None,
            reason,
            sim_s,
            plan_s,
            llm_s,
            _new(job, annotation),
            self._usage_since(usage_before),
        )

    def _usage(self) -> dict[str, float]:
        return dict(self.client.usage.to_dict()) if self.client is not None else {}

    def _usage_since(self, before: dict[str, float]) -> dict[str, float]:
        after = self._usage()
        return {k: after[k] - before.get(k, 0) for k in after if isinstance(after[k], int | float)}

    def close(self) -> None:
        """Release the simulator."""
        self.env.close()


def _hardware_env(
    settings: WorkerSettings, operator: Operator | None, looks: bool
) -> HardwareTaskEnv:
    """The task on the robot of ``settings.robot`` (imports the robot layer only then)."""
    from demoforge.envs import task_spec
    from demoforge.robot.operator import ConsoleOperator
    from demoforge.robot.session import open_hardware_env
    from demoforge.robot.setup import load_setup

    assert settings.robot is not None
    return open_hardware_env(
        load_setup(settings.robot),
        task_spec(settings.task),
        operator if operator is not None else ConsoleOperator(),
        seed=settings.seed,
        render_on_reset=looks,
    )


def _new(job: AttemptJob, annotation: Annotation | None) -> Annotation | None:
    """The annotation to report back: only one this attempt made."""
    return annotation if job.kind is JobKind.NEW else None


_RUNNER: AttemptRunner | None = None


def init_worker(settings: WorkerSettings, ready: Any = None) -> None:
    """Process-pool initializer: build this process's runner once, then release ``ready``.

    The worker also ends itself once its coordinator is gone, whatever ended it (even
    ``kill -9``, which leaves the pool no chance to stop its workers).
    """
    global _RUNNER
    coordinator = os.getppid()
    threading.Thread(target=_exit_without, args=(coordinator,), daemon=True).start()
    _RUNNER = AttemptRunner(settings)
    if ready is not None:  # a semaphore: the coordinator counts the workers that can start
        ready.release()


def _exit_without(coordinator: int, period_s: float = 0.5) -> None:
    """Poll the parent pid; a changed one means the coordinator died: exit at once."""
    while os.getppid() == coordinator:
        time.sleep(period_s)
    os._exit(1)


def run_attempt(job: AttemptJob) -> AttemptOutcome:
    """Run ``job`` on this process's runner (see :func:`init_worker`)."""
    if _RUNNER is None:
        raise RuntimeError("init_worker() must run in this process before run_attempt()")
    return _RUNNER.run(job)
