"""Evaluate an agent in a task: success rate, mean ± std over seeds (``demoforge evaluate``).

As in the paper, each seed is one trial of ``episodes`` rollouts and the report gives the
mean and standard deviation of the trials' success rates. The scenes of seed ``s`` come from
their own seed stream (``SeedSequence([s, EVAL_STREAM, j])``), apart from generation's, and
every scene seed known to be used already (the policy's training demos, the run's attempts,
the source demo) is skipped, so no evaluation scene is one the data was made in.

An episode ends at the first step the task reports success, or after the step budget.
Agents draw no random numbers: the policy runs with its latent at the prior's mean.

The feed-forward plan (``ff``, ``ensemble``) places the annotation's key poses in each scene
by its compiled geometric rules (``retarget=compiled``, the default: no LLM call), or, as
the paper's feed-forward agent does, by the LLM's G (``retarget=llm``): one call per
episode, which sees the scene's first image, so it can read what only the image shows,
such as the flipped goal order of ``stack-flipped``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from demoforge.envs import TaskEnv, make_env
from demoforge.envs.registry import camera_options, task_spec
from demoforge.generate.store import BestAnnotation, RunFolder
from demoforge.llm.config import LLMConfig
from demoforge.policy.agent import Agent
from demoforge.policy.deps import require_torch
from demoforge.policy.disturb import (
    DisturbConfig,
    apply_disturbance,
    displaceable,
    draw_disturbance,
)
from demoforge.policy.ensemble import EnsembleConfig
from demoforge.policy.errors import PolicyError
from demoforge.policy.feedforward import PLAN_FAILURES, FeedForwardAgent
from demoforge.policy.temporal import TemporalConfig
from demoforge.retarget.base import Retargeter, RetargetMode

EVAL_STREAM = 20  # generation draws its scenes from stream 11 (generate.loop.SCENE_STREAM)


class AgentKind(StrEnum):
    """``il``: the trained policy; ``ff``: the best annotation, open loop; ``ensemble``: both."""

    IL = "il"
    FF = "ff"
    ENSEMBLE = "ensemble"

    @property
    def needs_policy(self) -> bool:
        """Whether ``--policy`` is required."""
        return self is not AgentKind.FF

    @property
    def needs_annotations(self) -> bool:
        """Whether ``--annotations`` (a generation run folder) is required."""
        return self is not AgentKind.IL


class EvaluateConfig(BaseModel):
    """Everything that decides what an evaluation does.

    ``threads``: torch's CPU threads. One is fastest for a single observation per step (a
    second thread only adds synchronisation, and stalls badly when the CPU is shared).
    ``retarget``: how the feed-forward plan reaches each scene; ``llm`` needs ``llm`` (the
    server and model of G), and shows G ``description`` (default: the task's own).
    ``robot_arm``: the arm to evaluate on (default: the task's own); a generation run's
    annotations must come from a run on that arm. ``disturb``: move one object of each scene
    mid-episode (:mod:`demoforge.policy.disturb`), the same way for every agent.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True)

    task: str
    agent: AgentKind
    episodes: int = Field(ge=1)
    seeds: tuple[int, ...] = (0,)
    policy: Path | None = None
    annotations: Path | None = None
    temporal: TemporalConfig = Field(default_factory=TemporalConfig)
    ensemble: EnsembleConfig = Field(default_factory=EnsembleConfig)
    max_steps: int | None = Field(default=None, ge=1)
    threads: int = Field(default=1, ge=1)
    retarget: RetargetMode = RetargetMode.COMPILED
    llm: LLMConfig | None = None
    description: str | None = None
    prompt_dir: Path | None = None
    robot_arm: str | None = None
    disturb: DisturbConfig | None = None

    @model_validator(mode="after")
    def _check(self) -> EvaluateConfig:
        task_spec(self.task).check_arm(self.robot_arm)  # unknown task or arm: listed
        if not self.seeds or len(set(self.seeds)) != len(self.seeds) or min(self.seeds) < 0:
            raise ValueError(f"seeds must be distinct non-negative integers, got {self.seeds}")
        if self.agent.needs_policy and self.policy is None:
            raise ValueError(f"--agent {self.agent.value} needs --policy (a trained policy)")
        if self.agent.needs_annotations and self.annotations is None:
            raise ValueError(
                f"--agent {self.agent.value} needs --annotations (a generation run folder)"
            )
        if self.retarget is RetargetMode.LLM:
            if not self.agent.needs_annotations:
                raise ValueError("--retarget llm is for --agent ff or ensemble: IL has no plan")
            if self.llm is None:
                raise ValueError("--retarget llm needs an LLM to ask (--llm, --llm-base-url)")
        return self


@dataclass(frozen=True)
class EpisodeResult:
    """One rollout: its trial seed, index, scene seed, outcome and the agent's log."""

    seed: int
    episode: int
    scene_seed: int
    success: bool
    steps: int
    log: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class EvaluationReport:
    """Success rate per seed (a fraction), their mean and std (``ddof=0``), every episode.

    ``sees``: what the agent is given, in words (:attr:`BuiltAgent.sees`); ``llm_usage``:
    G's calls, tokens and cost (``retarget=llm``; empty otherwise).
    """

    task: str
    agent: AgentKind
    episodes_per_seed: int
    seeds: tuple[int, ...]
    success_rates: tuple[float, ...]
    episodes: tuple[EpisodeResult, ...]
    sees: str = ""
    llm_usage: dict[str, float] = field(default_factory=dict)

    @property
    def mean(self) -> float:
        """Mean success rate over seeds."""
        return float(np.mean(self.success_rates))

    @property
    def std(self) -> float:
        """Standard deviation of the success rate over seeds (population, ``ddof=0``)."""
        return float(np.std(self.success_rates))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "task": self.task,
            "agent": self.agent.value,
            "episodes_per_seed": self.episodes_per_seed,
            "seeds": list(self.seeds),
            "success_rates": list(self.success_rates),
            "mean": self.mean,
            "std": self.std,
            "episodes": [asdict(e) for e in self.episodes],
            "sees": self.sees,
            "llm_usage": self.llm_usage,
        }


