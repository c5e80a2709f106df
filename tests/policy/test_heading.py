"""The heading test's pure functions: a chunk's heading, the plan's grasps, the verdicts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.typing import NDArray

from demoforge.policy.heading import (
    Heading,
    HeadingConfig,
    Verdict,
    chunk_heading,
    first_rejoin,
    judge,
    plan_grasps,
)

DOWN = [1.0, 0.0, 0.0, 0.0]
CM = 0.01


def goals(xs_cm: list[float], grippers: list[float]) -> NDArray[np.float64]:
    return np.array([[x * CM, 0.0, 0.2, *DOWN, f] for x, f in zip(xs_cm, grippers, strict=True)])


def test_a_chunk_heads_for_where_it_starts_closing() -> None:
    chunk = goals([1, 2, 3, 4, 5], [-1, -1, 0.2, 0.9, 1])
    heading = chunk_heading(chunk)
    assert heading.grasp and not heading.holding
    assert np.allclose(heading.position, [0.03, 0.0, 0.2])  # where the command passes 0


def test_an_uncommitted_close_is_no_grasp() -> None:
    # a command drifting to 0.3 at the chunk's far end (the policy unsure there) is no grasp
    heading = chunk_heading(goals([1, 2, 3, 4, 5], [-1, -1, -0.5, 0.1, 0.3]))
    assert not heading.grasp and np.allclose(heading.position, [0.05, 0.0, 0.2])


def test_a_chunk_that_starts_closed_is_holding() -> None:
    heading = chunk_heading(goals([1, 2, 3], [0.4, 1, 1]))
    assert not heading.grasp and heading.holding


def test_chunk_heading_rejects_a_bad_shape() -> None:
    with pytest.raises(ValueError, match=r"a chunk must be \(K, 8\) absolute goals, got \(3, 7\)"):
        chunk_heading(np.zeros((3, 7)))


def test_plan_grasps_are_where_the_command_turns_closed() -> None:
    plan = goals(list(range(8)), [-1, -1, 1, 1, -1, 1, 1, -1])
    assert plan_grasps(plan).tolist() == [2, 5]
    assert plan_grasps(goals([0, 1], [1, 1])).tolist() == [0]  # closed from the start


def test_judge_grasps_against_the_plans_grasps_in_its_window() -> None:
    plan = goals(list(range(40)), [-1] * 30 + [1] * 10)  # the plan grasps at index 30 (30 cm)
    config = HeadingConfig(lookahead=20, lookback=5)
    near = Heading(np.array([0.31, 0.0, 0.2]), True)
    far = Heading(np.array([0.30, 0.03, 0.2]), True)
    assert judge(near, plan, 12, config).verdict is Verdict.AGREE
    judged = judge(far, plan, 12, config)
    assert judged.verdict is Verdict.DISAGREE and judged.distance == pytest.approx(0.03)
    # the plan's grasp is 30 steps ahead of index 5: past the lookahead, nothing to match
    ahead = judge(near, plan, 5, config)
    assert ahead.verdict is Verdict.DISAGREE and ahead.distance == math.inf
    assert judge(near, plan, 34, config).verdict is Verdict.AGREE  # the policy lags 4 steps
    assert judge(near, plan, 36, config).verdict is Verdict.DISAGREE  # 6: past the lookback


def test_judge_grasps_only_on_the_final_approach_when_asked() -> None:
    plan = goals(list(range(40)), [-1] * 30 + [1] * 10)  # the plan grasps at index 30
    config = HeadingConfig(lookahead=20, lookback=5, approach=8)
    far = Heading(np.array([0.30, 0.03, 0.2]), True)
    # 18 steps before the grasp: inside the lookahead, outside the approach
    assert judge(far, plan, 12, config).verdict is Verdict.UNKNOWN
    judged = judge(far, plan, 22, config)  # 8 steps before it
    assert judged.verdict is Verdict.DISAGREE and judged.distance == pytest.approx(0.03)
    assert judge(far, plan, 34, config).verdict is Verdict.DISAGREE  # the lookback still holds
    assert judge(far, plan, 36, config).verdict is Verdict.UNKNOWN


def test_judge_tells_nothing_of_chunk_ends_without_a_heading_distance() -> None:
    plan = goals(list(range(40)), [-1] * 30 + [1] * 10)
    off_route = Heading(np.array([0.18, 0.05, 0.2]), False)
    config = HeadingConfig(heading_distance=None, lookahead=10)
    assert judge(off_route, plan, 10, config).verdict is Verdict.UNKNOWN
    with pytest.raises(ValueError, match="HeadingConfig.approach must be a non-negative integer"):
        HeadingConfig(approach=-1)


def test_judge_chunk_ends_only_while_both_hands_are_open() -> None:
    plan = goals(list(range(40)), [-1] * 30 + [1] * 10)
    config = HeadingConfig(heading_distance=0.04, lookahead=10)
    on_route = Heading(np.array([0.18, 0.0, 0.2]), False)
    off_route = Heading(np.array([0.18, 0.05, 0.2]), False)
    assert judge(on_route, plan, 10, config).verdict is Verdict.AGREE
    assert judge(off_route, plan, 10, config).verdict is Verdict.DISAGREE
    # beyond the lookahead (goals 10..20 reach 20 cm): 25 cm is 5 cm past them
    past = judge(Heading(np.array([0.25, 0.0, 0.2]), False), plan, 10, config)
    assert past.verdict is Verdict.DISAGREE and past.distance == pytest.approx(0.05)
    # the plan carries (index 32), or the policy already holds: a chunk end tells nothing
    assert judge(off_route, plan, 32, config).verdict is Verdict.UNKNOWN
    holding = Heading(np.array([0.18, 0.05, 0.2]), False, holding=True)
    assert judge(holding, plan, 10, config).verdict is Verdict.UNKNOWN


def test_judge_rejects_an_index_outside_the_plan() -> None:
    with pytest.raises(ValueError, match="plan index 5 is outside the plan's 3 goals"):
        judge(Heading(np.zeros(3), False), goals([0, 1, 2], [-1] * 3), 5, HeadingConfig())


def test_first_rejoin_is_the_first_index_meeting_both_conditions() -> None:
    plan = goals(list(range(30)), [-1] * 30)  # goal t at t cm
    own = goals([12.5], [-1])[0]  # the policy's goal: goals 11..14 lie within 2 cm of it
    config = HeadingConfig(lookahead=10)
    # heading for 23.5 cm: the plan from 11 reaches 21 cm (2.5 cm short), from 12 22 cm
    heading = Heading(np.array([0.235, 0.0, 0.2]), False)
    assert first_rejoin(plan, range(0, 30), own, heading, config, 0.02) == 12
    assert first_rejoin(plan, range(13, 30), own, heading, config, 0.02) == 13
    assert first_rejoin(plan, range(15, 30), own, heading, config, 0.02) is None  # too far
    closed = own.copy()
    closed[7] = 1.0
    assert first_rejoin(plan, range(0, 30), closed, heading, config, 0.02) is None


def test_a_rejoin_before_a_plan_grasp_can_need_the_policy_to_confirm_it() -> None:
    plan = goals(list(range(40)), [-1] * 25 + [1] * 15)  # the plan grasps at 25 cm
    own = goals([12.5], [-1])[0]
    config = HeadingConfig(lookahead=20)
    route = Heading(np.array([0.2, 0.0, 0.2]), False)  # on the plan's route, no grasp in view
    assert first_rejoin(plan, range(30), own, route, config, 0.02) == 11
    assert first_rejoin(plan, range(30), own, route, config, 0.02, confirm_grasp=True) is None
    grasp = Heading(np.array([0.255, 0.0, 0.2]), True)  # grasps where the plan does
    assert first_rejoin(plan, range(30), own, grasp, config, 0.02, confirm_grasp=True) == 11
    elsewhere = Heading(np.array([0.25, 0.04, 0.2]), True)
    assert first_rejoin(plan, range(30), own, elsewhere, config, 0.02) is None


def test_heading_config_validation() -> None:
    with pytest.raises(ValueError, match=r"HeadingConfig.grasp_distance must be positive \[m\]"):
        HeadingConfig(grasp_distance=0.0)
    with pytest.raises(ValueError, match="HeadingConfig.lookback must be a non-negative integer"):
        HeadingConfig(lookback=-2)
