"""What a rollout and a new annotation cost, in one currency: rollout-equivalents.

The paper's add rule (``E_add > E_T(P)``) compares expected successes over the same ``T``
rollouts, as if a new annotation cost nothing beyond its first rollout. With an LLM it
costs money (its tokens) and time (its latency, while the rollout machine, or the operator,
waits). :class:`CostModel` prices both in seconds of rollout time, at ``hour_price_usd``
(what an hour of rollouts costs: a machine in simulation, an operator and a robot on
hardware), so an annotation costs ``annotation_cost`` rollouts on top of its first.

The cost-aware rule (:func:`~demoforge.generate.bandit.decision.decide` with that cost)
compares what the same spend buys: a new annotation iff ``E_add > E_T(P) + c r``, ``r`` the
successes one more pull of the arms at hand returns at the end of the horizon, i.e. iff
what the annotation adds beats what its cost would buy as ``c`` more pulls. The charge
``c r`` is lessened by twice the Monte-Carlo error of ``E_add - E_T(P)``: where the
estimate cannot tell the annotation's shortfall from its noise (a cheap annotation, on a
robot) the paper's decision stands. With ``c = 0`` it is the paper's rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

SECONDS_PER_HOUR = 3600.0
# Default prices of an hour of rollouts: in simulation about one cloud vCPU-hour; on a
# robot an operator's hour with the robot. Assumptions: set yours with --hour-price.
SIMULATION_HOUR_PRICE_USD = 0.05
ROBOT_HOUR_PRICE_USD = 50.0


class BanditRule(StrEnum):
    """Which add-an-annotation rule a run follows."""

    PAPER = "paper"  # E_add > E_T(P): successes over T rollouts, annotations free
    COST_AWARE = "cost-aware"  # an annotation must add more than its cost buys as pulls


@dataclass(frozen=True)
class CostModel:
    """Prices of a run's two kinds of work, from its own measurements.

    ``rollout_s``: one rollout's own time [s] (in simulation, the env and planning; on a
    robot, the operator's). ``rollout_llm_s`` and ``rollout_usd``: the LLM latency and token
    cost each rollout adds (G's calls, when the LLM retargets). ``annotation_s`` and
    ``annotation_usd``: the same for one new annotation (F's calls, the failed ones
    included), beyond its first rollout. ``hour_price_usd``: what one hour of rollout time
    costs, which turns dollars into seconds.
    """

    rollout_s: float
    annotation_s: float = 0.0
    annotation_usd: float = 0.0
    rollout_llm_s: float = 0.0
    rollout_usd: float = 0.0
    hour_price_usd: float = 1.0

    def __post_init__(self) -> None:
        for name in ("annotation_s", "annotation_usd", "rollout_llm_s", "rollout_usd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"CostModel.{name} must be finite and >= 0, got {value!r}")
        if not (math.isfinite(self.rollout_s) and self.rollout_s > 0):
            raise ValueError(f"CostModel.rollout_s must be > 0, got {self.rollout_s!r}")
        if not (math.isfinite(self.hour_price_usd) and self.hour_price_usd > 0):
            raise ValueError(f"CostModel.hour_price_usd must be > 0, got {self.hour_price_usd!r}")

    def seconds(self, usd: float) -> float:
        """``usd`` as seconds of rollout time."""
        return usd * SECONDS_PER_HOUR / self.hour_price_usd

    @property
    def rollout_cost_s(self) -> float:
        """One rollout, its own time and its LLM spend, in seconds of rollout time."""
        return self.rollout_s + self.rollout_llm_s + self.seconds(self.rollout_usd)

    @property
    def annotation_cost(self) -> float:
        """One new annotation beyond its first rollout, in rollouts (``c`` of the rule)."""
        return (self.annotation_s + self.seconds(self.annotation_usd)) / self.rollout_cost_s

    def usd(self, seconds: float) -> float:
        """``seconds`` of rollout time in dollars."""
        return seconds * self.hour_price_usd / SECONDS_PER_HOUR
