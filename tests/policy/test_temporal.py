"""Temporal ensembling: ACT's exponential weights and One ACT Play's adaptive reset."""

from __future__ import annotations

import numpy as np
import pytest

from demoforge.policy.temporal import (
    AdaptiveEnsembler,
    ExponentialEnsembler,
    NewestChunk,
    TemporalConfig,
    TemporalKind,
    exponential_weights,
    make_ensembler,
)


def _chunk(start_value: float, k: int = 3) -> np.ndarray:
    """A chunk whose action for step offset j is start_value + j (one dimension)."""
    return (start_value + np.arange(k, dtype=float))[:, None]


def test_exponential_weights_favour_the_oldest() -> None:
    w = exponential_weights(3, 0.5)
    assert w.sum() == pytest.approx(1.0)
    assert w[0] > w[1] > w[2]
    assert w[1] / w[0] == pytest.approx(np.exp(-0.5))


def test_exponential_ensemble_of_hand_made_chunks() -> None:
    m, k = 0.5, 3
    ens = ExponentialEnsembler(k, m)
    # step 0: one prediction
    assert ens.step(_chunk(0.0)) == pytest.approx([0.0])
    # step 1: chunk0 predicts 1.0 for step 1, chunk1 predicts 10.0
    w = np.exp(-m * np.arange(2))
    assert ens.step(_chunk(10.0)) == pytest.approx([(w @ [1.0, 10.0]) / w.sum()])
    # step 2: chunk0 -> 2.0, chunk1 -> 11.0, chunk2 -> 20.0
    w = np.exp(-m * np.arange(3))
    assert ens.step(_chunk(20.0)) == pytest.approx([(w @ [2.0, 11.0, 20.0]) / w.sum()])
    # step 3: chunk0 has run out (k = 3): chunk1 -> 12.0, chunk2 -> 21.0, chunk3 -> 30.0
    assert len(ens.predictions()) == 2  # before the new chunk is added
    assert ens.step(_chunk(30.0)) == pytest.approx([(w @ [12.0, 21.0, 30.0]) / w.sum()])


def test_m_zero_is_the_plain_mean_and_reset_forgets() -> None:
    ens = ExponentialEnsembler(2, 0.0)
    ens.step(np.array([[0.0, 0.0], [2.0, 4.0]]))
    assert ens.step(np.array([[4.0, 0.0], [9.0, 9.0]])) == pytest.approx([3.0, 2.0])
    ens.reset()
    assert ens.t == 0
    assert ens.step(np.array([[5.0, 5.0], [0.0, 0.0]])) == pytest.approx([5.0, 5.0])


def test_newest_chunk_takes_its_first_action() -> None:
    ens = NewestChunk(2)
    ens.step(np.array([[1.0], [2.0]]))
    assert ens.step(np.array([[7.0], [8.0]])) == pytest.approx([7.0])


def test_chunk_shape_is_checked() -> None:
    with pytest.raises(ValueError, match=r"chunk must be \(3, A\)"):
        ExponentialEnsembler(3).step(np.zeros((2, 1)))


def test_adaptive_agrees_with_exponential_while_predictions_agree() -> None:
    k = 4
    adaptive, plain = AdaptiveEnsembler(k, 0.1, std_threshold=1.0, hold_steps=2), None
    plain = ExponentialEnsembler(k, 0.1)
    rng = np.random.default_rng(0)
    for _ in range(10):
        chunk = 0.01 * rng.standard_normal((k, 2))
        assert adaptive.step(chunk) == pytest.approx(plain.step(chunk))
    assert adaptive.resets == []


def test_adaptive_follows_the_newest_chunk_when_predictions_disagree() -> None:
    k = 4
    ens = AdaptiveEnsembler(k, m=0.0, std_threshold=0.5, hold_steps=2)
    ens.step(np.zeros((k, 1)))
    ens.step(np.zeros((k, 1)))
    new = np.array([[5.0], [6.0], [7.0], [8.0]])  # std of (0, 0, 5) is 2.36 > 0.5
    assert ens.step(new) == pytest.approx([5.0])
    assert ens.resets == [2]
    # holding: the newest chunk is followed open loop, whatever comes next
    assert ens.step(np.full((k, 1), -100.0)) == pytest.approx([6.0])
    # hold over (2 steps): ensemble over the chunks since the reset only (m = 0: the mean)
    # new -> 7.0, the -100 chunk -> -100, this chunk -> 1.0; the old zero chunks are gone
    out = ens.step(np.full((k, 1), 1.0))
    assert len(ens.resets) == 2  # they disagree too: std of (7, -100, 1) is large
    assert out == pytest.approx([1.0])


def test_adaptive_resumes_ensembling_after_the_hold() -> None:
    k = 5
    ens = AdaptiveEnsembler(k, m=0.0, std_threshold=0.5, hold_steps=1)
    ens.step(np.zeros((k, 1)))
    ens.step(np.full((k, 1), 3.0))  # disagreement: reset, follow this chunk
    assert ens.resets == [1]
    # next step: predictions 3.0 (from the followed chunk) and 3.2 agree: their mean
    assert ens.step(np.full((k, 1), 3.2)) == pytest.approx([3.1])
    assert ens.last_std == pytest.approx(0.1)


def test_make_ensembler_and_config_validation() -> None:
    assert isinstance(make_ensembler(TemporalConfig(kind=TemporalKind.NONE), 3), NewestChunk)
    assert type(make_ensembler(TemporalConfig(kind="exponential"), 3)) is ExponentialEnsembler
    adaptive = make_ensembler(TemporalConfig(hold_steps=50), 3)
    assert isinstance(adaptive, AdaptiveEnsembler) and adaptive.hold_steps == 3
    with pytest.raises(ValueError, match="TemporalConfig.kind must be one of none, exponential"):
        TemporalConfig(kind="median")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="TemporalConfig.std_threshold must be positive, got -1"):
        TemporalConfig(std_threshold=-1.0)
    with pytest.raises(ValueError, match="TemporalConfig.hold_steps must be a positive integer"):
        TemporalConfig(hold_steps=0)


def test_forget_chunks_keeps_the_step_count_and_the_resets() -> None:
    adaptive = AdaptiveEnsembler(3, std_threshold=0.5, hold_steps=2)
    adaptive.step(np.zeros((3, 1)))
    adaptive.step(np.full((3, 1), 10.0))  # disagrees with the first: a reset at step 1, held
    adaptive.forget_chunks()
    assert adaptive.t == 2 and adaptive.resets == [1]
    assert adaptive.step(np.full((3, 1), 4.0))[0] == pytest.approx(4.0)  # not the held chunk
    blend = ExponentialEnsembler(3, m=0.0)
    for value in (0.0, 1.0, 2.0):
        blend.step(np.full((3, 1), value))
    blend.forget_chunks()
    blend.step(np.full((3, 1), 4.0))
    # the chunks before are forgotten: 4 and 6 blend equally
    assert blend.step(np.full((3, 1), 6.0))[0] == pytest.approx(5.0)
    assert blend.t == 5