def evaluation_scene_seeds(seed: int, n: int, exclude: Iterable[int] = ()) -> list[int]:
    """The ``n`` scene seeds of trial ``seed``: its own stream, minus ``exclude``."""
    skip = set(exclude)
    seeds: list[int] = []
    j = 0
    while len(seeds) < n:
        candidate = int(np.random.SeedSequence([seed, EVAL_STREAM, j]).generate_state(1)[0])
        if candidate not in skip and candidate not in seeds:
            seeds.append(candidate)
        j += 1
    return seeds


@dataclass(frozen=True)
class BuiltAgent:
    """An agent ready to run, the scene seeds its data used, and which images it reads.

    ``sees``: what the agent is given, in words; ``image_size``: ``(width, height)`` [px] the
    env's cameras must draw at, the policy's training images' (``None``: the task's own);
    ``client``: G's LLM client, whose usage the report sums (``None`` without G);
    ``cameras``: the cameras whose images the agent reads.
    """

    agent: Agent
    used_seeds: frozenset[int]
    render_every_step: bool
    render_on_reset: bool
    sees: str
    image_size: tuple[int, int] | None = None
    client: Any = None
    cameras: tuple[str, ...] = ("overview",)

    def env_options(self) -> dict[str, Any]:
        """What the env is built with besides when it renders: image size, cameras."""
        size = {} if self.image_size is None else {"image_size": self.image_size}
        return size | camera_options(self.cameras)


PLAN_SEES = "the plan: every object's ground-truth pose in the scene's first observation"


def build_agent(config: EvaluateConfig) -> BuiltAgent:
    """The agent ``config`` asks for, and the scene seeds its data already used."""
    used: set[int] = set()
    il: Agent | None = None
    images = False
    sees, size = "", None
    cameras: tuple[str, ...] = ("overview",)
    if config.agent.needs_policy:
        assert config.policy is not None
        require_torch()
        from demoforge.policy.checkpoint import load_checkpoint
        from demoforge.policy.il_agent import ILAgent

        policy = load_checkpoint(config.policy, config.task)
        used.update(policy.stats.scene_seeds)
        il, images = ILAgent(policy, config.temporal), policy.config.use_images
        sees, shape = policy.layout.sees(), policy.layout.image_shape
        size = None if shape is None else (shape[1], shape[0])
        if images:
            cameras = (policy.config.camera,)
    if config.agent is AgentKind.IL:
        assert il is not None
        return BuiltAgent(il, frozenset(used), images, images, sees, size, cameras=cameras)
    assert config.annotations is not None
    folder = RunFolder(config.annotations)
    spec = task_spec(config.task)
    made = spec.check_arm(folder.config().get("robot_arm"))
    if made != spec.check_arm(config.robot_arm):
        raise PolicyError(
            f"the run in {folder.root} generated on {made}: evaluate its annotations there "
            f"(--robot-arm {made})"
        )
    best = folder.best_annotation()
    _check_run_task(best.annotation.task, config.task, config.annotations)
    used.update(best.scene_seeds)
    if best.source.scene.seed is not None:
        used.add(int(best.source.scene.seed))
    retargeter, client = _retargeter(config, best)
    looks = client is not None  # G reads the first image of each scene
    ff = FeedForwardAgent(
        best.annotation, best.source, task_spec(config.task).workspace, retargeter
    )
    plan_sees = PLAN_SEES + (" and, for G, its first image" if looks else "")
    if config.agent is AgentKind.FF:
        return BuiltAgent(ff, frozenset(used), False, looks, plan_sees, None, client)
    from demoforge.policy.ensemble import EnsembleAgent

    assert il is not None
    agent = EnsembleAgent(il, ff, config.ensemble)
    both = f"{plan_sees}; the policy: {sees}"
    if looks and "overview" not in cameras:  # G reads the overview's first image
        cameras = ("overview", *cameras)
    return BuiltAgent(agent, frozenset(used), images, images or looks, both, size, client, cameras)


