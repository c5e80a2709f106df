"""The decision: pull an arm, or make a new annotation iff ``E_add > E_T(P)``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from demoforge.generate.bandit.state import BanditConfig, BanditState, require_int
from demoforge.generate.bandit.thompson import select_arm
from demoforge.generate.bandit.values import ValueEstimates, estimate_values, planning_horizon


class DecisionKind(StrEnum):
    """What :func:`decide` tells the caller to do next."""

    PULL = "pull"
    NEW_ANNOTATION = "new_annotation"


@dataclass(frozen=True)
class Decision:
    """The next action and the estimates it rests on (for logging).

    ``arm`` is the arm to pull for ``PULL`` and ``None`` for ``NEW_ANNOTATION``. With no
    arms there is nothing to estimate: the estimates are NaN and ``horizon`` is 0.
    ``annotation_cost`` is the cost a new annotation was charged, in rollouts (0: the paper's
    rule), ``marginal_rate`` what one more pull returns at the end of the horizon and
    ``gain_se`` the Monte-Carlo standard error of ``e_add - e_t`` and ``virtual_runs`` the
    virtual runs it rests on (fewer than ``k`` when they settled the decision early).
    """

    kind: DecisionKind
    arm: int | None
    e_add: float
    e_t: float
    e_t_minus_1: float
    e_t_minus_1_with_new: float
    p_add: float
    horizon: int
    simulated_steps: int
    prior_alpha: float
    prior_beta: float
    annotation_cost: float = 0.0
    marginal_rate: float = math.nan
    gain_se: float = math.nan
    virtual_runs: int = 0


def decide(
    state: BanditState,
    n_remaining_successes: int,
    rng: np.random.Generator,
    config: BanditConfig | None = None,
    annotation_cost: float = 0.0,
) -> Decision:
    """Pull an arm or make a new annotation: new iff ``E_add > E_T(P)`` (paper §III-D).

    With no arms the answer is always a new annotation. ``n_remaining_successes`` is
    ``n_goal - n_done`` and sets the horizon ``T`` (:func:`planning_horizon`). A pull's arm
    comes from :func:`select_arm` with the same ``rng``.

    ``annotation_cost`` ``c`` > 0 (in rollouts, from
    :class:`~demoforge.generate.bandit.cost.CostModel`) makes the rule cost-aware: new iff
    ``E_add > E_T(P) + max(0, c r - z σ)``, ``r`` the successes one more pull returns at the
    end of the horizon, ``σ`` the standard error of ``E_add - E_T(P)`` and ``z`` the
    config's ``charge_z``: the annotation must add more than ``c`` more pulls would, by more than
    the estimate's own noise. At 0, or a charge within the noise, it is the paper's rule.

    The virtual runs stop early once those made tell which side of the bar ``E_add`` is
    on: by more than the config's ``stop_z`` standard errors (looked at every
    :data:`~demoforge.generate.bandit.values.RUN_CHUNK` runs, from the
    :data:`~demoforge.generate.bandit.values.FIRST_LOOK`-th on).
    """
    require_int("decide", "n_remaining_successes", n_remaining_successes, 1)
    if not (math.isfinite(annotation_cost) and annotation_cost >= 0):
        raise ValueError(f"decide.annotation_cost must be finite and >= 0, got {annotation_cost}")
    p_add = state.p_add
    if state.n_arms == 0:
        nan = math.nan
        return Decision(
            kind=DecisionKind.NEW_ANNOTATION,
            arm=None,
            e_add=nan,
            e_t=nan,
            e_t_minus_1=nan,
            e_t_minus_1_with_new=nan,
            p_add=p_add,
            horizon=0,
            simulated_steps=0,
            prior_alpha=nan,
            prior_beta=nan,
            annotation_cost=annotation_cost,
        )
    config = config or BanditConfig()
    horizon = planning_horizon(state, n_remaining_successes)

    def bar(est: ValueEstimates) -> float:  # what E_add must exceed
        charge = annotation_cost * est.marginal_rate - config.charge_z * est.gain_se(p_add)
        return est.e_t + max(0.0, charge)

    def settled(est: ValueEstimates) -> bool:  # the runs so far tell which side E_add is on
        return abs(est.e_add(p_add) - bar(est)) > config.stop_z * est.gain_se(p_add)

    est = estimate_values(state, horizon, rng, config, settled)
    e_add = est.e_add(p_add)
    gain_se = est.gain_se(p_add)
    new = e_add > bar(est)
    return Decision(
        kind=DecisionKind.NEW_ANNOTATION if new else DecisionKind.PULL,
        arm=None if new else select_arm(state, rng),
        e_add=e_add,
        e_t=est.e_t,
        e_t_minus_1=est.e_t_minus_1,
        e_t_minus_1_with_new=est.e_t_minus_1_with_new,
        p_add=p_add,
        horizon=est.horizon,
        simulated_steps=est.simulated_steps,
        prior_alpha=est.prior.alpha,
        prior_beta=est.prior.beta,
        annotation_cost=annotation_cost,
        marginal_rate=est.marginal_rate,
        gain_se=gain_se,
        virtual_runs=est.n_runs,
    )


def warm_up(config: BanditConfig | None = None) -> None:
    """Load now what a run's first real decision would load (scipy.stats, compiled code)."""
    sampler = (config or BanditConfig()).sampler
    tiny = BanditConfig(n_virtual_runs=2, n_prior_samples=2, max_simulated_steps=2, sampler=sampler)
    decide(BanditState((1,), (1,)), 1, np.random.default_rng(0), tiny)
