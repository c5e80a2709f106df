"""The ensemble agent (paper §III-E): the feed-forward plan, corrected by the IL policy.

The agent starts on the feed-forward (FF) plan. Every step it also asks the IL agent for
its action, and compares the two as normalised delta actions (goal minus the current EE
pose, and the gripper; see :mod:`demoforge.policy.features`) with the magnitude-aware
cosine similarity. When ``sim < tau`` for ``window`` steps in a row, the FF plan has gone
wrong: the IL agent takes over. While on IL, each step looks for a future point ``t*`` of
the plan to re-attach to (:func:`~demoforge.policy.similarity.choose_reattach`); when one
exists, the plan resumes there. At least ``cooldown`` steps separate two switches. A scene
the plan cannot be made for is run on IL alone.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Observation
from demoforge.policy.agent import Agent
from demoforge.policy.features import delta_action, delta_actions
from demoforge.policy.feedforward import PLAN_FAILURES, FeedForwardAgent, FeedForwardPlan
from demoforge.policy.normalize import DeltaScale
from demoforge.policy.similarity import choose_reattach, similarity


@dataclass(frozen=True)
class EnsembleConfig:
    """Settings of the ensemble, validated at construction.

    Attributes:
        tau: similarity threshold ``τ`` in [-1, 1). The paper gives no value; -0.3 (the
            actions point well apart) with ``window`` 10 was best of τ in -0.3, 0, 0.3 and
            windows 5, 10, 20, on stack and stack-walking with two 100-demo policies of the
            default recipe (benchmarks/results/ensemble-tuning.md, scenes apart from the IL
            study's).
        window: steps of ``sim < τ`` in a row that make the agent switch from FF to IL.
        cooldown: steps that must pass after a switch before the next one (paper: 5).
    """

    tau: float = -0.3
    window: int = 10
    cooldown: int = 5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.tau) and -1.0 <= self.tau < 1.0):
            raise ValueError(f"EnsembleConfig.tau must be in [-1, 1), got {self.tau!r}")
        for name in ("window", "cooldown"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, int) and value >= 1):
                raise ValueError(f"EnsembleConfig.{name} must be a positive integer, got {value!r}")


class Mode(StrEnum):
    """Who is in control."""

    FF = "ff"
    IL = "il"


@dataclass(frozen=True)
class Switch:
    """One change of control at ``step``: to ``to``, at plan index ``plan_index``.

    ``similarity`` is the one that decided it (the last disagreeing step's, or the chosen
    re-attach point's ``sim(a_att, a_IL)``).
    """

    step: int
    to: Mode
    plan_index: int
    similarity: float


class EnsembleAgent(Agent):
    """FF plan first, IL when they disagree for long, back to the plan when it fits again."""

    name = "ensemble"

    def __init__(
        self,
        il: Agent,
        ff: FeedForwardAgent,
        scale: DeltaScale,
        config: EnsembleConfig | None = None,
    ) -> None:
        self.il, self.ff, self.scale = il, ff, scale
        self.config = config or EnsembleConfig()
        self._start_episode()

    def _start_episode(self) -> None:
        self.mode = Mode.FF
        self.plan: FeedForwardPlan | None = None
        self.index = 0  # next plan step to execute
        self.step_count = 0
        self.last_switch = -self.config.cooldown
        self.disagreement = 0
        self.switches: list[Switch] = []
        self.similarities: list[float] = []
        self.plan_error: str | None = None
        self.il_steps = 0
        self._recorded: NDArray[np.float64] | None = None

    def reset(self, first: Observation) -> None:
        """Reset both agents and plan the scene (IL alone if no plan can be made)."""
        self._start_episode()
        self.il.reset(first)
        try:
            self.ff.reset(first)
        except PLAN_FAILURES as exc:
            self.plan_error = str(exc)
            self.mode = Mode.IL
            return
        self.plan = self.ff.plan
        assert self.plan is not None
        self._recorded = self.scale.apply(delta_actions(self.plan.goals, self.plan.eef))

    def act(self, obs: Observation) -> NDArray[np.float64]:
        """One step: compare, maybe switch, return the controlling agent's goal."""
        a_il = self.il.act(obs)  # every step, so the IL agent's temporal ensemble stays fed
        if self.plan is None:
            self.step_count += 1
            self.il_steps += 1
            return a_il
        il_delta = self.scale.apply(delta_action(a_il, obs.eef_pose))
        if self.mode is Mode.FF:
            action = self._follow_plan(obs, il_delta, a_il)
        else:
            action = self._recover(obs, il_delta, a_il)
        self.step_count += 1
        return action

    def _can_switch(self) -> bool:
        return self.step_count - self.last_switch >= self.config.cooldown

    def _switch(self, to: Mode, sim: float) -> None:
        self.switches.append(Switch(self.step_count, to, self.index, sim))
        self.mode, self.last_switch, self.disagreement = to, self.step_count, 0

    def _follow_plan(
        self, obs: Observation, il_delta: NDArray[np.float64], a_il: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        assert self.plan is not None
        goal = self.plan.goals[min(self.index, len(self.plan) - 1)]
        sim = similarity(self.scale.apply(delta_action(goal, obs.eef_pose)), il_delta)
        self.similarities.append(sim)
        self.disagreement = self.disagreement + 1 if sim < self.config.tau else 0
        if self.disagreement >= self.config.window and self._can_switch():
            self._switch(Mode.IL, sim)
            self.il_steps += 1
            return a_il
        self.index += 1
        return goal.copy()

    def _recover(
        self, obs: Observation, il_delta: NDArray[np.float64], a_il: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        assert self.plan is not None and self._recorded is not None
        self.similarities.append(float("nan"))
        start = min(self.index, len(self.plan) - 1)
        choice = None
        if self._can_switch():
            goals = self.plan.goals[start:]
            attach = self.scale.apply(delta_actions(goals, obs.eef_pose.as_pos_quat()))
            choice = choose_reattach(attach, self._recorded[start:], il_delta, self.config.tau)
        if choice is None:
            self.il_steps += 1
            return a_il
        self.index = start + choice.index
        self._switch(Mode.FF, choice.attach_similarity)
        goal = self.plan.goals[self.index]
        self.index += 1
        return goal.copy()

    def episode_log(self) -> dict[str, Any]:
        """Every switch of the episode, the steps on IL, and why there was no plan, if so."""
        return {
            "switches": [{**asdict(s), "to": s.to.value} for s in self.switches],
            "il_steps": self.il_steps,
            "plan_error": self.plan_error,
            **self.il.episode_log(),
        }
