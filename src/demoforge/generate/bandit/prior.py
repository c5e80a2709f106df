"""The new-arm prior: the distribution of a new annotation's success rate, fitted by MLE."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from demoforge.generate.bandit.state import BanditState, require_arms

_CLIP = 1e-12  # keeps prior-fit samples inside (0, 1) before taking logs


@dataclass(frozen=True)
class BetaPrior:
    """``Beta(alpha, beta)``, the fitted distribution of a new annotation's success rate."""

    alpha: float
    beta: float

    @property
    def mean(self) -> float:
        """``alpha / (alpha + beta)``."""
        return self.alpha / (self.alpha + self.beta)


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
    require_arms(state)
    alpha, beta = state.posterior_params()
    return fit_beta_mle(rng.beta(alpha, beta, size=(n_samples, state.n_arms)))
