"""The configuration of a generation run: a pydantic model the CLI (or a YAML file) fills."""

from __future__ import annotations

import os
from enum import StrEnum
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from demoforge.annotate.llm import DEFAULT_MAX_IMAGES
from demoforge.annotate.registry import AnnotatorEntry, annotator_entry
from demoforge.core.annotation import AnnotationError
from demoforge.envs.registry import task_spec
from demoforge.generate.bandit.cost import (
    ROBOT_HOUR_PRICE_USD,
    SIMULATION_HOUR_PRICE_USD,
    BanditRule,
)
from demoforge.llm.config import LLMConfig
from demoforge.retarget.base import RetargetMode
from demoforge.retarget.validate import ValidateMode


class BackendKind(StrEnum):
    """Where rollouts run: local processes, or a Ray cluster."""

    LOCAL = "local"
    RAY = "ray"


class GenerateConfig(BaseModel):
    """Everything that decides what a generation run does.

    ``max_attempts`` bounds the rollouts of the whole run (default: 20 per requested demo,
    at least 100), so a run whose every attempt fails stops by itself; so does a run whose
    annotator gave no usable annotation ``max_annotation_failures`` times in a row.
    ``robot``: a hardware set-up file (:mod:`demoforge.robot.setup`); the rollouts then run on
    that robot, one at a time, with an operator in the loop, instead of in the simulator.
    ``bandit``: the add-an-annotation rule (:class:`BanditRule`); ``rollout_cost`` [s] and
    ``hour_price`` [USD per hour of rollouts] price a rollout against an annotation
    (:class:`~demoforge.generate.bandit.cost.CostModel`; default: the measured rollout time,
    and :attr:`hour_price_usd`). ``validate_plans``: what to do with a plan the validator
    (:mod:`demoforge.retarget.validate`) finds fault with; on a robot always ``reject``.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    task: str
    source: Path
    out: Path
    num_demos: int = Field(ge=1)
    annotator: str = "heuristic"
    workers: int = Field(default=1, ge=1, le=256)
    backend: BackendKind = BackendKind.LOCAL
    ray_address: str | None = None
    seed: int = Field(default=0, ge=0)
    images: bool = False
    max_attempts: int | None = Field(default=None, ge=1)
    bandit_virtual_runs: int = Field(default=1000, ge=1)
    bandit_prior_samples: int = Field(default=200, ge=1)
    bandit: BanditRule = BanditRule.PAPER
    rollout_cost: float | None = Field(default=None, gt=0)
    hour_price: float | None = Field(default=None, gt=0)
    validate_plans: ValidateMode = ValidateMode.OFF
    llm: LLMConfig | None = None
    retarget: RetargetMode = RetargetMode.LLM
    description: str | None = None
    prompt_dir: Path | None = None
    llm_annotation_attempts: int = Field(default=3, ge=1)
    llm_max_images: int = Field(default=DEFAULT_MAX_IMAGES, ge=1)
    max_annotation_failures: int = Field(default=10, ge=1)
    robot: Path | None = None
    robot_arm: str | None = None

    @field_validator("annotator")
    @classmethod
    def _known_annotator(cls, name: str) -> str:
        try:
            annotator_entry(name)
        except AnnotationError as exc:
            raise ValueError(str(exc)) from None
        return name

    @model_validator(mode="after")
    def _llm_needs_a_model(self) -> GenerateConfig:
        if self.annotator_entry.needs_llm and self.llm is None:
            raise ValueError(
                f"--annotator {self.annotator} needs an LLM (--llm MODEL, and --llm-base-url "
                "for a local server)"
            )
        return self

    @property
    def annotator_entry(self) -> AnnotatorEntry:
        """The registry's entry of ``annotator`` (an unknown name fails validation)."""
        return annotator_entry(self.annotator)

    @model_validator(mode="after")
    def _hardware_runs_inline(self) -> GenerateConfig:
        if self.robot is not None and (self.workers > 1 or self.backend is BackendKind.RAY):
            raise ValueError(
                "--robot rolls out on one robot, one attempt at a time: drop --workers and "
                "--backend ray"
            )
        return self

    @property
    def task_description(self) -> str:
        """The description shown to the LLM: the user's, else the task's own."""
        return self.description or task_spec(self.task).description

    @model_validator(mode="after")
    def _known_task(self) -> GenerateConfig:
        task_spec(self.task).check_arm(self.robot_arm)  # unknown task or arm: listed
        return self

    @property
    def hour_price_usd(self) -> float:
        """What an hour of rollouts costs: ``hour_price``, else the simulation's or a robot's."""
        if self.hour_price is not None:
            return self.hour_price
        return ROBOT_HOUR_PRICE_USD if self.robot is not None else SIMULATION_HOUR_PRICE_USD

    @property
    def attempt_limit(self) -> int:
        """The effective ``max_attempts``."""
        return self.max_attempts if self.max_attempts is not None else max(100, 20 * self.num_demos)

    def identity(self) -> dict[str, Any]:
        """The settings a resumed run must share with the run it continues.

        Files are named relative to the run folder (``out``), so a run and its source that
        move, or are cloned, together still agree, and ``run.json`` names no machine's paths.
        """
        return {
            "task": self.task,
            "source": path_from_run(self.source, self.out),
            "annotator": self.annotator,
            "seed": self.seed,
            "images": self.images,
            "retarget": self.retarget.value,
            "robot": path_from_run(self.robot, self.out) if self.robot is not None else None,
            "robot_arm": self.robot_arm,
        }

    def to_record(self) -> dict[str, Any]:
        """JSON-ready form for ``run.json``."""
        return {**self.model_dump(mode="json"), **self.identity()}


def path_from_run(path: Path, run: Path) -> str:
    """``path`` as ``run.json`` records it: relative to the run folder ``run``."""
    try:
        return os.path.relpath(path.resolve(), run.resolve())
    except ValueError:  # on another drive (Windows): no relative path exists
        return str(path.resolve())


RESUME_KEYS = ("task", "source", "annotator", "seed", "images", "retarget", "robot", "robot_arm")
RESUME_PATHS = ("source", "robot")  # named relative to the run folder
