"""The bandit's state and settings: per-arm counts, the add-annotation record, k."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

_STATE_KEYS = ("successes", "failures", "annotation_attempts", "annotation_successes")


def is_int(value: object) -> bool:
    """An integer, numpy's included, but not a bool."""
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def require_int(owner: str, name: str, value: Any, minimum: int) -> int:
    """``value`` as an int; a ``ValueError`` naming ``owner.name`` unless it is one >= minimum."""
    if not is_int(value) or int(value) < minimum:
        raise ValueError(f"{owner}.{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


class VirtualSampler(StrEnum):
    """How the virtual Thompson-sampling runs inside :func:`decide` draw posterior samples.

    ``LOGIT_NORMAL`` (default) draws the log-odds of ``Beta(a, b)`` from the normal with the
    exact log-odds mean ``ψ(a) - ψ(b)`` and variance ``ψ'(a) + ψ'(b)`` (argmax is unchanged
    by the monotone log-odds map), with 16-bit normal quantiles from a counter-based hash
    that the paired runs share (common random numbers); compiled with numba
    (:mod:`demoforge.generate.bandit.virtual_runs`), about 50x faster than ``BETA`` at 20 arms.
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
        charge_z: the cost-aware rule overrides the paper's "add" only where the virtual
            runs tell an annotation's shortfall from their own noise, by more than this many
            standard errors of ``E_add - E_T``. Below that a charge shifts decisions the
            estimate cannot resolve, and the runs that lose by it are those that stop
            searching just before a rare good annotation (bandit.md). 0: the bare charge.
        stop_z: the virtual runs stop before all ``k`` once ``E_add`` lies more than this
            many standard errors of ``E_add - E_T`` from what it must exceed: the runs not
            made would rarely move it across (benchmarks/results/bandit-stopping.md).
            ``inf``: always all ``k``.
    """

    n_virtual_runs: int = 1000
    n_prior_samples: int = 200
    max_simulated_steps: int = 1000
    sampler: VirtualSampler = VirtualSampler.LOGIT_NORMAL
    charge_z: float = 2.0
    stop_z: float = 3.0

    def __post_init__(self) -> None:
        require_int("BanditConfig", "n_virtual_runs", self.n_virtual_runs, 1)
        require_int("BanditConfig", "n_prior_samples", self.n_prior_samples, 2)
        require_int("BanditConfig", "max_simulated_steps", self.max_simulated_steps, 1)
        z = self.charge_z
        if isinstance(z, bool) or not isinstance(z, int | float) or not 0 <= z < math.inf:
            raise ValueError(f"BanditConfig.charge_z must be finite and >= 0, got {z!r}")
        stop = self.stop_z
        if isinstance(stop, bool) or not isinstance(stop, int | float) or not stop >= 0:
            raise ValueError(f"BanditConfig.stop_z must be >= 0 (inf: never stop), got {stop!r}")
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
    if not all(is_int(v) and v >= 0 for v in items):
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
        n = require_int("BanditState", "annotation_attempts", self.annotation_attempts, 0)
        a = require_int("BanditState", "annotation_successes", self.annotation_successes, 0)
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


def require_arms(state: BanditState) -> None:
    """A ``ValueError`` while the bandit has no arm to pull or fit."""
    if state.n_arms == 0:
        raise ValueError("the bandit has no arms yet; make a new annotation first")
