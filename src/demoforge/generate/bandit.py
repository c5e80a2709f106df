"""Thompson sampling over annotations, with the paper's add-an-annotation rule (§III-D).

Arm ``i`` is annotation ``i``; its success rate has the posterior ``Beta(s_i + 1, f_i + 1)``
(uniform prior). Each step either pulls an arm by Thompson sampling or makes a new
annotation and tries it once; a new annotation is kept as an arm only if that first rollout
succeeds, and then starts at 1 success, 0 failures. :func:`decide` makes a new annotation
iff ``E_add > E_T(P)`` with

    E_add = P_add (1 + E_{T-1}(P ∪ {p_new})) + (1 - P_add) E_{T-1}(P)

where ``E_T(P)`` is the expected number of successes in ``T`` Thompson-sampling pulls,
estimated by ``k`` virtual runs whose true rates are drawn from the arms' posteriors. The
same ``k`` draws (and, with the default sampler, the same noise) serve all three estimates.

Everything here is pure: states are frozen and every update returns a new one; every random
choice takes a ``numpy.random.Generator``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special

_STATE_KEYS = ("successes", "failures", "annotation_attempts", "annotation_successes")
_NOISE_LEVELS = 1 << 16  # the normal noise is a 16-bit quantile table
_CLIP = 1e-12  # keeps prior-fit samples inside (0, 1) before taking logs


def _is_int(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _require_int(owner: str, name: str, value: Any, minimum: int) -> int:
    if not _is_int(value) or int(value) < minimum:
        raise ValueError(f"{owner}.{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


class VirtualSampler(StrEnum):
    """How the virtual Thompson-sampling runs inside :func:`decide` draw posterior samples.

    ``LOGIT_NORMAL`` (default) draws the log-odds of ``Beta(a, b)`` from the normal with the
    exact log-odds mean ``ψ(a) - ψ(b)`` and variance ``ψ'(a) + ψ'(b)`` (argmax is unchanged
    by the monotone log-odds map), with 16-bit normal quantiles from a counter-based hash
    that the paired runs share (common random numbers); compiled with numba
    (:mod:`demoforge.generate.virtual_runs`), about 50x faster than ``BETA`` at 20 arms.
    ``BETA`` draws exact ``Beta`` samples (the paper's procedure) in numpy, independently
    per run.
    """

    LOGIT_NORMAL = "logit_normal"
    BETA = "beta"


@dataclass(frozen=True)
class BanditConfig:
    """Settings of :func:`decide`, validated at construction.

    Attributes:
        n_virtual_runs: ``k``, the virtual Thompson-sampling runs behind each ``E_T``
            estimate (paper: 1000).
        n_prior_samples: ``m``, posterior samples drawn from every arm to fit the new-arm
            prior ``Beta(α̂, β̂)``.
        max_simulated_steps: cap on the steps a virtual run simulates, which bounds the
            cost of a decision. When the planning horizon ``T`` is longer, the remaining
            ``T - cap`` steps are extrapolated at each run's mean reward over its last
            ``max(1, cap // 10)`` steps (slightly conservative: the reward still rises).
        sampler: how the virtual runs sample posteriors; see :class:`VirtualSampler`.
    """

    n_virtual_runs: int = 1000
    n_prior_samples: int = 200
    max_simulated_steps: int = 1000
    sampler: VirtualSampler = VirtualSampler.LOGIT_NORMAL

    def __post_init__(self) -> None:
        _require_int("BanditConfig", "n_virtual_runs", self.n_virtual_runs, 1)
        _require_int("BanditConfig", "n_prior_samples", self.n_prior_samples, 2)
        _require_int("BanditConfig", "max_simulated_steps", self.max_simulated_steps, 1)
        try:
            sampler = VirtualSampler(self.sampler)
        except ValueError:
            choices = ", ".join(repr(s.value) for s in VirtualSampler)
            raise ValueError(
                f"BanditConfig.sampler must be one of {choices}, got {self.sampler!r}"
            ) from None
        object.__setattr__(self, "sampler", sampler)


def _counts(name: str, values: Any) -> tuple[int, ...]:
    items = tuple(values)
    if not all(_is_int(v) and v >= 0 for v in items):
        raise ValueError(f"BanditState.{name} must hold non-negative integers, got {items!r}")
    return tuple(int(v) for v in items)


@dataclass(frozen=True)
class BanditState:
    """Per-arm counts and the history of annotation attempts; frozen, JSON-serialisable.

    Attributes:
        successes: ``s_i``, successful pulls of arm ``i`` (a kept annotation's first try
            counts as one).
        failures: ``f_i``, failed pulls of arm ``i``.
        annotation_attempts: new annotations made so far.
        annotation_successes: those whose first rollout succeeded (and became arms).
    """

    successes: tuple[int, ...] = ()
    failures: tuple[int, ...] = ()
    annotation_attempts: int = 0
    annotation_successes: int = 0

    def __post_init__(self) -> None:
        s, f = _counts("successes", self.successes), _counts("failures", self.failures)
        if len(s) != len(f):
            raise ValueError(
                "BanditState needs one failure count per arm: "
                f"{len(s)} successes, {len(f)} failures"
            )
        n = _require_int("BanditState", "annotation_attempts", self.annotation_attempts, 0)
        a = _require_int("BanditState", "annotation_successes", self.annotation_successes, 0)
        if a > n:
            raise ValueError(
                f"BanditState.annotation_successes ({a}) exceeds annotation_attempts ({n})"
            )
        for name, value in zip(_STATE_KEYS, (s, f, n, a), strict=True):
            object.__setattr__(self, name, value)

    @property
    def n_arms(self) -> int:
        """Number of arms (kept annotations)."""
        return len(self.successes)

    @property
    def p_add(self) -> float:
        """``P_add``: posterior mean ``(a + 1) / (n + 2)`` of a new annotation's first try.

        ``a`` of ``n`` earlier attempts succeeded; the uniform prior makes it 1/2 before any.
        """
        return (self.annotation_successes + 1) / (self.annotation_attempts + 2)

    def posterior_params(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(α, β) = (s + 1, f + 1)`` of every arm's Beta posterior, each ``(n_arms,)``."""
        return np.asarray(self.successes, float) + 1.0, np.asarray(self.failures, float) + 1.0

    def posterior_means(self) -> NDArray[np.float64]:
        """``(s + 1) / (s + f + 2)`` of every arm, ``(n_arms,)``."""
        alpha, beta = self.posterior_params()
        return alpha / (alpha + beta)

    def to_dict(self) -> dict[str, Any]:
        """Return a plain dict of lists and ints (JSON-ready); :meth:`from_dict` inverts it."""
        return {
            "successes": list(self.successes),
            "failures": list(self.failures),
            "annotation_attempts": self.annotation_attempts,
            "annotation_successes": self.annotation_successes,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BanditState:
        """Rebuild a state written by :meth:`to_dict` (e.g. after ``json.loads``)."""
        missing = [k for k in _STATE_KEYS if k not in data]
        unknown = sorted(set(data) - set(_STATE_KEYS))
        if missing or unknown:
            raise ValueError(
                f"bandit state dict needs exactly the keys {list(_STATE_KEYS)}; "
                f"missing {missing}, unknown {unknown}"
            )
        return cls(**{k: data[k] for k in _STATE_KEYS})


class DecisionKind(StrEnum):
    """What :func:`decide` tells the caller to do next."""

    PULL = "pull"
    NEW_ANNOTATION = "new_annotation"


@dataclass(frozen=True)
class BetaPrior:
    """``Beta(alpha, beta)``, the fitted distribution of a new annotation's success rate."""

    alpha: float
    beta: float

    @property
    def mean(self) -> float:
        """``alpha / (alpha + beta)``."""
        return self.alpha / (self.alpha + self.beta)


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
    """

    e_t: float
    e_t_minus_1: float
    e_t_minus_1_with_new: float
    horizon: int
    simulated_steps: int
    prior: BetaPrior

    def e_add(self, p_add: float) -> float:
        """``E_add = P_add (1 + E_{T-1}(P ∪ {p_new})) + (1 - P_add) E_{T-1}(P)``."""
        return p_add * (1.0 + self.e_t_minus_1_with_new) + (1.0 - p_add) * self.e_t_minus_1


@dataclass(frozen=True)
class Decision:
    """The next action and the estimates it rests on (for logging).

    ``arm`` is the arm to pull for ``PULL`` and ``None`` for ``NEW_ANNOTATION``. With no
    arms there is nothing to estimate: the estimates are NaN and ``horizon`` is 0.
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


# -- Thompson sampling on the real arms ----------------------------------------------------


def _require_arms(state: BanditState) -> None:
    if state.n_arms == 0:
        raise ValueError("the bandit has no arms yet; make a new annotation first")


def select_arm(state: BanditState, rng: np.random.Generator) -> int:
    """Thompson sampling: the arm whose posterior sample is largest."""
    _require_arms(state)
    alpha, beta = state.posterior_params()
    return int(np.argmax(rng.beta(alpha, beta)))


def select_arms(state: BanditState, n: int, rng: np.random.Generator) -> tuple[int, ...]:
    """Arms for ``n`` parallel workers: ``n`` independent Thompson draws from ``state``.

    Pending pulls do not count until their results come back through :func:`update`, so
    every draw uses the same current posteriors.
    """
    _require_arms(state)
    n = _require_int("select_arms", "n", n, 1)
    alpha, beta = state.posterior_params()
    samples = rng.beta(alpha, beta, size=(n, state.n_arms))  # (n, n_arms)
    return tuple(int(i) for i in samples.argmax(axis=1))


def update(state: BanditState, arm: int, success: bool) -> BanditState:
    """Return the state after one rollout of ``arm``; ``state`` itself is unchanged."""
    if not _is_int(arm) or not 0 <= arm < state.n_arms:
        raise ValueError(f"arm must be an index in [0, {state.n_arms}), got {arm!r}")
    s, f = list(state.successes), list(state.failures)
    if success:
        s[arm] += 1
    else:
        f[arm] += 1
    return BanditState(tuple(s), tuple(f), state.annotation_attempts, state.annotation_successes)


def record_new_annotation(state: BanditState, success: bool) -> BanditState:
    """Return the state after a new annotation's first try: a new arm at 1/0 iff it succeeded."""
    successes, failures = state.successes, state.failures
    if success:
        successes, failures = (*successes, 1), (*failures, 0)
    return BanditState(
        successes,
        failures,
        state.annotation_attempts + 1,
        state.annotation_successes + int(bool(success)),
    )


# -- the new-arm prior ---------------------------------------------------------------------


def _moments_fit(mean: float, var: float) -> BetaPrior:
    concentration = mean * (1.0 - mean) / max(var, 1e-300) - 1.0
    concentration = max(concentration, 1e-3)
    return BetaPrior(mean * concentration, (1.0 - mean) * concentration)


def fit_beta_mle(samples: ArrayLike) -> BetaPrior:
    """Maximum-likelihood ``Beta(α, β)`` on ``[0, 1]`` for ``samples``.

    The paper's new-arm prior is an ML fit; ``scipy.stats.beta.fit(x, floc=0, fscale=1)``
    solves the two likelihood equations ``ψ(α) - ψ(α+β) = mean(log x)``,
    ``ψ(β) - ψ(α+β) = mean(log(1-x))`` from the method-of-moments start (~0.1 ms for
    4000 samples). If that solver fails (near-degenerate samples) or gives a non-finite
    answer, the closed-form method-of-moments estimate is returned instead: consistent,
    and the solver's own starting point.
    """
    from scipy import stats  # lazy: scipy.stats takes ~0.7 s to import

    x = np.clip(np.asarray(samples, dtype=np.float64).ravel(), _CLIP, 1.0 - _CLIP)
    if x.size < 2:
        raise ValueError(f"fit_beta_mle needs at least 2 samples, got {x.size}")
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            alpha, beta, _, _ = stats.beta.fit(x, floc=0.0, fscale=1.0)
    except stats.FitError:
        return _moments_fit(float(x.mean()), float(x.var()))
    if not (np.isfinite(alpha) and np.isfinite(beta) and alpha > 0.0 and beta > 0.0):
        return _moments_fit(float(x.mean()), float(x.var()))
    return BetaPrior(float(alpha), float(beta))


def fit_new_arm_prior(state: BanditState, rng: np.random.Generator, n_samples: int) -> BetaPrior:
    """Fit the paper's new-arm prior: a Beta on ``n_samples`` draws of every posterior."""
    _require_arms(state)
    alpha, beta = state.posterior_params()
    return fit_beta_mle(rng.beta(alpha, beta, size=(n_samples, state.n_arms)))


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
) -> _RunTotals:
    """Run 0 (arms P) and run 1 (P plus a new arm at 1/0) in lockstep, ``k`` lanes each.

    ``truth`` is ``(k, n_arms)`` and ``truth_new`` ``(k,)``: true success rates of each
    lane. Lanes share the outcome uniforms, so both runs see common random numbers.
    Rewards are Rao-Blackwellised: a pull adds its true rate, not its 0/1 outcome.
    """
    window = max(1, steps // 10)
    if sampler is VirtualSampler.BETA:
        return _simulate_beta(state, truth, truth_new, steps, window, rng)
    from demoforge.generate.virtual_runs import logit_normal_runs  # lazy: numba compiles

    s, f = np.asarray(state.successes, np.int64), np.asarray(state.failures, np.int64)
    counts = np.arange(int(max(s.max(), f.max(), 1)) + steps + 1, dtype=np.float64) + 1.0
    total, before_last, tail = logit_normal_runs(
        s,
        f,
        np.column_stack([truth, truth_new]).astype(np.float32),
        special.digamma(counts).astype(np.float32),  # [c] -> ψ(c + 1)
        special.polygamma(1, counts).astype(np.float32),  # [c] -> ψ'(c + 1)
        _normal_table(),
        np.uint64(rng.integers(0, np.iinfo(np.int64).max)),
        steps,
        window,
    )
    return _RunTotals(total, before_last, tail / window)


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
    _require_arms(state)
    n = _require_int("planning_horizon", "n_remaining_successes", n_remaining_successes, 1)
    return max(1, math.ceil(n / float(state.posterior_means().max())))


def estimate_values(
    state: BanditState, horizon: int, rng: np.random.Generator, config: BanditConfig | None = None
) -> ValueEstimates:
    """``E_T(P)``, ``E_{T-1}(P)`` and ``E_{T-1}(P ∪ {p_new})`` from ``k`` virtual runs.

    One set of ``k`` true-rate draws from the posteriors serves all three; run 0 gives
    ``E_T`` and ``E_{T-1}`` (its first ``T - 1`` steps), run 1 adds the new arm.
    """
    config = config or BanditConfig()
    _require_arms(state)
    horizon = _require_int("estimate_values", "horizon", horizon, 1)
    prior = fit_new_arm_prior(state, rng, config.n_prior_samples)
    alpha, beta = state.posterior_params()
    k = config.n_virtual_runs
    truth = rng.beta(alpha, beta, size=(k, state.n_arms))  # (k, n_arms)
    truth_new = rng.beta(prior.alpha, prior.beta, size=k)  # (k,)
    steps = min(horizon, config.max_simulated_steps)
    runs = _simulate(state, truth, truth_new, steps, rng, config.sampler)
    if horizon == steps:
        e_t, e_t1, e_new = runs.last[0], runs.before_last[0], runs.before_last[1]
    else:  # extrapolate the unsimulated steps at each run's tail rate
        extra = horizon - steps
        e_t = runs.last[0] + extra * runs.tail_rate[0]
        e_t1 = runs.last[0] + (extra - 1) * runs.tail_rate[0]
        e_new = runs.last[1] + (extra - 1) * runs.tail_rate[1]
    return ValueEstimates(
        float(e_t.mean()), float(e_t1.mean()), float(e_new.mean()), horizon, steps, prior
    )


def warm_up(config: BanditConfig | None = None) -> None:
    """Load now what a run's first real decision would load (scipy.stats, compiled code)."""
    sampler = (config or BanditConfig()).sampler
    tiny = BanditConfig(n_virtual_runs=2, n_prior_samples=2, max_simulated_steps=2, sampler=sampler)
    decide(BanditState((1,), (1,)), 1, np.random.default_rng(0), tiny)


def decide(
    state: BanditState,
    n_remaining_successes: int,
    rng: np.random.Generator,
    config: BanditConfig | None = None,
) -> Decision:
    """Pull an arm or make a new annotation: new iff ``E_add > E_T(P)`` (paper §III-D).

    With no arms the answer is always a new annotation. ``n_remaining_successes`` is
    ``n_goal - n_done`` and sets the horizon ``T`` (:func:`planning_horizon`). A pull's arm
    comes from :func:`select_arm` with the same ``rng``.
    """
    _require_int("decide", "n_remaining_successes", n_remaining_successes, 1)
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
        )
    horizon = planning_horizon(state, n_remaining_successes)
    est = estimate_values(state, horizon, rng, config)
    e_add = est.e_add(p_add)
    new = e_add > est.e_t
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
    )
