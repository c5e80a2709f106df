"""Virtual runs stopped once the decision is settled: the same lanes, the same decisions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from demoforge.generate.bandit import (
    BanditConfig,
    BanditState,
    DecisionKind,
    VirtualSampler,
    decide,
)
from demoforge.generate.bandit.values import FIRST_LOOK, _simulate, estimate_values
from demoforge.generate.loop import DECISION_STREAM, attempt_seed

FULL = BanditConfig(n_virtual_runs=1000, max_simulated_steps=200, stop_z=math.inf)
STATES = (
    BanditState((3, 1), (2, 4), annotation_attempts=4, annotation_successes=2),
    BanditState((10,), (90,), annotation_attempts=10, annotation_successes=8),
    BanditState((50, 2), (0, 8), annotation_attempts=10, annotation_successes=5),
    BanditState((12, 7, 3, 0), (4, 6, 1, 2), annotation_attempts=9, annotation_successes=4),
    BanditState((1,), (0,), annotation_attempts=1, annotation_successes=1),
)


def test_lanes_simulated_a_chunk_at_a_time_are_those_of_one_call() -> None:
    state = BanditState((4, 0, 9), (3, 2, 5))
    gen = np.random.default_rng(0)
    truth, truth_new = gen.random((300, 3)), gen.random(300)
    seed = 11
    (whole,) = _simulate(state, truth, truth_new, 50, np.random.default_rng(seed), FULL.sampler)
    parts = list(
        _simulate(state, truth, truth_new, 50, np.random.default_rng(seed), FULL.sampler, 128)
    )
    assert [p.last.shape[1] for p in parts] == [128, 256, 300]
    for name in ("last", "before_last", "tail_rate"):
        assert np.array_equal(getattr(parts[-1], name), getattr(whole, name))
        assert np.array_equal(getattr(parts[0], name), getattr(whole, name)[:, :128])


def test_a_few_heavy_tailed_runs_do_not_settle_a_close_decision() -> None:
    # same_seed.py's stack run of 200 demos, attempt 7: seven young arms at 1/0. Its first
    # 128 runs put E_add - E_T at -1.31 +- 0.38, all 1000 at +0.20 +- 0.26 (make one).
    state = BanditState((1,) * 7, (0,) * 7, annotation_attempts=7, annotation_successes=7)
    seed = attempt_seed(0, DECISION_STREAM, 7)
    full = decide(state, 193, np.random.default_rng(seed), BanditConfig(stop_z=math.inf))
    early = decide(state, 193, np.random.default_rng(seed), BanditConfig())
    assert full.kind is early.kind is DecisionKind.NEW_ANNOTATION


def test_a_settled_estimate_stops_at_the_first_look_and_leaves_the_generator_as_a_full_one() -> (
    None
):
    state = STATES[3]
    full_rng, early_rng = np.random.default_rng(5), np.random.default_rng(5)
    full = estimate_values(state, 80, full_rng, FULL)
    early = estimate_values(state, 80, early_rng, FULL, settled=lambda est: True)
    assert (full.n_runs, early.n_runs) == (1000, FIRST_LOOK)
    assert early.e_t != full.e_t  # the mean of the first runs only
    assert early_rng.random() == full_rng.random()  # every draw made as for all k


def test_an_unsettled_estimate_is_the_full_one() -> None:
    state = STATES[3]
    full = estimate_values(state, 80, np.random.default_rng(5), FULL)
    never = estimate_values(state, 80, np.random.default_rng(5), FULL, settled=lambda est: False)
    assert never == full


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("seed", range(4))
def test_early_stopping_keeps_the_full_decision(state: BanditState, seed: int) -> None:
    reference = decide(state, 40, np.random.default_rng(seed), FULL)
    config = BanditConfig(n_virtual_runs=1000, max_simulated_steps=200)
    early = decide(state, 40, np.random.default_rng(seed), config)
    assert (early.kind, early.arm) == (reference.kind, reference.arm)
    assert reference.virtual_runs == 1000 and FIRST_LOOK <= early.virtual_runs <= 1000
    settled = abs(early.e_add - early.e_t) > config.stop_z * early.gain_se
    assert settled or early.virtual_runs == 1000  # it stopped only on a settled estimate


def test_a_clear_decision_stops_early_and_a_close_one_does_not() -> None:
    config = BanditConfig(n_virtual_runs=1000, max_simulated_steps=200)
    clear = decide(STATES[2], 40, np.random.default_rng(0), config)  # a near-perfect arm
    assert clear.virtual_runs == FIRST_LOOK
    close = BanditConfig(n_virtual_runs=1000, max_simulated_steps=200, stop_z=1e9)
    assert decide(STATES[3], 40, np.random.default_rng(0), close).virtual_runs == 1000


def test_the_beta_sampler_always_makes_every_run() -> None:
    config = BanditConfig(n_virtual_runs=300, max_simulated_steps=30, sampler=VirtualSampler.BETA)
    assert decide(STATES[2], 40, np.random.default_rng(0), config).virtual_runs == 300
