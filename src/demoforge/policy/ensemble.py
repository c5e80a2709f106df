"""The ensemble agent (paper §III-E): the feed-forward plan, corrected by the IL policy.

The agent starts on the feed-forward (FF) plan. Every step it also asks the IL agent for
its action, and compares the two as normalised delta actions (goal minus the current EE
pose, and the gripper; see :mod:`demoforge.policy.features`) with the magnitude-aware
cosine similarity, taking the best agreement over the plan's next ``lookahead`` goals
(:func:`~demoforge.policy.similarity.lookahead_similarity`): the policy, trained without
idle steps, leads the plan in time, and a step-by-step comparison reads that lead as
disagreement. A plan that has run out while the task is unsolved disagrees by definition
(similarity -1). When the agreement stays below ``handover_tau`` for ``window`` steps in a
row, the plan has gone wrong: the IL agent takes over. While on IL, each step looks for the
first plan point from where control left the plan, up to ``rejoin_horizon`` steps past where
the plan's own clock would be now, whose attach and recorded actions both agree with the
policy's beyond ``rejoin_tau`` (:func:`~demoforge.policy.similarity.choose_reattach`); the
plan resumes there. At least ``cooldown`` steps separate two switches. A scene the plan
cannot be made for is run on IL alone.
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
from demoforge.policy.similarity import choose_reattach, lookahead_similarity, similarities

PLAN_ENDED = -1.0
"""The agreement of a plan that has run out with the task unsolved: none at all."""


@dataclass(frozen=True)
class EnsembleConfig:
    """Settings of the ensemble, validated at construction.

    The paper gives neither threshold nor window; the defaults fell least short of the better
    of the plan alone and the policy alone, of 21 points on stack, stack-walking and disturbed
    stack with 25- and 200-demo policies, on scenes apart from every evaluation's
    (benchmarks/results/ensemble-tuning.md; the same point without a lookahead did as well,
    -14.4 against -15.0 points a cell, within the noise of 30 episodes). At -0.3 a plan that
    stands still against a moving policy (similarity about 0.5) is agreement: in effect the
    agent hands over once the plan has run out, or when the two point well apart. Handing
    over readily cost more than it gained: a policy that takes over from a state the plan left
    (low beside a moved block, a block held off centre) fails there far more often than from
    its own states.

    Attributes:
        handover_tau: the plan hands over to IL when its agreement with the policy stays
            below this, in (-1, 1).
        window: steps of agreement below ``handover_tau`` in a row that make the agent switch.
        lookahead: plan goals past the current one that the policy's action is compared with
            (the best agreement counts); 0 compares with the current goal alone.
        rejoin_tau: a re-attach point needs both its attach and its recorded action to agree
            with the policy beyond this, in (-1, 1).
        rejoin_horizon: how far past the plan's clock (the index where control left the plan
            plus the steps since) a re-attach point may lie [steps].
        cooldown: steps that must pass after a switch before the next one (paper: 5).
    """

    handover_tau: float = -0.3
    window: int = 10
    lookahead: int = 10
    rejoin_tau: float = 0.5
    rejoin_horizon: int = 20
    cooldown: int = 5

    def __post_init__(self) -> None:
        for name in ("handover_tau", "rejoin_tau"):
            value = getattr(self, name)
            # above -1: a plan run out (similarity -1) must count as disagreement
            if not (isinstance(value, int | float) and math.isfinite(value) and -1 < value < 1):
                raise ValueError(f"EnsembleConfig.{name} must be in (-1, 1), got {value!r}")
        for name, least in (("window", 1), ("cooldown", 1), ("lookahead", 0),
                            ("rejoin_horizon", 0)):  # fmt: skip
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, int) and value >= least):
                kind = "a positive integer" if least else "a non-negative integer"
                raise ValueError(f"EnsembleConfig.{name} must be {kind}, got {value!r}")


class Mode(StrEnum):
    """Who is in control."""

    FF = "ff"
    IL = "il"


class Reason(StrEnum):
    """Why control changed: the two disagreed, the plan ran out unsolved, or a rejoin."""

    DISAGREEMENT = "disagreement"
    PLAN_ENDED = "plan ended"
    REJOIN = "rejoin"


@dataclass(frozen=True)
class Switch:
    """One change of control at ``step``: to ``to``, at plan index ``plan_index``, and why.

    ``similarity`` is the one that decided it (the last disagreeing step's agreement, or the
    chosen re-attach point's ``sim(a_att, a_IL)``).
    """

    step: int
    to: Mode
    plan_index: int
    similarity: float
    reason: Reason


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
        self.left_at = 0  # the step control last went to IL
        self.step_count = 0
        self.last_switch = -self.config.cooldown
        self.disagreement = 0
        self.switches: list[Switch] = []
        self.il_steps = 0
        self.plan_error: str | None = None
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
        self._recorded = self._recorded_actions(self.plan)

    def _recorded_actions(self, plan: FeedForwardPlan) -> NDArray[np.float64]:
        """``a_rec`` of every plan point over the lookahead: ``(T, lookahead + 1, 7)``."""
        ahead = np.arange(self.config.lookahead + 1)
        later = np.minimum(np.arange(len(plan))[:, None] + ahead, len(plan) - 1)
        eef = np.repeat(plan.eef, len(ahead), axis=0)
        deltas = delta_actions(plan.goals[later.reshape(-1)], eef)
        return self.scale.apply(deltas).reshape(len(plan), len(ahead), -1)

    def act(self, obs: Observation) -> NDArray[np.float64]:
        """One step: compare, maybe switch, return the controlling agent's goal."""
        a_il = self.il.act(obs)  # every step, so the IL agent's temporal ensemble stays fed
        if self.plan is None:
            self.step_count += 1
            self.il_steps += 1
            return a_il
        # the policy's view from this observation alone: its blend of earlier predictions
        # assumed they were executed, and while the plan runs they were not
        fresh = self.il.fresh_goal()
        il_delta = self.scale.apply(delta_action(a_il if fresh is None else fresh, obs.eef_pose))
        if self.mode is Mode.FF:
            action = self._follow_plan(obs, il_delta, a_il)
        else:
            action = self._recover(obs, il_delta, a_il)
        self.step_count += 1
        return action

    def plan_agreement(self, obs: Observation, il_delta: NDArray[np.float64]) -> float:
        """The plan's agreement with the policy at its current index (see the module doc)."""
        assert self.plan is not None
        if self.index >= len(self.plan):
            return PLAN_ENDED
        goals = self.plan.goals[self.index : self.index + self.config.lookahead + 1]
        plan_deltas = self.scale.apply(delta_actions(goals, obs.eef_pose.as_pos_quat()))
        return float(lookahead_similarity(plan_deltas, il_delta))

    def _can_switch(self) -> bool:
        return self.step_count - self.last_switch >= self.config.cooldown

    def _switch(self, to: Mode, sim: float, reason: Reason) -> None:
        self.switches.append(Switch(self.step_count, to, self.index, sim, reason))
        self.mode, self.last_switch, self.disagreement = to, self.step_count, 0

    def _follow_plan(
        self, obs: Observation, il_delta: NDArray[np.float64], a_il: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        assert self.plan is not None
        sim = self.plan_agreement(obs, il_delta)
        self.disagreement = self.disagreement + 1 if sim < self.config.handover_tau else 0
        if self.disagreement >= self.config.window and self._can_switch():
            ended = self.index >= len(self.plan)
            reason = Reason.PLAN_ENDED if ended else Reason.DISAGREEMENT
            self.left_at = self.step_count
            self._switch(Mode.IL, sim, reason)
            self.il.take_control()  # its stale blend goes; from now on it blends its own
            self.il_steps += 1
            fresh = self.il.fresh_goal()
            return a_il if fresh is None else fresh
        goal = self.plan.goals[min(self.index, len(self.plan) - 1)]
        self.index = min(self.index + 1, len(self.plan))  # its last goal held once run out
        return goal.copy()

    def _recover(
        self, obs: Observation, il_delta: NDArray[np.float64], a_il: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        assert self.plan is not None and self._recorded is not None
        start = self.index
        clock = start + self.step_count - self.left_at
        stop = min(len(self.plan), clock + self.config.rejoin_horizon + 1)
        choice = None
        if self._can_switch() and stop > start:
            goals = self.plan.goals[start:stop]
            attach = self.scale.apply(delta_actions(goals, obs.eef_pose.as_pos_quat()))
            choice = choose_reattach(
                similarities(attach, il_delta),
                lookahead_similarity(self._recorded[start:stop], il_delta),
                self.config.rejoin_tau,
            )
        if choice is None:
            self.il_steps += 1
            return a_il
        self.index = start + choice.index
        self._switch(Mode.FF, choice.attach_similarity, Reason.REJOIN)
        goal = self.plan.goals[self.index]
        self.index += 1
        return goal.copy()

    def episode_log(self) -> dict[str, Any]:
        """Every switch of the episode, the steps under each agent, why there was no plan."""
        return {
            "switches": [
                {**asdict(s), "to": s.to.value, "reason": s.reason.value} for s in self.switches
            ],
            "il_steps": self.il_steps,
            "ff_steps": self.step_count - self.il_steps,
            "plan_error": self.plan_error,
            **self.il.episode_log(),
        }
