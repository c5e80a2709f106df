"""Temporal ensembling of overlapping action chunks (pure numpy).

The policy is queried every step; the chunk predicted at step ``s`` holds actions for steps
``s .. s+K-1``, so step ``t`` has up to ``K`` predictions, one from each chunk started in
``t-K+1 .. t``. Ensemblers work in normalised action units.

- :class:`ExponentialEnsembler` (ACT): the weighted mean with ``w_i = exp(-m i)``, ``i = 0``
  the oldest prediction (ACT's convention: a small ``m`` favours the older, committed plan).
- :class:`AdaptiveEnsembler` (One ACT Play): as above, but when the predictions for ``t``
  disagree (their std, the largest over dimensions, exceeds ``std_threshold``) the older
  chunks are dropped and the newest chunk is followed, open loop, for ``hold_steps`` steps;
  then ensembling resumes over the chunks predicted since.
- :class:`NewestChunk`: no ensembling, the newest chunk's first action.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray


class TemporalKind(StrEnum):
    """Which ensembler the IL agent uses."""

    NONE = "none"
    EXPONENTIAL = "exponential"
    ADAPTIVE = "adaptive"


@dataclass(frozen=True)
class TemporalConfig:
    """Settings of the temporal ensembler, validated at construction.

    Attributes:
        kind: which ensembler.
        m: ``m`` of the weights ``exp(-m i)`` (ACT: 0.01).
        std_threshold: the adaptive ensembler's disagreement threshold [normalised units].
        hold_steps: steps the adaptive ensembler follows the newest chunk after a reset
            (at most the chunk size).
    """

    kind: TemporalKind = TemporalKind.ADAPTIVE
    m: float = 0.01
    std_threshold: float = 1.0
    hold_steps: int = 5

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "kind", TemporalKind(self.kind))
        except ValueError:
            choices = ", ".join(k.value for k in TemporalKind)
            raise ValueError(
                f"TemporalConfig.kind must be one of {choices}, got {self.kind!r}"
            ) from None
        if not (math.isfinite(self.m) and self.m >= 0):
            raise ValueError(f"TemporalConfig.m must be finite and >= 0, got {self.m!r}")
        if not (math.isfinite(self.std_threshold) and self.std_threshold > 0):
            raise ValueError(
                f"TemporalConfig.std_threshold must be positive, got {self.std_threshold!r}"
            )
        if isinstance(self.hold_steps, bool) or not (
            isinstance(self.hold_steps, int) and self.hold_steps >= 1
        ):
            raise ValueError(
                f"TemporalConfig.hold_steps must be a positive integer, got {self.hold_steps!r}"
            )


class TemporalEnsembler(ABC):
    """Turns the chunk predicted at each step into the action executed at that step.

    A subclass provides :meth:`_combine`: the action for the current step from the buffered
    chunks. Call :meth:`reset` at the start of an episode and :meth:`step` once per step.
    """

    def __init__(self, chunk_size: int) -> None:
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        self.chunk_size = chunk_size
        self.reset()

    def reset(self) -> None:
        """Forget every chunk; the next :meth:`step` is step 0."""
        self.t = 0
        self._chunks: list[tuple[int, NDArray[np.float64]]] = []  # (start step, (K, A))

    def step(self, chunk: ArrayLike) -> NDArray[np.float64]:
        """Add the chunk ``(K, A)`` predicted now; return the action ``(A,)`` for now."""
        c = np.array(chunk, dtype=np.float64, copy=True)
        if c.ndim != 2 or c.shape[0] != self.chunk_size:
            raise ValueError(f"chunk must be ({self.chunk_size}, A), got {c.shape}")
        self._chunks = [(s, x) for s, x in self._chunks if self.t - s < self.chunk_size]
        self._chunks.append((self.t, c))
        action = self._combine()
        self.t += 1
        return action

    def forget_chunks(self) -> None:
        """Forget every chunk predicted so far; the step count goes on."""
        self._chunks = []

    def predictions(self) -> NDArray[np.float64]:
        """The buffered predictions for the current step ``(n, A)``, oldest first."""
        return np.stack([c[self.t - s] for s, c in self._chunks if self.t - s < self.chunk_size])

    @abstractmethod
    def _combine(self) -> NDArray[np.float64]:
        """The action for step ``self.t``."""


class NewestChunk(TemporalEnsembler):
    """No ensembling: the first action of the chunk predicted now."""

    def _combine(self) -> NDArray[np.float64]:
        return self._chunks[-1][1][0].copy()


def exponential_weights(n: int, m: float) -> NDArray[np.float64]:
    """Normalised ``w_i = exp(-m i)``, ``i = 0 .. n-1`` (``i = 0``: the oldest prediction)."""
    w = np.exp(-m * np.arange(n, dtype=np.float64))
    return w / w.sum()


class ExponentialEnsembler(TemporalEnsembler):
    """ACT's temporal ensemble: the ``exp(-m i)``-weighted mean of the predictions for now."""

    def __init__(self, chunk_size: int, m: float = 0.01) -> None:
        self.m = m
        super().__init__(chunk_size)

    def _combine(self) -> NDArray[np.float64]:
        preds = self.predictions()
        return np.asarray(exponential_weights(len(preds), self.m) @ preds)


class AdaptiveEnsembler(ExponentialEnsembler):
    """One ACT Play's uncertainty-adaptive ensemble (see the module doc).

    ``resets`` lists the steps at which the older predictions were dropped; ``last_std`` is
    the disagreement measured at the latest step (0 while following the newest chunk).
    """

    def __init__(
        self, chunk_size: int, m: float = 0.01, std_threshold: float = 1.0, hold_steps: int = 5
    ) -> None:
        if not 1 <= hold_steps <= chunk_size:
            raise ValueError(f"hold_steps must be in 1..{chunk_size}, got {hold_steps}")
        self.std_threshold = std_threshold
        self.hold_steps = hold_steps
        super().__init__(chunk_size, m)

    def reset(self) -> None:
        """Forget every chunk and every reset."""
        super().reset()
        self.resets: list[int] = []
        self.last_std = 0.0
        self._hold: tuple[int, NDArray[np.float64]] | None = None  # (start, chunk) followed

    def forget_chunks(self) -> None:
        """As the base, and stop following a held chunk (the resets so far stay logged)."""
        super().forget_chunks()
        self._hold = None

    def _combine(self) -> NDArray[np.float64]:
        if self._hold is not None and self.t - self._hold[0] < self.hold_steps:
            self.last_std = 0.0
            start, chunk = self._hold
            return chunk[self.t - start].copy()
        self._hold = None
        preds = self.predictions()
        self.last_std = float(preds.std(axis=0).max()) if len(preds) > 1 else 0.0
        if self.last_std > self.std_threshold:
            newest = self._chunks[-1]
            self._chunks = [newest]
            self._hold = newest
            self.resets.append(self.t)
            return newest[1][0].copy()
        return np.asarray(exponential_weights(len(preds), self.m) @ preds)


def make_ensembler(config: TemporalConfig, chunk_size: int) -> TemporalEnsembler:
    """The ensembler ``config`` names, for chunks of ``chunk_size`` actions."""
    if config.kind is TemporalKind.NONE:
        return NewestChunk(chunk_size)
    if config.kind is TemporalKind.EXPONENTIAL:
        return ExponentialEnsembler(chunk_size, config.m)
    hold = min(config.hold_steps, chunk_size)
    return AdaptiveEnsembler(chunk_size, config.m, config.std_threshold, hold)
