"""The ensemble agent's switching logic, with a scripted IL agent and scripted plans."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
import pytest
from numpy.typing import NDArray

from demoforge.core import Observation, Pose
from demoforge.envs.registry import task_spec
from demoforge.policy.agent import Agent
from demoforge.policy.ensemble import EnsembleAgent, EnsembleConfig, Mode, Reason
from demoforge.policy.feedforward import FeedForwardAgent, FeedForwardPlan
from demoforge.policy.normalize import DeltaScale
from demoforge.policy.similarity import similarity
from demoforge.retarget.base import RetargetError

from .conftest import synthetic_demo

DOWN = np.array([1.0, 0.0, 0.0, 0.0])
SCALE = DeltaScale(np.array([0.01, 0.01, 0.01, 0.05, 0.05, 0.05, 1.0]))
CM = 0.01


def _goal(
    position: Sequence[float] | NDArray[np.float64], gripper: float = -1.0
) -> NDArray[np.float64]:
    return np.concatenate([position, DOWN, [gripper]])


def _obs(step: int, position: Sequence[float] | NDArray[np.float64]) -> Observation:
    return Observation(step, Pose.from_pos_quat(np.concatenate([position, DOWN])), 0.08, {})


def _at(x_cm: float) -> list[float]:
    return [x_cm * CM, 0.0, 0.2]


class ScriptedIL(Agent):
    """Answers with ``policy(step, obs)``."""

    name = "scripted"

    def __init__(self, policy: Callable[[int, Observation], NDArray[np.float64]]) -> None:
        self.policy, self.t = policy, 0

    def reset(self, first: Observation) -> None:
        self.t = 0

    def act(self, obs: Observation) -> NDArray[np.float64]:
        self.t += 1
        return self.policy(self.t - 1, obs)


def moving_on(step_cm: float) -> ScriptedIL:
    """A policy that asks for ``step_cm`` further along x than the EE is, every step."""
    return ScriptedIL(lambda t, obs: _goal(obs.eef_pose.position + [step_cm * CM, 0.0, 0.0]))


class ScriptedPlan(FeedForwardAgent):
    """A plan along x: goal ``t`` at ``xs_cm[t + 1]``, its expected EE at ``xs_cm[t]``."""

    def __init__(self, xs_cm: Sequence[float], fail: bool = False) -> None:
        super().__init__(None, synthetic_demo(0), task_spec("stack").workspace)  # type: ignore[arg-type]
        self.line = FeedForwardPlan(
            np.stack([_goal(_at(x)) for x in xs_cm[1:]]),
            np.stack([np.concatenate([_at(x), DOWN]) for x in xs_cm[:-1]]),
        )
        self.fail = fail

    def reset(self, first: Observation) -> None:
        if self.fail:
            raise RetargetError("new key pose 2 is outside the workspace")
        self.plan, self.t = self.line, 0


def straight(n: int = 50) -> ScriptedPlan:
    """1 cm a step along x for ``n`` steps."""
    return ScriptedPlan(list(range(n + 1)))


def run(agent: EnsembleAgent, positions_cm: Sequence[float]) -> list[NDArray[np.float64]]:
    """Step the agent with the EE at ``positions_cm`` along x, one per step."""
    agent.reset(_obs(0, _at(positions_cm[0])))
    return [agent.act(_obs(t, _at(x))) for t, x in enumerate(positions_cm)]


def test_agreeing_policies_follow_the_plan() -> None:
    ff = straight()
    agent = EnsembleAgent(moving_on(1.0), ff, SCALE, EnsembleConfig(window=3))
    executed = run(agent, list(range(50)))
    assert agent.switches == [] and agent.mode is Mode.FF
    assert np.allclose(executed, ff.line.goals)
    assert agent.episode_log()["il_steps"] == 0


def test_a_policy_ahead_of_the_plan_in_time_agrees() -> None:
    # The plan stands 4 steps at 10 cm (a grasp) while the policy already moves on at its
    # usual 1 cm a step: within the lookahead that is timing, not an error.
    xs = list(range(11)) + [10] * 4 + list(range(11, 40))
    config = EnsembleConfig(handover_tau=0.6, window=2)
    agent = EnsembleAgent(moving_on(1.0), ScriptedPlan(xs), SCALE, config)
    run(agent, xs[:-1])
    assert agent.switches == []
    # compared with the current goal alone (no lookahead), the same stream switches in the pause
    agent = EnsembleAgent(moving_on(1.0), ScriptedPlan(xs), SCALE, replace(config, lookahead=0))
    run(agent, xs[:-1])
    first = agent.switches[0]
    assert first.reason is Reason.DISAGREEMENT and 10 <= first.step <= 14


def test_the_defaults_hand_over_once_the_plan_has_run_out_not_in_a_long_stall() -> None:
    # handover_tau -0.3 (benchmarks/results/ensemble-tuning.md): a plan standing still
    # against a policy moving on (similarity about 0.47) is agreement, a plan run out is not
    stalled = list(range(11)) + [10] * 40
    agent = EnsembleAgent(moving_on(1.0), ScriptedPlan(stalled), SCALE)
    run(agent, stalled[:-1])
    assert agent.switches == []
    ended = EnsembleAgent(moving_on(1.0), straight(20), SCALE)
    run(ended, list(range(20)) + [20] * 15)
    assert [(s.step, s.reason, s.plan_index) for s in ended.switches] == [
        (29, Reason.PLAN_ENDED, 20)
    ]


def test_a_plan_standing_still_while_the_policy_moves_on_switches() -> None:
    xs = list(range(11)) + [10] * 40  # the plan stops at 10 cm for good
    # the shared gripper command keeps "stay" and "move 1 cm" at sim 0.47
    config = EnsembleConfig(handover_tau=0.6, window=4, lookahead=3, cooldown=1)
    agent = EnsembleAgent(moving_on(1.0), ScriptedPlan(xs), SCALE, config)
    executed = run(agent, xs[:-1])
    first = agent.switches[0]
    assert first.to is Mode.IL and first.reason is Reason.DISAGREEMENT
    # from step 10 the EE stands at the plan's last goal: the fourth disagreeing step hands over
    assert first.step == 13 and first.plan_index == 13
    assert np.allclose(executed[13], _goal(np.array(_at(xs[13])) + [CM, 0.0, 0.0]))


def test_a_plan_run_out_unsolved_switches_to_the_policy() -> None:
    ff = straight(20)
    agent = EnsembleAgent(moving_on(0.0), ff, SCALE, EnsembleConfig(window=4))
    executed = run(agent, list(range(20)) + [20] * 10)
    # the policy's "stay" agrees with nothing once the plan has run out (step 20): four
    # steps of that, and it takes over
    assert [(s.step, s.to, s.reason) for s in agent.switches] == [(23, Mode.IL, Reason.PLAN_ENDED)]
    assert np.allclose(executed[20:23], ff.line.goals[-1])  # the last goal held till then
    assert agent.episode_log()["il_steps"] == 30 - 23


def test_short_disagreement_does_not_switch() -> None:
    il = ScriptedIL(
        lambda t, obs: _goal(obs.eef_pose.position + ([0.0, CM, 0] if t % 3 == 0 else [CM, 0, 0]))
    )
    agent = EnsembleAgent(il, straight(), SCALE, EnsembleConfig(handover_tau=0.6, window=2))
    run(agent, list(range(30)))
    assert agent.switches == []


def test_sustained_disagreement_switches_then_rejoins_after_the_cooldown() -> None:
    def il_policy(t: int, obs: Observation) -> NDArray[np.float64]:
        step = [0.0, CM, 0.0] if 3 <= t <= 7 else [CM, 0.0, 0.0]
        return _goal(obs.eef_pose.position + step)

    config = EnsembleConfig(handover_tau=0.6, window=4, lookahead=0, cooldown=5)
    ff = straight()
    agent = EnsembleAgent(ScriptedIL(il_policy), ff, SCALE, config)
    agent.reset(_obs(0, _at(0)))
    positions = [_at(t) for t in range(7)] + [[0.07, 0.02, 0.2]] * 3 + [_at(7)] * 3
    actions = [agent.act(_obs(t, p)) for t, p in enumerate(positions)]
    # disagreement on steps 3, 4, 5, 6: the fourth makes IL take over, at plan index 6
    assert agent.switches[0].step == 6 and agent.switches[0].to is Mode.IL
    assert agent.switches[0].plan_index == 6
    assert np.allclose(actions[6], _goal(np.array(_at(6)) + [0.0, CM, 0.0]))
    # steps 8..10: IL agrees again, but the cooldown (5 steps) holds it until step 11
    assert all(s.step != t for s in agent.switches for t in (8, 9, 10))
    # step 11: back on the line at x = 7 cm; IL's +1 cm matches plan point 7 (goal x = 8 cm)
    back = agent.switches[1]
    assert (back.step, back.to, back.reason, back.plan_index) == (11, Mode.FF, Reason.REJOIN, 7)
    assert back.similarity == pytest.approx(1.0)
    assert np.allclose(actions[11], ff.line.goals[7])
    assert np.allclose(actions[12], ff.line.goals[8])
    log = agent.episode_log()
    assert [s["to"] for s in log["switches"]] == ["il", "ff"]
    assert log["il_steps"] == 11 - 6 and log["ff_steps"] == 13 - 5


def _hand_over_at_6_then(il_after: Callable[[Observation], NDArray[np.float64]]) -> ScriptedIL:
    """Disagrees (goes +y) on steps 0-5: IL takes over at step 5 (window 6); then ``il_after``."""

    def policy(t: int, obs: Observation) -> NDArray[np.float64]:
        if t < 6:
            return _goal(obs.eef_pose.position + [0.0, CM, 0.0])
        return il_after(obs)

    return ScriptedIL(policy)


def test_rejoin_takes_the_first_qualifying_point_near_the_plans_index() -> None:
    # Back on the line at 10 cm, the policy asks for 2 cm on: the plan point 1 cm ahead is
    # the first to agree beyond rejoin_tau 0.5, the one 2 cm ahead agrees best (1.0).
    il = _hand_over_at_6_then(lambda obs: _goal(obs.eef_pose.position + [2 * CM, 0.0, 0.0]))
    config = EnsembleConfig(handover_tau=0.6, window=6, lookahead=0, cooldown=5)
    agent = EnsembleAgent(il, straight(), SCALE, config)
    run(agent, list(range(6)) + [10] * 6)
    back = agent.switches[1]
    assert back.to is Mode.FF and back.step == 10  # as the cooldown ends
    assert back.plan_index == 10  # goal 10 is at 11 cm: 1 cm ahead, not the best (11)
    one_cm_on, il_delta = np.array([1, 0, 0, 0, 0, 0, -1]), np.array([2, 0, 0, 0, 0, 0, -1])
    assert back.similarity == pytest.approx(similarity(one_cm_on, il_delta))


def test_rejoin_never_jumps_past_the_horizon() -> None:
    # The policy is 20 cm ahead of where control left the plan (at 5 cm): the point it agrees
    # with (goal 26, at 27 cm) lies past the plan's clock plus the horizon until step 22.
    il = _hand_over_at_6_then(lambda obs: _goal(obs.eef_pose.position + [CM, 0.0, 0.0]))
    config = EnsembleConfig(handover_tau=0.6, window=6, lookahead=0, cooldown=5, rejoin_horizon=4)
    agent = EnsembleAgent(il, straight(), SCALE, config)
    run(agent, list(range(6)) + [26] * 20)
    back = agent.switches[1]
    # the plan's clock at step s is 5 + (s - 5): the candidate 26 needs s + 4 >= 26
    assert (back.step, back.plan_index) == (22, 26)
    far = EnsembleAgent(il, straight(), SCALE, replace(config, rejoin_horizon=20))
    run(far, list(range(6)) + [26] * 20)
    assert far.switches[1].step == 10  # a wider horizon (20) reaches it as the cooldown ends


def test_no_valid_reattach_point_stays_on_il() -> None:
    il = ScriptedIL(lambda t, obs: _goal(obs.eef_pose.position + [0.0, 0.0, CM]))  # straight up
    config = EnsembleConfig(handover_tau=0.6, window=2, cooldown=1)
    agent = EnsembleAgent(il, straight(), SCALE, config)
    run(agent, [0] * 20)
    assert [s.to for s in agent.switches] == [Mode.IL]
    assert agent.mode is Mode.IL


def test_a_scene_without_a_plan_runs_on_il() -> None:
    il = ScriptedIL(lambda t, obs: _goal([0.3, 0.0, 0.1]))
    agent = EnsembleAgent(il, ScriptedPlan([0, 1], fail=True), SCALE)
    agent.reset(_obs(0, _at(0)))
    assert np.allclose(agent.act(_obs(0, _at(0))), _goal([0.3, 0.0, 0.1]))
    log = agent.episode_log()
    assert "outside the workspace" in log["plan_error"] and log["il_steps"] == 1


def test_ensemble_config_validation() -> None:
    with pytest.raises(ValueError, match=r"handover_tau must be in \(-1, 1\), got 1.5"):
        EnsembleConfig(handover_tau=1.5)
    with pytest.raises(ValueError, match=r"handover_tau must be in \(-1, 1\), got -1"):
        EnsembleConfig(handover_tau=-1)  # a plan run out would never disagree
    with pytest.raises(ValueError, match=r"rejoin_tau must be in \(-1, 1\), got nan"):
        EnsembleConfig(rejoin_tau=float("nan"))
    with pytest.raises(ValueError, match="window must be a positive integer, got 0"):
        EnsembleConfig(window=0)
    with pytest.raises(ValueError, match="lookahead must be a non-negative integer, got -1"):
        EnsembleConfig(lookahead=-1)
