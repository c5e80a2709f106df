"""Thompson sampling over annotations, with the paper's add-an-annotation rule (§III-D).

Arm ``i`` is annotation ``i``; its success rate has the posterior ``Beta(s_i + 1, f_i + 1)``
(uniform prior). Each step either pulls an arm by Thompson sampling or makes a new
annotation and tries it once; a new annotation is kept as an arm only if that first rollout
succeeds, and then starts at 1 success, 0 failures. :func:`decide` makes a new annotation
iff ``E_add > E_T(P)`` with

    E_add = P_add (1 + E_{T-1}(P ∪ {p_new})) + (1 - P_add) E_{T-1}(P)

where ``E_T(P)`` is the expected number of successes in ``T`` Thompson-sampling pulls,
estimated by ``k`` virtual runs whose true rates are drawn from the arms' posteriors (each
simulates at most ``max_simulated_steps`` pulls and extrapolates the rest at its recent
mean reward). The same ``k`` draws (and, with the default sampler, the same noise) serve
all three estimates.

One module per concern: :mod:`.state` (counts and settings), :mod:`.thompson` (pulls and
updates), :mod:`.prior` (the new-arm prior), :mod:`.values` (the virtual runs behind
``E_T``; compiled in :mod:`.virtual_runs`) and :mod:`.decision` (:func:`decide`). Everything
is pure: states are frozen and every update returns a new one; every random choice takes a
``numpy.random.Generator``. :mod:`.cost` prices rollouts and annotations for the
cost-aware variant of the rule (``--bandit cost-aware``), which charges a new annotation
what it costs.
"""

from demoforge.generate.bandit.cost import BanditRule, CostModel
from demoforge.generate.bandit.decision import Decision, DecisionKind, decide, warm_up
from demoforge.generate.bandit.prior import BetaPrior, fit_beta_mle, fit_new_arm_prior
from demoforge.generate.bandit.state import BanditConfig, BanditState, VirtualSampler
from demoforge.generate.bandit.thompson import (
    record_new_annotation,
    select_arm,
    select_arms,
    update,
)
from demoforge.generate.bandit.values import ValueEstimates, estimate_values, planning_horizon

__all__ = [
    "BanditConfig",
    "BanditRule",
    "CostModel",
    "BanditState",
    "BetaPrior",
    "Decision",
    "DecisionKind",
    "ValueEstimates",
    "VirtualSampler",
    "decide",
    "estimate_values",
    "fit_beta_mle",
    "fit_new_arm_prior",
    "planning_horizon",
    "record_new_annotation",
    "select_arm",
    "select_arms",
    "update",
    "warm_up",
]
