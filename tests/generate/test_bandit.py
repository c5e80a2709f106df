"""The annotation bandit (paper §III-D) on simulated Bernoulli arms."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from scipy import stats

from demoforge.generate.bandit import (
    BanditConfig,
    BanditState,
    DecisionKind,
    VirtualSampler,
    decide,
    estimate_values,
    fit_beta_mle,
    fit_new_arm_prior,
    planning_horizon,
    record_new_annotation,
    select_arm,
    select_arms,
    update,
)
from demoforge.generate.bandit.values import _simulate  # the virtual runs themselves

FAST = BanditConfig(n_virtual_runs=200, n_prior_samples=100, max_simulated_steps=100)


def rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


# -- Thompson sampling on the real arms ---------------------------------------------------


def test_thompson_sampling_converges_to_the_best_arm() -> None:
    rates = [0.2, 0.5, 0.9]
    state = BanditState((0, 0, 0), (0, 0, 0))
    bandit_rng, env_rng = rng(0), rng(1)
    pulls = np.zeros(3, int)
    for _ in range(500):
        arm = select_arm(state, bandit_rng)
        pulls[arm] += 1
        state = update(state, arm, bool(env_rng.random() < rates[arm]))
    assert pulls[2] > 0.8 * 500
    assert state.successes[2] + state.failures[2] == pulls[2]


def test_select_arms_draws_independently_from_the_current_state() -> None:
    state = BanditState((5, 5), (5, 5))
    arms = select_arms(state, 200, rng(3))
    assert len(arms) == 200 and all(isinstance(a, int) for a in arms)
    assert 60 < arms.count(0) < 140  # two identical posteriors: about half each
    assert select_arms(BanditState((50, 0), (0, 50)), 10, rng(3)) == (0,) * 10
    with pytest.raises(ValueError, match=r"select_arms\.n must be an integer >= 1, got 0"):
        select_arms(state, 0, rng(3))


def test_select_arm_needs_an_arm() -> None:
    with pytest.raises(ValueError, match="no arms yet"):
        select_arm(BanditState(), rng(0))


def test_update_returns_a_new_state_and_checks_the_arm() -> None:
    state = BanditState((1, 2), (3, 4))
    after = update(update(state, 1, True), 0, False)
    assert after == BanditState((1, 3), (4, 4))
    assert state == BanditState((1, 2), (3, 4))
    with pytest.raises(ValueError, match=r"arm must be an index in \[0, 2\), got 2"):
        update(state, 2, True)


def test_record_new_annotation_keeps_only_successful_first_tries() -> None:
    state = record_new_annotation(BanditState(), False)
    assert state.n_arms == 0 and state.annotation_attempts == 1
    state = record_new_annotation(state, True)
    assert state == BanditState((1,), (0,), annotation_attempts=2, annotation_successes=1)


def test_p_add_is_the_beta_1_1_posterior_mean_of_first_try_successes() -> None:
    state = BanditState()
    assert state.p_add == 0.5
    for success in (True, True, True, False):
        state = record_new_annotation(state, success)
    assert state.p_add == pytest.approx((3 + 1) / (4 + 2))
    assert state.n_arms == 3


# -- the add-an-annotation decision -------------------------------------------------------


def test_no_arms_means_a_new_annotation() -> None:
    decision = decide(BanditState(), 100, rng(0), FAST)
    assert decision.kind is DecisionKind.NEW_ANNOTATION and decision.arm is None
    assert decision.horizon == 0 and math.isnan(decision.e_t)


def test_adds_annotations_when_the_arms_are_poor() -> None:
    state = BanditState((10,), (90,), annotation_attempts=10, annotation_successes=8)
    decision = decide(state, 100, rng(0), FAST)
    assert decision.kind is DecisionKind.NEW_ANNOTATION
    assert decision.e_add > decision.e_t
    assert decision.p_add == pytest.approx(9 / 12)


def test_stops_adding_when_an_arm_is_near_perfect() -> None:
    state = BanditState((50, 2), (0, 8), annotation_attempts=10, annotation_successes=5)
    decision = decide(state, 100, rng(0), FAST)
    assert decision.kind is DecisionKind.PULL and decision.arm in (0, 1)
    assert decision.e_add < decision.e_t
    assert decision.horizon == math.ceil(100 / (51 / 52))


def test_decision_logs_the_paper_estimates() -> None:
    state = BanditState((3, 1), (2, 4), annotation_attempts=4, annotation_successes=2)
    d = decide(state, 20, rng(5), FAST)
    assert d.e_add == pytest.approx(
        d.p_add * (1 + d.e_t_minus_1_with_new) + (1 - d.p_add) * d.e_t_minus_1
    )
    assert d.e_t_minus_1 < d.e_t <= d.horizon
    assert d.prior_alpha > 0 and d.prior_beta > 0


def test_same_seed_same_decisions() -> None:
    def run(seed: int) -> list[tuple[str, int | None, float]]:
        state, out = BanditState(), []
        bandit_rng, env_rng = rng(seed), rng(seed + 100)
        for _ in range(15):
            d = decide(state, 30, bandit_rng, FAST)
            ok = bool(env_rng.random() < 0.4)
            state = record_new_annotation(state, ok) if d.arm is None else update(state, d.arm, ok)
            out.append((d.kind.value, d.arm, d.e_t))
        return out

    first = run(7)
    assert first == run(7)
    assert first != run(8)


def _run_until_100_successes(seed: int) -> tuple[float, int]:
    """Share of rollouts spent on the good (0.95) annotation, and rollouts; -1 if never kept."""
    rates = iter([0.1, 0.1, 0.95] + [0.1] * 100)  # the third annotation made is the good one
    arm_rates: list[float] = []
    state, bandit_rng, env_rng = BanditState(), rng(seed), rng(seed + 100)
    successes, rollouts = 0, 0
    while successes < 100 and rollouts < 400:
        rollouts += 1
        d = decide(state, 100 - successes, bandit_rng, FAST)
        if d.arm is None:
            rate = next(rates)
            ok = bool(env_rng.random() < rate)
            state = record_new_annotation(state, ok)
            arm_rates += [rate] if ok else []
        else:
            ok = bool(env_rng.random() < arm_rates[d.arm])
            state = update(state, d.arm, ok)
        successes += ok
    if 0.95 not in arm_rates:
        return -1.0, rollouts
    good = arm_rates.index(0.95)
    return (state.successes[good] + state.failures[good]) / rollouts, rollouts


def test_full_loop_finds_a_good_annotation() -> None:
    # Stochastic: the good annotation's first try fails 5% of the time, so judge 6 seeds.
    runs = [_run_until_100_successes(seed) for seed in range(6)]
    kept = [(share, rollouts) for share, rollouts in runs if share >= 0]
    assert len(kept) >= 5, runs
    assert np.mean([share for share, _ in kept]) > 0.72, runs  # the rest is exploration
    assert np.mean([rollouts for _, rollouts in kept]) < 140, runs  # 100 / 0.95 = 105 at best


# -- the estimates behind the decision ----------------------------------------------------


@pytest.mark.parametrize("sampler", list(VirtualSampler))
def test_single_arm_value_is_horizon_times_posterior_mean(sampler: VirtualSampler) -> None:
    state = BanditState((3,), (5,))  # Beta(4, 6): mean 0.4, sd 0.148
    config = BanditConfig(n_virtual_runs=4000, max_simulated_steps=100, sampler=sampler)
    est = estimate_values(state, 50, rng(2), config)
    tol = 4 * 50 * 0.148 / math.sqrt(4000)
    assert est.e_t == pytest.approx(50 * 0.4, abs=tol)
    assert est.e_t_minus_1 == pytest.approx(49 * 0.4, abs=tol)
    assert est.e_t_minus_1_with_new > est.e_t_minus_1  # a second arm can only help


@pytest.mark.parametrize("sampler", list(VirtualSampler))
def test_virtual_new_arm_starts_at_one_success(sampler: VirtualSampler) -> None:
    # old arm Beta(1, 1) with true rate 0, new arm Beta(2, 1) with true rate 1: the first
    # virtual step earns P(Beta(2, 1) > U(0, 1)) = 2/3 (1/2 if the new arm started at 0/0)
    k = 20000
    (runs,) = _simulate(BanditState((0,), (0,)), np.zeros((k, 1)), np.ones(k), 1, rng(0), sampler)
    assert runs.last[0].mean() == 0.0 and runs.before_last.max() == 0.0
    assert runs.last[1].mean() == pytest.approx(2 / 3, abs=0.015)


def test_samplers_agree_on_the_value_of_thompson_sampling() -> None:
    state = BanditState((3, 1, 0), (2, 4, 0))
    values = [
        estimate_values(state, 60, rng(4), BanditConfig(n_virtual_runs=3000, sampler=sampler))
        for sampler in VirtualSampler
    ]
    fast, exact = values
    assert fast.e_t == pytest.approx(exact.e_t, rel=0.01)
    assert fast.e_t_minus_1_with_new == pytest.approx(exact.e_t_minus_1_with_new, rel=0.01)


def test_long_horizons_are_extrapolated_past_the_simulation_cap() -> None:
    state = BanditState((3,), (5,))
    config = BanditConfig(n_virtual_runs=4000, max_simulated_steps=20)
    est = estimate_values(state, 200, rng(2), config)
    assert est.horizon == 200 and est.simulated_steps == 20
    # one arm: every step earns the lane's true rate, so the extrapolation is exact
    assert est.e_t == pytest.approx(200 * 0.4, abs=4 * 200 * 0.148 / math.sqrt(4000))
    assert est.e_t - est.e_t_minus_1 == pytest.approx(est.e_t / 200)


def test_planning_horizon() -> None:
    state = BanditState((8, 1), (2, 1))  # best posterior mean 0.75
    assert planning_horizon(state, 30) == 40
    assert planning_horizon(state, 1) == 2
    with pytest.raises(ValueError, match="n_remaining_successes must be an integer >= 1, got 0"):
        planning_horizon(state, 0)
    with pytest.raises(ValueError, match="n_remaining_successes must be an integer >= 1"):
        decide(BanditState(), -3, rng(0))


@pytest.mark.parametrize("a,b", [(2.0, 5.0), (0.7, 0.4), (30.0, 3.0)])
def test_beta_mle_recovers_the_parameters(a: float, b: float) -> None:
    fit = fit_beta_mle(rng(0).beta(a, b, size=20000))
    assert fit.alpha == pytest.approx(a, rel=0.05)
    assert fit.beta == pytest.approx(b, rel=0.05)


def test_beta_fit_falls_back_to_moments(monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(*args: object, **kwargs: object) -> None:
        raise stats.FitError("solver did not converge")

    monkeypatch.setattr(stats.beta, "fit", fail)
    x = rng(1).beta(2.0, 6.0, size=5000)
    fit = fit_beta_mle(x)
    assert fit.mean == pytest.approx(x.mean())
    var = fit.alpha * fit.beta / ((fit.alpha + fit.beta) ** 2 * (fit.alpha + fit.beta + 1))
    assert var == pytest.approx(x.var())


def test_new_arm_prior_pools_all_posteriors() -> None:
    prior = fit_new_arm_prior(BanditState((40, 0), (0, 40)), rng(0), 500)
    assert prior.mean == pytest.approx(0.5, abs=0.05)  # half the mass near 1, half near 0
    assert prior.alpha < 1 and prior.beta < 1  # bimodal: U-shaped fit
    with pytest.raises(ValueError, match="at least 2 samples"):
        fit_beta_mle([0.3])


# -- configuration and state --------------------------------------------------------------


@pytest.mark.parametrize(
    "field,value,message",
    [
        ("n_virtual_runs", 0, r"BanditConfig\.n_virtual_runs must be an integer >= 1, got 0"),
        ("n_virtual_runs", 10.5, r"BanditConfig\.n_virtual_runs must be .* got 10\.5"),
        ("n_prior_samples", 1, r"BanditConfig\.n_prior_samples must be an integer >= 2, got 1"),
        ("max_simulated_steps", True, r"BanditConfig\.max_simulated_steps must be .* got True"),
        ("sampler", "gauss", r"BanditConfig\.sampler must be one of 'logit_normal', 'beta', got"),
        ("charge_z", -1.0, r"BanditConfig\.charge_z must be finite and >= 0, got -1\.0"),
        ("charge_z", float("nan"), r"BanditConfig\.charge_z must be .* got nan"),
        ("stop_z", -0.5, r"BanditConfig\.stop_z must be >= 0 \(inf: never stop\), got -0\.5"),
        ("stop_z", float("nan"), r"BanditConfig\.stop_z must be >= 0 .* got nan"),
    ],
)
def test_config_validation(field: str, value: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        BanditConfig(**{field: value})  # type: ignore[arg-type]


def test_config_accepts_sampler_names() -> None:
    assert BanditConfig(sampler="beta").sampler is VirtualSampler.BETA  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"successes": (1,), "failures": ()}, "one failure count per arm: 1 successes, 0 failures"),
        ({"successes": (-1,), "failures": (0,)}, r"BanditState\.successes must hold non-negative"),
        ({"successes": (0.5,), "failures": (0,)}, r"BanditState\.successes must hold"),
        ({"annotation_attempts": 1, "annotation_successes": 2}, r"successes \(2\) exceeds"),
    ],
)
def test_state_validation(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        BanditState(**kwargs)  # type: ignore[arg-type]


def test_state_json_round_trip() -> None:
    state = BanditState((4, 1, 0), (2, 0, 7), annotation_attempts=9, annotation_successes=3)
    text = json.dumps(state.to_dict())
    assert BanditState.from_dict(json.loads(text)) == state
    with pytest.raises(ValueError, match=r"missing \['failures'\], unknown \['extra'\]"):
        BanditState.from_dict(
            {**{k: v for k, v in state.to_dict().items() if k != "failures"}, "extra": 1}
        )


# -- speed ---------------------------------------------------------------------------------


def test_decision_latency_smoke() -> None:
    """One paper-sized decision (20 arms, k=1000, T=1000) stays interactive."""
    gen = rng(0)
    state = BanditState(tuple(gen.integers(0, 30, 20)), tuple(gen.integers(0, 30, 20)), 25, 12)
    n_remaining = math.ceil(1000 * float(state.posterior_means().max()))
    decide(state, n_remaining, rng(1))  # warm the tables
    start = time.perf_counter()
    decision = decide(state, n_remaining, rng(2))
    elapsed = time.perf_counter() - start
    assert decision.simulated_steps == 1000
    assert elapsed < 2.0, f"one decision took {elapsed:.2f} s"


def test_virtual_runs_do_not_depend_on_the_thread_count() -> None:
    import numba

    import demoforge.generate.bandit.virtual_runs  # noqa: F401 - picks numba's threading layer first

    state = BanditState((3, 9, 0), (5, 2, 4))
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = estimate_values(state, 80, rng(5), FAST)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = estimate_values(state, 80, rng(5), FAST)
    finally:
        numba.set_num_threads(threads)
    assert one == many  # each virtual run's random numbers come from its own counter


def _decide_in_child() -> None:
    decide(BanditState((2, 1), (1, 2)), 20, rng(1), FAST)


def test_a_process_can_fork_after_a_decision() -> None:
    import multiprocessing

    decide(BanditState((2, 1), (1, 2)), 20, rng(0), FAST)  # starts the kernel's threads
    child = multiprocessing.get_context("fork").Process(target=_decide_in_child)
    child.start()
    child.join(120)
    assert child.exitcode == 0
