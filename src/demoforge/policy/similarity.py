"""The ensemble's two decisions as pure functions (paper §III-E).

``sim(a, b) = 2 min(|a|₁, |b|₁) / (|a|₁ + |b|₁) · (a · b) / (|a|₂ |b|₂)`` on normalised
delta actions: magnitude agreement times cosine similarity, in [-1, 1]. Edge cases are
defined, not NaN: two zero actions agree (1.0: both say "stay"); a zero action and a
non-zero one do not (0.0: the magnitude agreement is 0).

A policy trained without idle steps leads the plan in time: where the plan pauses (around a
grasp) it already asks for the next motion. So the plan's action is compared over a short
lookahead, the best of its next few goals (:func:`lookahead_similarity`): ordinary timing
reads as agreement, a policy heading elsewhere than every one of them as disagreement.

Re-attaching (after the IL policy recovered) takes the *first* future plan point ``t``, from
the plan index where control left it, with ``sim(a_att_t, a_IL) > τ`` and
``sim(a_rec_t, a_IL) > τ`` (:func:`choose_reattach`), where ``a_att_t`` moves from the
current pose to point ``t`` and ``a_rec_t`` is what the plan itself does from ``t`` (over the
same lookahead); no such point: stay on IL.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

_ZERO = 1e-12  # an L1 norm at or below this is a zero action


def similarities(candidates: ArrayLike, reference: ArrayLike) -> NDArray[np.float64]:
    """``sim(candidates[..., i, :], reference)`` for candidates ``(..., N, D)``: ``(..., N)``."""
    a = np.asarray(candidates, dtype=np.float64)
    a = a[None] if a.ndim == 1 else a
    b = np.asarray(reference, dtype=np.float64).reshape(-1)
    if a.shape[-1:] != b.shape:
        raise ValueError(f"candidates {a.shape} and reference {b.shape} must have one width")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("actions compared by similarity must be finite")
    l1_a, l1_b = np.abs(a).sum(axis=-1), float(np.abs(b).sum())
    l2_a, l2_b = np.linalg.norm(a, axis=-1), float(np.linalg.norm(b))
    zero_a, zero_b = l1_a <= _ZERO, l1_b <= _ZERO
    with np.errstate(invalid="ignore", divide="ignore"):
        magnitude = 2.0 * np.minimum(l1_a, l1_b) / (l1_a + l1_b)
        cosine = (a @ b) / (l2_a * l2_b)
    sim = np.clip(magnitude * cosine, -1.0, 1.0)
    sim = np.where(zero_a | zero_b, 0.0, sim)
    return np.where(zero_a & zero_b, 1.0, sim)


def similarity(a: ArrayLike, b: ArrayLike) -> float:
    """Magnitude-aware cosine similarity of two normalised actions (see the module doc)."""
    return float(similarities(np.asarray(a, dtype=np.float64)[None], b)[0])


def lookahead_similarity(plan_actions: ArrayLike, il_action: ArrayLike) -> NDArray[np.float64]:
    """The best agreement of ``il_action`` with any of a plan's next actions.

    ``plan_actions`` is ``(..., K, D)``: the plan's actions toward its next ``K`` goals (from
    one pose); the result is ``(...)``, the largest similarity over ``K``.
    """
    sims = similarities(plan_actions, il_action)
    if sims.shape[-1] == 0:
        raise ValueError("a lookahead needs at least one plan action")
    return np.asarray(sims.max(axis=-1))


@dataclass(frozen=True)
class Reattachment:
    """The chosen re-attach point: ``index`` into the candidates, and its two similarities."""

    index: int
    attach_similarity: float
    recorded_similarity: float


def choose_reattach(
    attach_similarity: ArrayLike, recorded_similarity: ArrayLike, tau: float
) -> Reattachment | None:
    """The first candidate whose two similarities both exceed ``tau``, or ``None``.

    ``attach_similarity[t]`` is ``sim(a_att_t, a_IL)`` and ``recorded_similarity[t]``
    ``sim(a_rec_t, a_IL)`` of candidate ``t``, candidates in plan order (``(N,)`` each).
    """
    att = np.asarray(attach_similarity, dtype=np.float64).reshape(-1)
    rec = np.asarray(recorded_similarity, dtype=np.float64).reshape(-1)
    if att.shape != rec.shape:
        raise ValueError(f"attach {att.shape} and recorded {rec.shape} must have one shape")
    valid = np.flatnonzero((att > tau) & (rec > tau))
    if valid.size == 0:
        return None
    index = int(valid[0])
    return Reattachment(index, float(att[index]), float(rec[index]))
