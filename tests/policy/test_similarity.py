"""The ensemble's similarity and re-attach choice (paper §III-E), as pure functions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from demoforge.policy.similarity import (
    choose_reattach,
    lookahead_similarity,
    similarities,
    similarity,
)

vectors = arrays(np.float64, 7, elements=st.floats(-10, 10, allow_nan=False, width=64))


def test_identical_actions_are_fully_similar() -> None:
    a = np.array([0.3, -1.0, 2.0, 0.0, 0.1, 0.0, 1.0])
    assert similarity(a, a) == pytest.approx(1.0)


def test_opposite_actions_are_minus_one() -> None:
    a = np.array([1.0, 2.0, -3.0])
    assert similarity(a, -a) == pytest.approx(-1.0)


def test_magnitude_term_penalises_scale() -> None:
    a = np.array([1.0, 0.0, 0.0])
    # same direction, 3x the L1 norm: 2 * 1 / (1 + 3) = 0.5
    assert similarity(a, 3 * a) == pytest.approx(0.5)


def test_orthogonal_actions_are_zero() -> None:
    assert similarity([1.0, 0.0], [0.0, 1.0]) == pytest.approx(0.0)


def test_formula_on_a_hand_computed_pair() -> None:
    a, b = np.array([1.0, 2.0, 0.0]), np.array([2.0, 0.0, 1.0])
    magnitude = 2 * min(3.0, 3.0) / 6.0
    cosine = 2.0 / (np.sqrt(5.0) * np.sqrt(5.0))
    assert similarity(a, b) == pytest.approx(magnitude * cosine)


def test_zero_actions() -> None:
    zero = np.zeros(7)
    assert similarity(zero, zero) == 1.0  # both say "stay"
    assert similarity(zero, np.ones(7)) == 0.0
    assert similarity(np.ones(7), zero) == 0.0
    assert np.all(np.isfinite(similarities(np.stack([zero, np.ones(7)]), zero)))


def test_non_finite_actions_are_rejected() -> None:
    with pytest.raises(ValueError, match="finite"):
        similarity([np.nan, 0.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="one width"):
        similarities(np.ones((2, 3)), np.ones(4))


@given(vectors, vectors)
def test_symmetric_and_bounded(a: np.ndarray, b: np.ndarray) -> None:
    s = similarity(a, b)
    assert -1.0 <= s <= 1.0
    assert s == pytest.approx(similarity(b, a), abs=1e-12)


@given(vectors, st.floats(0.01, 100.0))
def test_scaling_one_side_by_k_gives_magnitude_ratio(a: np.ndarray, k: float) -> None:
    if np.abs(a).sum() < 1e-6:
        return
    expected = 2 * min(1.0, k) / (1.0 + k)
    assert similarity(a, k * a) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_lookahead_takes_the_best_of_the_plans_next_actions() -> None:
    il = np.array([1.0, 0.0])
    ahead = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0]])  # two steps standing, then moving
    assert lookahead_similarity(ahead, il) == pytest.approx(1.0)
    assert lookahead_similarity(ahead[:2], il) == 0.0  # without the lookahead: no agreement
    batch = np.stack([ahead, -ahead])
    assert lookahead_similarity(batch, il).tolist() == pytest.approx([1.0, 0.0])
    with pytest.raises(ValueError, match="at least one"):
        lookahead_similarity(np.zeros((0, 2)), il)


def test_reattach_takes_the_first_valid_point_not_the_best() -> None:
    attach = np.array([0.2, 0.6, 0.9, 1.0])
    recorded = np.array([0.9, 0.3, 0.8, 1.0])
    # point 0 attaches badly, point 1's recorded action disagrees: point 2 is the first valid
    choice = choose_reattach(attach, recorded, tau=0.5)
    assert choice is not None and choice.index == 2
    assert choice.attach_similarity == pytest.approx(0.9)
    assert choice.recorded_similarity == pytest.approx(0.8)


def test_no_valid_reattach_point() -> None:
    attach, recorded = np.array([-1.0, 1.0]), np.array([1.0, 0.0])  # each fails one test
    assert choose_reattach(attach, recorded, tau=0.5) is None
    assert choose_reattach(np.zeros(0), np.zeros(0), tau=0.5) is None
    with pytest.raises(ValueError, match="one shape"):
        choose_reattach(np.zeros(2), np.zeros(3), tau=0.5)


def test_threshold_is_strict() -> None:
    sims = np.array([0.5])
    assert choose_reattach(sims, sims, tau=0.5) is None
    assert choose_reattach(sims, sims, tau=0.49) is not None
