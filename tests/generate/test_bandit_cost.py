"""The cost-aware add rule: an annotation is worth making only when it returns its cost."""

from __future__ import annotations

import numpy as np
import pytest

from demoforge.generate.bandit import BanditConfig, BanditState, CostModel, DecisionKind, decide
from demoforge.generate.stats import cost_model, cost_summary
from demoforge.generate.store import AttemptRecord

FAST = BanditConfig(n_virtual_runs=200, n_prior_samples=100, max_simulated_steps=100)
POOR = BanditState((10,), (90,), annotation_attempts=10, annotation_successes=8)


def test_zero_cost_is_the_papers_rule() -> None:
    for seed in range(5):
        paper = decide(POOR, 100, np.random.default_rng(seed), FAST)
        free = decide(POOR, 100, np.random.default_rng(seed), FAST, annotation_cost=0.0)
        assert paper == free


def test_stops_adding_when_an_annotation_costs_more_than_it_can_return() -> None:
    paper = decide(POOR, 100, np.random.default_rng(0), FAST)
    assert paper.kind is DecisionKind.NEW_ANNOTATION  # the paper's rule adds here
    gain = paper.e_add - paper.e_t  # successes the annotation is expected to add
    rate = paper.marginal_rate  # what one more pull returns, late in the run
    assert 0 < rate < 1
    affordable = 0.5 * gain / rate
    too_dear = 2.0 * (gain + FAST.charge_z * paper.gain_se) / rate
    cheap = decide(POOR, 100, np.random.default_rng(0), FAST, annotation_cost=affordable)
    dear = decide(POOR, 100, np.random.default_rng(0), FAST, annotation_cost=too_dear)
    assert cheap.kind is DecisionKind.NEW_ANNOTATION
    assert dear.kind is DecisionKind.PULL and dear.arm == 0
    assert dear.annotation_cost == too_dear


def test_the_gain_standard_error_matches_the_spread_of_the_gain() -> None:
    gains, errors = [], []
    for seed in range(40):
        d = decide(POOR, 100, np.random.default_rng(seed), FAST)
        gains.append(d.e_add - d.e_t)
        errors.append(d.gain_se)
    assert 0.6 < float(np.std(gains, ddof=1)) / float(np.mean(errors)) < 1.6


def test_a_charge_within_the_estimates_noise_leaves_the_papers_decision() -> None:
    near = BanditState((20,), (20,), annotation_attempts=10, annotation_successes=3)
    refused_but_for_the_noise = 0
    for seed in range(6):
        paper = decide(near, 30, np.random.default_rng(seed), FAST)
        cost = 0.9 * FAST.charge_z * paper.gain_se / paper.marginal_rate
        charged = decide(near, 30, np.random.default_rng(seed), FAST, annotation_cost=cost)
        assert charged.kind is paper.kind
        gain = paper.e_add - paper.e_t
        refused_but_for_the_noise += (
            paper.kind is DecisionKind.NEW_ANNOTATION and cost * paper.marginal_rate > gain
        )
    assert refused_but_for_the_noise >= 2  # an exact charge would have changed these


def test_a_negative_or_nan_cost_is_refused() -> None:
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="annotation_cost"):
            decide(POOR, 100, np.random.default_rng(0), FAST, annotation_cost=bad)


def test_cost_model_prices_dollars_in_rollout_time() -> None:
    model = CostModel(rollout_s=2.0, annotation_s=10.0, annotation_usd=0.01, hour_price_usd=3.6)
    assert model.seconds(0.01) == pytest.approx(10.0)  # a cent is 10 s at $3.60 an hour
    assert model.annotation_cost == pytest.approx((10.0 + 10.0) / 2.0)
    with pytest.raises(ValueError, match="rollout_s"):
        CostModel(rollout_s=0.0)


def _record(attempt: int, kind: str, success: bool, **extra: object) -> AttemptRecord:
    return AttemptRecord(attempt, kind, f"a{attempt}", attempt, success, sim_s=1.5, plan_s=0.5,
                         llm_s=float(extra.pop("llm_s", 0.0)), extra=dict(extra))  # fmt: skip


def test_cost_model_and_summary_read_the_journal() -> None:
    f = {"calls": 2, "cost_usd": 0.02, "seconds": 8.0}
    records = [
        _record(0, "new", True, llm_s=8.0, llm=f, annotation_llm=f),
        _record(1, "pull", False),
        _record(2, "pull", True),
        _record(3, "new", False, llm_s=8.0, llm=f, annotation_llm=f),
    ]
    model = cost_model(records, hour_price_usd=36.0)
    assert model is not None
    assert model.rollout_s == pytest.approx(2.0)  # env + planning, the mean over rollouts
    assert model.annotation_s == pytest.approx(8.0) and model.annotation_usd == 0.02
    assert model.annotation_cost == pytest.approx((8.0 + 0.02 * 100.0) / 2.0)
    summary = cost_summary(records, model, "cost-aware")
    rollouts = 4 * 2.0 * 0.01  # 4 rollouts of 2 s at a cent a second
    llm = 0.04 + 16.0 * 0.01  # tokens, and 16 s of waiting
    assert summary["per_success_usd"]["rollouts"] == pytest.approx(rollouts / 2)
    assert summary["per_success_usd"]["llm"] == pytest.approx(llm / 2)
    assert cost_model(records, 36.0, rollout_s=60.0).rollout_s == 60.0  # type: ignore[union-attr]
    assert cost_model([], 36.0) is None


def test_an_annotator_without_an_llm_costs_nothing() -> None:
    model = cost_model([_record(0, "new", True), _record(1, "pull", True)], hour_price_usd=0.05)
    assert model is not None and model.annotation_cost == 0.0