def _retargeter(config: EvaluateConfig, best: BestAnnotation) -> tuple[Retargeter | None, Any]:
    """G and its client for ``retarget=llm``; ``(None, None)`` for the geometric rules."""
    if config.retarget is RetargetMode.COMPILED:
        return None, None
    from demoforge.data.hdf5_layout import read_demo
    from demoforge.llm.client import LLMClient
    from demoforge.retarget.llm import LLMRetargeter

    assert config.llm is not None
    # G speaks in the run's LLM frame: rotations relative to the first pose of its first source
    home = read_demo(best.source_file, 0).eef_pose(0).rotation
    retargeter = LLMRetargeter(
        LLMClient(config.llm),
        config.description or task_spec(config.task).description,
        home,
        config.prompt_dir,
    )
    if retargeter.camera not in best.source.images:
        raise PolicyError(
            f"--retarget llm shows G the source demo's {retargeter.camera!r} images, and the "
            f"source demo of {best.run_dir} has none: record the source with images"
        )
    return retargeter, retargeter.client


def _check_run_task(run_task: str, task: str, where: Path) -> None:
    if task_spec(run_task).object_names != task_spec(task).object_names:
        raise PolicyError(
            f"the annotations in {where} are for task {run_task!r}, whose objects "
            f"{list(task_spec(run_task).object_names)} differ from {task!r}'s "
            f"{list(task_spec(task).object_names)}"
        )


def run_episode(
    env: TaskEnv,
    agent: Agent,
    scene_seed: int,
    max_steps: int,
    disturb: DisturbConfig | None = None,
) -> tuple[bool, int, dict[str, Any]]:
    """Roll ``agent`` out in the scene of ``scene_seed``: (success, steps, the agent's log).

    With ``disturb``, the scene's disturbance happens at its step, and the log records it
    (nothing is recorded of an episode that ends before that step).
    """
    obs = env.reset(scene_seed)
    disturbance = None
    record: dict[str, Any] = {}
    if disturb is not None:
        movable = displaceable(env)
        disturbance = draw_disturbance(disturb, scene_seed, movable.displaceable_objects())
    try:
        agent.reset(obs)
    except PLAN_FAILURES as exc:  # the feed-forward agent cannot place this scene
        return False, 0, {"failure": f"planning: {exc}"}
    success, steps = False, max_steps
    for step in range(max_steps):
        if disturbance is not None and step == disturbance.step:
            moved, record = apply_disturbance(movable, disturbance)
            obs = moved or obs
        obs = env.step(agent.act(obs))
        if env.is_success():
            success, steps = True, step + 1
            break
    log = agent.episode_log()
    return success, steps, (log | {"disturbance": record}) if record else log


EpisodeHook = Callable[[EpisodeResult], None]


def evaluate(config: EvaluateConfig, on_episode: EpisodeHook | None = None) -> EvaluationReport:
    """Run ``config.episodes`` episodes for every seed of ``config.seeds``; report."""
    built = build_agent(config)
    if config.agent.needs_policy:
        import torch

        torch.set_num_threads(config.threads)  # an entry point may set process-wide state
    env = make_env(
        config.task,
        arm=config.robot_arm,
        render_every_step=built.render_every_step,
        render_on_reset=built.render_on_reset,
        **built.env_options(),
    )
    max_steps = config.max_steps or env.spec.step_budget
    results: list[EpisodeResult] = []
    rates: list[float] = []
    try:
        for seed in config.seeds:
            scene_seeds = evaluation_scene_seeds(seed, config.episodes, built.used_seeds)
            successes = 0
            for i, scene_seed in enumerate(scene_seeds):
                success, steps, log = run_episode(
                    env, built.agent, scene_seed, max_steps, config.disturb
                )
                result = EpisodeResult(seed, i, scene_seed, success, steps, log)
                results.append(result)
                successes += int(success)
                if on_episode is not None:
                    on_episode(result)
            rates.append(successes / config.episodes)
    finally:
        env.close()
        if built.client is not None:
            built.client.close()
    usage = dict(built.client.usage.to_dict()) if built.client is not None else {}
    return EvaluationReport(
        config.task,
        config.agent,
        config.episodes,
        config.seeds,
        tuple(rates),
        tuple(results),
        built.sees,
        usage,
    )
