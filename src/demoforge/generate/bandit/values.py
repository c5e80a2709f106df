"""Expected successes of T Thompson-sampling pulls, by k virtual runs (paper §III-D)."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy import special

from demoforge.generate.bandit.prior import BetaPrior, fit_new_arm_prior
from demoforge.generate.bandit.state import (
    BanditConfig,
    BanditState,
    VirtualSampler,
    require_arms,
    require_int,
)

_NOISE_LEVELS = 1 << 16  # the normal noise is a 16-bit quantile table
RUN_CHUNK = 128  # virtual runs simulated between two looks at whether a decision is settled
# the first look: a run's gain is heavy-tailed where the arms are few and young, and the
# first 128 runs can show a standard error far below that of all (same-seed.md, attempt 7)
FIRST_LOOK = 256


@dataclass(frozen=True)
class ValueEstimates:
    """Monte-Carlo estimates behind one decision (expected successes, paper §III-D).

    Attributes:
        e_t: ``E_T(P)``.
        e_t_minus_1: ``E_{T-1}(P)``.
        e_t_minus_1_with_new: ``E_{T-1}(P ∪ {p_new})``, the new arm starting at 1/0.
        horizon: ``T``.
        simulated_steps: steps actually simulated, ``min(T, max_simulated_steps)``.
        prior: the fitted new-arm prior ``p_new ~ Beta(α̂, β̂)``.
        marginal_rate: the expected successes of one more pull of ``P`` at the end of the
            horizon (run 0's mean reward per step over its last simulated steps).
        lane_moments: over the ``k`` runs, the variances of ``E_{T-1}(P ∪ {p_new}) -
            E_{T-1}(P)`` and of ``E_{T-1}(P) - E_T(P)`` and their covariance, per run: what
            :meth:`gain_se` needs.
        n_runs: ``k``.
    """

    e_t: float
    e_t_minus_1: float
    e_t_minus_1_with_new: float
    horizon: int
    simulated_steps: int
    prior: BetaPrior
    marginal_rate: float
    lane_moments: tuple[float, float, float]
    n_runs: int

    def e_add(self, p_add: float) -> float:
        """``E_add = P_add (1 + E_{T-1}(P ∪ {p_new})) + (1 - P_add) E_{T-1}(P)``."""
        return p_add * (1.0 + self.e_t_minus_1_with_new) + (1.0 - p_add) * self.e_t_minus_1

    def gain_se(self, p_add: float) -> float:
        """The Monte-Carlo standard error of ``E_add - E_T(P)`` (the runs are paired)."""
        new_var, last_var, cov = self.lane_moments
        var = p_add**2 * new_var + last_var + 2.0 * p_add * cov
        return math.sqrt(max(var, 0.0) / self.n_runs)


# -- virtual Thompson-sampling runs ---------------------------------------------------------


@lru_cache(maxsize=1)
def _normal_table() -> NDArray[np.float32]:
    """Standard-normal quantiles at the midpoints ``(i + 1/2) / 2**16``."""
    table = special.ndtri((np.arange(_NOISE_LEVELS) + 0.5) / _NOISE_LEVELS).astype(np.float32)
    table.setflags(write=False)
    return table


@dataclass(frozen=True)
class _RunTotals:
    """Per-run expected successes of the paired runs, each ``(2, k)``: [0] base, [1] new arm."""

    last: NDArray[np.float64]  # after all simulated steps
    before_last: NDArray[np.float64]  # after one step fewer
    tail_rate: NDArray[np.float64]  # mean expected reward per step over the last steps


def _simulate(
    state: BanditState,
    truth: NDArray[np.float64],
    truth_new: NDArray[np.float64],
    steps: int,
    rng: np.random.Generator,
    sampler: VirtualSampler,
    chunk: int | None = None,
) -> Iterator[_RunTotals]:
    """Run 0 (arms P) and run 1 (P plus a new arm at 1/0) in lockstep, ``k`` lanes each.

    ``truth`` is ``(k, n_arms)`` and ``truth_new`` ``(k,)``: true success rates of each
    lane. Lanes share the outcome uniforms, so both runs see common random numbers.
    Rewards are Rao-Blackwellised: a pull adds its true rate, not its 0/1 outcome.

    Yields the totals of the lanes simulated so far: with the logit-normal sampler ``chunk``
    lanes more each time (all ``k`` at once for ``None``), the same numbers for each lane
    however they are split; the Beta sampler simulates every lane at once.
    """
    window = max(1, steps // 10)
    if sampler is VirtualSampler.BETA:
        yield _simulate_beta(state, truth, truth_new, steps, window, rng)
        return
    from demoforge.generate.bandit.virtual_runs import logit_normal_runs  # lazy: numba compiles

    s, f = np.asarray(state.successes, np.int64), np.asarray(state.failures, np.int64)
    counts = np.arange(int(max(s.max(), f.max(), 1)) + steps + 1, dtype=np.float64) + 1.0
    tables = (
        special.digamma(counts).astype(np.float32),  # [c] -> ψ(c + 1)
        special.polygamma(1, counts).astype(np.float32),  # [c] -> ψ'(c + 1)
        _normal_table(),
        np.uint64(rng.integers(0, np.iinfo(np.int64).max)),
    )
    lanes = np.column_stack([truth, truth_new]).astype(np.float32)
    k = lanes.shape[0]
    parts: list[tuple[NDArray[np.float64], ...]] = []
    for first in range(0, k, chunk or k):
        rows = lanes[first : first + (chunk or k)]
        parts.append(logit_normal_runs(s, f, rows, *tables, steps, window, first))
        total, before_last, tail = (np.concatenate(p, axis=1) for p in zip(*parts, strict=True))
        yield _RunTotals(total, before_last, tail / window)


def _simulate_beta(
    state: BanditState,
    truth: NDArray[np.float64],
    truth_new: NDArray[np.float64],
    steps: int,
    window: int,
    rng: np.random.Generator,
) -> _RunTotals:
    k, n = truth.shape
    s = np.zeros((2, n + 1, k), np.int64)
    f = np.zeros((2, n + 1, k), np.int64)
    s[:, :n] = np.asarray(state.successes, np.int64)[None, :, None]
    f[:, :n] = np.asarray(state.failures, np.int64)[None, :, None]
    s[:, n] = 1  # the virtual new arm starts at 1 success, 0 failures
    p = np.zeros((2, n + 1, k))
    p[:, :n] = truth.T[None]
    p[1, n] = truth_new
    lanes = np.arange(k)
    total = np.zeros((2, k))
    before_last = np.zeros((2, k))
    tail = np.zeros((2, k))
    for t in range(steps):
        theta = rng.beta(s + 1.0, f + 1.0)
        theta[0, n] = -1.0  # run 0 has no new arm
        arm = theta.argmax(axis=1)  # (2, k)
        reward = np.stack([p[r, arm[r], lanes] for r in range(2)])
        win = rng.random(k) < reward  # one uniform per lane for both runs
        for r in range(2):
            s[r, arm[r], lanes] += win[r]
            f[r, arm[r], lanes] += ~win[r]
        total += reward
        if t == steps - 2:
            before_last[:] = total
        if t >= steps - window:
            tail += reward
    return _RunTotals(total, before_last, tail / window)


def planning_horizon(state: BanditState, n_remaining_successes: int) -> int:
    """``T = ceil(n_remaining / max(P))``, ``max(P)`` the largest posterior mean; at least 1."""
    require_arms(state)
    n = require_int("planning_horizon", "n_remaining_successes", n_remaining_successes, 1)
    return max(1, math.ceil(n / float(state.posterior_means().max())))


def estimate_values(
    state: BanditState,
    horizon: int,
    rng: np.random.Generator,
    config: BanditConfig | None = None,
    settled: Callable[[ValueEstimates], bool] | None = None,
) -> ValueEstimates:
    """``E_T(P)``, ``E_{T-1}(P)`` and ``E_{T-1}(P ∪ {p_new})`` from ``k`` virtual runs.

    One set of ``k`` true-rate draws from the posteriors serves all three; run 0 gives
    ``E_T`` and ``E_{T-1}``, run 1 (which adds the new arm) ``E_{T-1}(P ∪ {p_new})``. A
    horizon of up to ``max_simulated_steps`` is simulated whole (``E_{T-1}``: the first
    ``T - 1`` steps); a longer one is simulated for ``max_simulated_steps`` steps, and each
    further step counts at the run's mean reward over its last
    ``max(1, max_simulated_steps // 10)`` simulated steps.

    ``settled(estimates)``, when given, is asked after every ``RUN_CHUNK`` runs from the
    ``FIRST_LOOK``-th on (the logit-normal sampler only) whether the estimates of the runs
    so far already decide; the first "yes" ends the simulation there, and the estimates are
    those of the runs made (``n_runs`` of them). Every random draw is made as for all
    ``k``, so ``rng`` ends in the same state either way.
    """
    config = config or BanditConfig()
    require_arms(state)
    horizon = require_int("estimate_values", "horizon", horizon, 1)
    prior = fit_new_arm_prior(state, rng, config.n_prior_samples)
    alpha, beta = state.posterior_params()
    k = config.n_virtual_runs
    truth = rng.beta(alpha, beta, size=(k, state.n_arms))  # (k, n_arms)
    truth_new = rng.beta(prior.alpha, prior.beta, size=k)  # (k,)
    steps = min(horizon, config.max_simulated_steps)
    chunk = None if settled is None else RUN_CHUNK
    for runs in _simulate(state, truth, truth_new, steps, rng, config.sampler, chunk):
        estimates = _estimates(runs, horizon, steps, prior)
        if settled is not None and estimates.n_runs >= FIRST_LOOK and settled(estimates):
            break
    return estimates


def _estimates(runs: _RunTotals, horizon: int, steps: int, prior: BetaPrior) -> ValueEstimates:
    """The estimates from the runs' totals (their means, and the moments of the gain)."""
    if horizon == steps:
        e_t, e_t1, e_new = runs.last[0], runs.before_last[0], runs.before_last[1]
    else:  # extrapolate the unsimulated steps at each run's tail rate
        extra = horizon - steps
        e_t = runs.last[0] + extra * runs.tail_rate[0]
        e_t1 = runs.last[0] + (extra - 1) * runs.tail_rate[0]
        e_new = runs.last[1] + (extra - 1) * runs.tail_rate[1]
    k = e_t.shape[0]
    moments = np.cov(e_new - e_t1, e_t1 - e_t) if k > 1 else np.zeros((2, 2))
    return ValueEstimates(
        float(e_t.mean()),
        float(e_t1.mean()),
        float(e_new.mean()),
        horizon,
        steps,
        prior,
        float(runs.tail_rate[0].mean()),
        (float(moments[0, 0]), float(moments[1, 1]), float(moments[0, 1])),
        k,
    )
