"""Thompson sampling on the real arms, and the state's updates after each rollout."""

from __future__ import annotations

import numpy as np

from demoforge.generate.bandit.state import BanditState, is_int, require_arms, require_int

# -- Thompson sampling on the real arms ----------------------------------------------------


def select_arm(state: BanditState, rng: np.random.Generator) -> int:
    """Thompson sampling: the arm whose posterior sample is largest."""
    require_arms(state)
    alpha, beta = state.posterior_params()
    return int(np.argmax(rng.beta(alpha, beta)))


def select_arms(state: BanditState, n: int, rng: np.random.Generator) -> tuple[int, ...]:
    """Arms for ``n`` parallel workers: ``n`` independent Thompson draws from ``state``.

    Pending pulls do not count until their results come back through :func:`update`, so
    every draw uses the same current posteriors.
    """
    require_arms(state)
    n = require_int("select_arms", "n", n, 1)
    alpha, beta = state.posterior_params()
    samples = rng.beta(alpha, beta, size=(n, state.n_arms))  # (n, n_arms)
    return tuple(int(i) for i in samples.argmax(axis=1))


def update(state: BanditState, arm: int, success: bool) -> BanditState:
    """Return the state after one rollout of ``arm``; ``state`` itself is unchanged."""
    if not is_int(arm) or not 0 <= arm < state.n_arms:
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
