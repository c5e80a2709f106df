"""The ensemble agent's switching, on scripted plans and scripted policy chunks.

Plans run along x at y = 0, z = 0.2 m; a scripted policy predicts a chunk of goals from the
end effector's position at each step (``K`` = 10 goals, 1 cm apart unless said otherwise).
"""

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
from demoforge.retarget.base import RetargetError

from .conftest import synthetic_demo

DOWN = np.array([1.0, 0.0, 0.0, 0.0])
CM = 0.01
K = 10
OPEN, CLOSED = -1.0, 1.0
MOVING_HEADINGS = EnsembleConfig(window=5, approach=None, steadiness=None)
"""Without the steadiness test (and grasps judged anywhere), over a window of 5: for streams
whose heading moves with the hand, a policy heading off sideways or on along the line with no
grasp in view."""


def _goal(x_cm: float, gripper: float = OPEN, y_cm: float = 0.0) -> NDArray[np.float64]:
    return np.concatenate([[x_cm * CM, y_cm * CM, 0.2], DOWN, [gripper]])


def _obs(step: int, x_cm: float, y_cm: float = 0.0) -> Observation:
    position = [x_cm * CM, y_cm * CM, 0.2]
    return Observation(step, Pose.from_pos_quat(np.concatenate([position, DOWN])), 0.08, {})


Chunker = Callable[[int, Observation], NDArray[np.float64]]


class ScriptedIL(Agent):
    """Predicts the chunk ``chunker(step, obs)`` ``(K, 8)``; acts on its first goal."""

    name = "scripted"

    def __init__(self, chunker: Chunker, answers: bool = False) -> None:
        self.chunker, self.t, self.answers = chunker, 0, answers
        self.chunk: NDArray[np.float64] | None = None
        self.took_control: list[int] = []
        self.asked: list[Observation] = []

    def reset(self, first: Observation) -> None:
        self.t, self.chunk = 0, None

    def act(self, obs: Observation) -> NDArray[np.float64]:
        self.chunk = self.chunker(self.t, obs)
        self.t += 1
        return self.chunk[0].copy()

    def fresh_chunk(self) -> NDArray[np.float64] | None:
        return self.chunk

    def query_chunk(self, obs: Observation) -> NDArray[np.float64] | None:
        self.asked.append(obs)
        return self.chunker(-1, obs) if self.answers else None

    def take_control(self) -> None:
        self.took_control.append(self.t - 1)


def _x_cm(obs: Observation) -> float:
    return float(obs.eef_pose.position[0] / CM)


def moving_on(step_cm: float = 1.0, stop_cm: float = np.inf) -> ScriptedIL:
    """A policy heading along +x from the EE, ``step_cm`` a goal, as far as ``stop_cm``."""
    return ScriptedIL(
        lambda t, obs: np.stack(
            [_goal(min(_x_cm(obs) + step_cm * (k + 1), stop_cm)) for k in range(K)]
        )
    )


class ScriptedPlan(FeedForwardAgent):
    """A plan along x: goal ``t`` at ``xs_cm[t + 1]`` (fingers ``grippers[t + 1]``)."""

    def __init__(
        self,
        xs_cm: Sequence[float],
        grippers: Sequence[float] | None = None,
        fail: bool = False,
    ) -> None:
        super().__init__(None, synthetic_demo(0), task_spec("stack").workspace)  # type: ignore[arg-type]
        fingers = list(grippers) if grippers is not None else [OPEN] * len(xs_cm)
        goals = np.stack([_goal(x, f) for x, f in zip(xs_cm[1:], fingers[1:], strict=True)])
        eef = np.stack([np.concatenate([[x * CM, 0.0, 0.2], DOWN]) for x in xs_cm[:-1]])
        self.line = FeedForwardPlan(goals, eef)
        self.fail = fail

    def reset(self, first: Observation) -> None:
        if self.fail:
            raise RetargetError("new key pose 2 is outside the workspace")
        self.plan, self.t = self.line, 0


def straight(n: int = 50) -> ScriptedPlan:
    """1 cm a step along x for ``n`` steps."""
    return ScriptedPlan(list(range(n + 1)))


def run(agent: EnsembleAgent, xs_cm: Sequence[float]) -> list[NDArray[np.float64]]:
    """Step the agent with the EE at ``xs_cm`` along x, one per step."""
    agent.reset(_obs(0, xs_cm[0]))
    return [agent.act(_obs(t, x)) for t, x in enumerate(xs_cm)]


def test_agreeing_policies_follow_the_plan() -> None:
    ff = straight()
    agent = EnsembleAgent(moving_on(stop_cm=50.0), ff)  # where the plan ends
    executed = run(agent, list(range(50)))
    assert agent.switches == [] and agent.mode is Mode.FF
    assert np.allclose(executed, ff.line.goals)
    assert agent.episode_log()["il_steps"] == 0


def test_a_policy_ahead_of_the_plan_in_time_agrees() -> None:
    # The plan stands 15 steps at 10 cm (a grasp) while the policy already moves on at 2 cm
    # a goal, 20 cm ahead at its chunk's end: on the plan's own later route, so timing.
    xs = list(range(11)) + [10] * 15 + list(range(11, 60))
    agent = EnsembleAgent(moving_on(2.0, 59.0), ScriptedPlan(xs), MOVING_HEADINGS)
    run(agent, xs[:-1])
    assert agent.switches == []
    # compared with the plan's next goals only a little way ahead, the same stream switches
    short = EnsembleAgent(
        moving_on(2.0, 59.0), ScriptedPlan(xs), replace(MOVING_HEADINGS, lookahead=5)
    )
    run(short, xs[:-1])
    # (the policy's 20 cm lead is past the plan's next 5 goals from the start: window 5)
    assert [(s.step, s.reason) for s in short.switches[:1]] == [(4, Reason.DISAGREEMENT)]


def test_a_plan_standing_still_while_the_policy_moves_on_switches() -> None:
    xs = list(range(21)) + [20] * 40  # the plan stops at 20 cm for good
    il = moving_on(0.5)  # its chunk ends 5 cm on
    agent = EnsembleAgent(il, ScriptedPlan(xs), replace(MOVING_HEADINGS, window=4))
    executed = run(agent, xs[:-1])
    first = agent.switches[0]
    assert first.to is Mode.IL and first.reason is Reason.DISAGREEMENT
    # from step 20 the EE stands at the plan's last goal and the policy's heading is 5 cm
    # past it: the fourth such step hands over, and the policy's own first goal is executed
    assert (first.step, first.plan_index) == (23, 23)
    assert first.distance == pytest.approx(0.05)
    assert np.allclose(executed[23], _goal(20.5))
    assert il.took_control == [23]
    assert agent.plan is not None
    assert np.allclose(executed[:23], agent.plan.goals[:23])


def test_short_disagreement_does_not_switch() -> None:
    def chunker(t: int, obs: Observation) -> NDArray[np.float64]:
        y = 10.0 if t % 4 == 0 else 0.0  # every fourth chunk heads 10 cm off to the side
        return np.stack([_goal(_x_cm(obs) + k + 1, OPEN, y * (k + 1) / K) for k in range(K)])

    agent = EnsembleAgent(ScriptedIL(chunker), straight(), EnsembleConfig(window=2))
    run(agent, list(range(40)))
    assert agent.switches == []


def test_a_plan_run_out_unsolved_switches_to_the_policy() -> None:
    ff = straight(20)
    standing = ScriptedIL(lambda t, obs: np.stack([_goal(_x_cm(obs))] * K))  # "stay"
    agent = EnsembleAgent(standing, ff, EnsembleConfig(window=4))
    executed = run(agent, list(range(20)) + [20] * 10)
    # the policy's "stay" agrees with the plan's last goals, but from step 20 there is no plan
    # left: four steps of that, and it takes over
    assert [(s.step, s.to, s.reason) for s in agent.switches] == [(23, Mode.IL, Reason.PLAN_ENDED)]
    assert agent.switches[0].distance is None
    assert np.allclose(executed[20:23], ff.line.goals[-1])  # the last goal held till then
    assert agent.episode_log()["il_steps"] == 30 - 23


def _grasp_plan() -> ScriptedPlan:
    """Along x to 20 cm, close there for 10 steps, then carry on along x to 60 cm."""
    xs = list(range(21)) + [20] * 10 + list(range(21, 61))
    grippers = [OPEN] * 21 + [CLOSED] * (len(xs) - 21)
    return ScriptedPlan(xs, grippers)


def grasping_at(x_cm: float, y_cm: float, answers: bool = False) -> ScriptedIL:
    """Heads for (x, y) and closes there; once the EE is past it, carries on along x closed."""

    def chunker(t: int, obs: Observation) -> NDArray[np.float64]:
        here = _x_cm(obs)
        if here >= x_cm:
            return np.stack([_goal(here + 2 * (k + 1), CLOSED) for k in range(K)])
        steps = np.linspace(0.0, 1.0, K)
        return np.stack(
            [_goal(here + (x_cm - here) * s, OPEN if s < 0.9 else CLOSED, y_cm * s) for s in steps]
        )

    return ScriptedIL(chunker, answers)


def test_a_policy_grasping_where_the_plan_does_agrees_also_while_the_plan_pauses() -> None:
    # 0.5 cm off the plan's grasp, and far ahead of it (2 cm a goal) while the plan closes
    plan = _grasp_plan()
    agent = EnsembleAgent(grasping_at(20.0, 0.5), plan)
    xs = [float(x) for x in plan.line.eef[:, 0] / CM]
    run(agent, xs)
    assert agent.switches == []


def test_a_policy_grasping_elsewhere_than_the_plan_switches() -> None:
    # a block moved 4 cm: the policy means to grasp it there, the plan where it was
    plan = _grasp_plan()
    agent = EnsembleAgent(grasping_at(20.0, 4.0), plan, EnsembleConfig(window=3))
    run(agent, [float(x) for x in plan.line.eef[:30, 0] / CM])
    first = agent.switches[0]
    assert first.reason is Reason.DISAGREEMENT and first.distance == pytest.approx(0.04)
    assert first.step < 20  # before the plan would have closed on nothing


def test_grasps_are_judged_only_on_the_plans_final_approach() -> None:
    # the same moved block: judged from 5 steps before the plan's grasp (index 20) alone, the
    # third disagreeing step is 17, where judged all along it is 2
    plan = _grasp_plan()
    config = EnsembleConfig(window=3, approach=5, trust_distance=None)
    agent = EnsembleAgent(grasping_at(20.0, 4.0), plan, config)
    run(agent, [float(x) for x in plan.line.eef[:30, 0] / CM])
    assert [(s.step, s.reason) for s in agent.switches[:1]] == [(17, Reason.DISAGREEMENT)]
    anywhere = EnsembleAgent(grasping_at(20.0, 4.0), _grasp_plan(), replace(config, approach=None))
    run(anywhere, [float(x) for x in plan.line.eef[:30, 0] / CM])
    assert [(s.step, s.reason) for s in anywhere.switches[:1]] == [(2, Reason.DISAGREEMENT)]


def test_a_policy_whose_grasp_wanders_does_not_take_over() -> None:
    # 4 and 6 cm off the plan's grasp by turns: it disagrees at every step, but points at no
    # one place, so only the plan run out hands over; a steady 4 cm hands over at once
    def wandering(t: int, obs: Observation) -> NDArray[np.float64]:
        return grasping_at(20.0, 4.0 if t % 2 else 6.0).chunker(t, obs)

    plan = _grasp_plan()
    xs = [float(x) for x in plan.line.eef[:, 0] / CM] + [60.0] * 5
    config = EnsembleConfig(window=3, steadiness=0.003, trust_distance=None)
    agent = EnsembleAgent(ScriptedIL(wandering), plan, config)
    run(agent, xs)
    assert [s.reason for s in agent.switches] == [Reason.PLAN_ENDED]
    steady = EnsembleAgent(grasping_at(20.0, 4.0), _grasp_plan(), config)
    run(steady, xs[:30])
    assert [(s.step, s.reason) for s in steady.switches[:1]] == [(2, Reason.DISAGREEMENT)]


def test_a_policy_trusted_at_the_start_hands_over_when_it_means_to_grasp_elsewhere() -> None:
    # asked where it would grasp with the hand 10 steps before the plan's grasp, in the scene
    # as first seen, it answers 0.3 cm from the plan's grasp: trusted (1 cm)
    plan = _grasp_plan()
    il = grasping_at(20.0, 0.3, answers=True)
    agent = EnsembleAgent(il, plan, EnsembleConfig(window=3))
    run(agent, [float(x) for x in plan.line.eef[:60, 0] / CM])
    (asked,) = il.asked
    assert asked.step == 10 and asked.eef_pose.position[0] == pytest.approx(0.10)
    assert agent.episode_log()["trust"] == {"distance": pytest.approx(0.003), "trusted": True}
    assert agent.switches == []
    # the same policy meeting a block moved 4 cm (it grasps where the block is now)
    moved = ScriptedIL(
        lambda t, obs: grasping_at(20.0, 0.3 if t < 0 else 4.0).chunker(t, obs), answers=True
    )
    agent = EnsembleAgent(moved, _grasp_plan(), EnsembleConfig(window=3))
    run(agent, [float(x) for x in plan.line.eef[:30, 0] / CM])
    assert [(s.step, s.reason) for s in agent.switches[:1]] == [(2, Reason.DISAGREEMENT)]


def test_a_policy_that_misplaces_the_plans_first_grasp_is_not_trusted() -> None:
    # it answers 4 cm off the plan's grasp in the plan's own world: its heading does not
    # count, and only a plan run out hands over
    plan = _grasp_plan()
    agent = EnsembleAgent(grasping_at(20.0, 4.0, answers=True), plan, EnsembleConfig(window=3))
    run(agent, [float(x) for x in plan.line.eef[:, 0] / CM] + [60.0] * 5)
    assert agent.episode_log()["trust"] == {"distance": pytest.approx(0.04), "trusted": False}
    assert [(s.step, s.reason) for s in agent.switches] == [(72, Reason.PLAN_ENDED)]
    # with the check off, the same policy hands over at once
    blind = EnsembleAgent(
        grasping_at(20.0, 4.0, answers=True), _grasp_plan(),
        EnsembleConfig(window=3, trust_distance=None),
    )  # fmt: skip
    run(blind, [float(x) for x in plan.line.eef[:30, 0] / CM])
    assert [(s.step, s.reason) for s in blind.switches[:1]] == [(2, Reason.DISAGREEMENT)]


class SightedIL(ScriptedIL):
    """A scripted policy that is given every object's pose (as the state policy is)."""

    @property
    def sees_object_poses(self) -> bool:
        return True


def _obs_among(step: int, x_cm: float, objects: dict[str, tuple[float, float]]) -> Observation:
    """The EE at ``x_cm`` along x, and objects at ``(x, y)`` [cm] at its height."""
    poses = {k: Pose.from_pos_quat([x * CM, y * CM, 0.2, 0, 0, 0, 1]) for k, (x, y) in
             objects.items()}  # fmt: skip
    return replace(_obs(step, x_cm), object_poses=poses)


def run_among(
    agent: EnsembleAgent, steps: int, objects: Callable[[int], dict[str, tuple[float, float]]]
) -> None:
    """Step the agent with the EE at ``t`` cm along x and the objects at ``objects(t)``."""
    agent.reset(_obs_among(0, 0.0, objects(0)))
    for t in range(steps):
        agent.act(_obs_among(t, float(t), objects(t)))


def walking(t: int) -> dict[str, tuple[float, float]]:
    """A block far ahead of the hand walks 1 mm a step sideways; another stands still."""
    return {"walker": (40.0, 0.1 * t), "still": (45.0, 5.0)}


def test_an_object_moved_from_where_the_plan_put_it_hands_over_at_once() -> None:
    # trusted (a policy that cannot be asked is taken at its word); the walker is 6 mm from
    # where the first observation put it at step 6, 7 mm at step 7: past the 6.5 mm
    il = SightedIL(_along_x)
    agent = EnsembleAgent(il, straight(), EnsembleConfig(moved_distance=0.0065))
    run_among(agent, 20, walking)
    ((step, to, index, distance, reason),) = [
        (s.step, s.to, s.plan_index, s.distance, s.reason) for s in agent.switches
    ]
    assert (step, to, index, reason) == (7, Mode.IL, 7, Reason.OBJECT_MOVED)
    assert distance == pytest.approx(0.007)
    assert il.took_control == [7]
    # a policy given no object poses: the ensemble reads none after the first observation
    blind = EnsembleAgent(ScriptedIL(_along_x), straight(), EnsembleConfig(moved_distance=0.006))
    run_among(blind, 20, walking)
    assert blind.switches == []
    # and with the test off, the same stream stays on the plan
    off = EnsembleAgent(SightedIL(_along_x), straight(), EnsembleConfig(moved_distance=None))
    run_among(off, 20, walking)
    assert off.switches == []


def test_an_object_the_hand_has_come_near_is_the_robots_to_move() -> None:
    # a block 4 cm beside the plan's line at 10 cm: the hand passes 4.5 cm from it at step 6,
    # 6 cm near: from then on it is the robot's, and its move at step 12 never counts
    def pushed(t: int) -> dict[str, tuple[float, float]]:
        return {"block": (10.0, 4.0 if t < 12 else 7.0)}

    agent = EnsembleAgent(SightedIL(_along_x), straight(), EnsembleConfig(moved_distance=0.006))
    run_among(agent, 40, pushed)
    assert agent.switches == []
    # 2 cm near, the hand never comes near it, and its move counts
    far = EnsembleAgent(
        SightedIL(_along_x), straight(), EnsembleConfig(moved_distance=0.006, near_distance=0.02)
    )
    run_among(far, 40, pushed)
    assert [(s.step, s.reason) for s in far.switches] == [(12, Reason.OBJECT_MOVED)]


def test_with_heading_needs_motion_a_still_world_keeps_the_plan() -> None:
    # trusted, the policy means to grasp 4 cm off the plan's grasp: with nothing moved the
    # plan's world is its own, and the heading does not count ...
    plan = _grasp_plan()
    config = EnsembleConfig(window=3, moved_distance=0.006, heading_needs_motion=True)
    still = EnsembleAgent(SightedIL(grasping_at(20.0, 4.0).chunker), plan, config)
    run_among(still, 30, lambda t: {"block": (20.0, 0.0)})
    assert still.switches == []
    # ... but once an object has moved (here the one the hand reaches, whose moves are the
    # robot's and hand over nothing themselves) it does
    moved = EnsembleAgent(SightedIL(grasping_at(20.0, 4.0).chunker), _grasp_plan(), config)
    run_among(moved, 30, lambda t: {"block": (20.0, 0.0 if t < 15 else 1.0)})
    assert [(s.step, s.reason) for s in moved.switches] == [(17, Reason.DISAGREEMENT)]
    # without the setting it hands over on the third disagreeing step, as ever
    plain = EnsembleAgent(
        SightedIL(grasping_at(20.0, 4.0).chunker),
        _grasp_plan(),
        replace(config, heading_needs_motion=False),
    )
    run_among(plain, 30, lambda t: {"block": (20.0, 0.0)})
    assert [(s.step, s.reason) for s in plain.switches] == [(2, Reason.DISAGREEMENT)]


def test_an_untrusted_policy_is_not_handed_a_moved_world() -> None:
    # it misplaces the plan's first grasp by 4 cm when asked: the plan goes on
    plan = _grasp_plan()
    il = SightedIL(grasping_at(20.0, 4.0).chunker, answers=True)
    agent = EnsembleAgent(il, plan, EnsembleConfig(window=3, moved_distance=0.006))
    run_among(agent, 30, walking)
    assert agent.episode_log()["trust"]["trusted"] is False
    assert agent.switches == []


def _leave_at_5_then(after: Chunker) -> ScriptedIL:
    """Heads 10 cm off to the side on steps 0-4 (window 5: IL takes over at step 4); then."""

    def chunker(t: int, obs: Observation) -> NDArray[np.float64]:
        if t < 5:
            return np.stack([_goal(_x_cm(obs), OPEN, 10.0 * (k + 1) / K) for k in range(K)])
        return after(t, obs)

    return ScriptedIL(chunker)


def _along_x(t: int, obs: Observation) -> NDArray[np.float64]:
    return np.stack([_goal(_x_cm(obs) + k + 1) for k in range(K)])


def test_rejoin_takes_the_first_qualifying_point_near_the_plans_index() -> None:
    # The plan goes out along x to 30 cm on whole centimetres, back, and out again on half
    # ones. IL took over at step 4 (plan index 4); when the cooldown ends the EE is at
    # 11.5 cm heading along +x (its goal at 12.5 cm). Index 10 (goal at 11 cm, 1.5 cm off)
    # is the first that qualifies; later ones fit better (index 11, 0.5 cm; on the way back
    # and out again, goals at 12.5 cm exactly), and are not taken.
    xs = list(range(31)) + [29.5 - i for i in range(30)] + [0.5 + i for i in range(30)]
    config = replace(
        MOVING_HEADINGS, window=5, rejoin=True, rejoin_horizon=100, rejoin_distance=0.02
    )
    agent = EnsembleAgent(_leave_at_5_then(_along_x), ScriptedPlan(xs), config)
    run(agent, list(range(5)) + [11.5] * 10)
    to_il, back = agent.switches[:2]
    assert (to_il.step, to_il.to, to_il.plan_index) == (4, Mode.IL, 4)
    assert (back.step, back.to, back.reason) == (9, Mode.FF, Reason.REJOIN)  # the cooldown
    assert back.plan_index == 10
    assert back.distance == pytest.approx(0.015)


def test_by_default_the_policy_keeps_control_once_it_has_it() -> None:
    # the stream above, whose index 10 qualifies for a rejoin from step 9 on: without
    # ``rejoin`` the policy's goals are executed to the end
    xs = list(range(31)) + [29.5 - i for i in range(30)] + [0.5 + i for i in range(30)]
    config = replace(MOVING_HEADINGS, window=5, rejoin_horizon=100, rejoin_distance=0.02)
    agent = EnsembleAgent(_leave_at_5_then(_along_x), ScriptedPlan(xs), config)
    executed = run(agent, list(range(5)) + [11.5] * 10)
    assert [(s.step, s.to) for s in agent.switches] == [(4, Mode.IL)]
    assert np.allclose(executed[5:], _goal(12.5))  # the policy's own goal, 1 cm on
    assert agent.episode_log()["il_steps"] == 11


def test_rejoin_never_jumps_past_the_horizon() -> None:
    # The policy is 20 cm on from where control left the plan (4 cm): the points it fits
    # (goals near 25.5 cm) lie past the plan's clock plus the horizon until step 19.
    config = replace(MOVING_HEADINGS, window=5, rejoin=True, rejoin_horizon=4, rejoin_distance=0.02)
    agent = EnsembleAgent(_leave_at_5_then(_along_x), straight(), config)
    run(agent, list(range(5)) + [24.5] * 20)
    back = agent.switches[1]
    # the plan's clock at step s is 4 + (s - 4); the first fitting goal is 23 (at 24 cm, 1.5 cm
    # behind the policy's goal at 25.5 cm): needs s + 4 >= 23
    assert (back.step, back.plan_index) == (19, 23)
    far = EnsembleAgent(_leave_at_5_then(_along_x), straight(), replace(config, rejoin_horizon=20))
    run(far, list(range(5)) + [24.5] * 20)
    assert far.switches[1].step == 9  # a wider horizon reaches it as the cooldown ends


def test_no_point_the_policy_heads_for_stays_on_il() -> None:
    up = ScriptedIL(lambda t, obs: np.stack([_goal(_x_cm(obs), OPEN, 3.0 * (k + 1))
                                             for k in range(K)]))  # fmt: skip
    config = replace(MOVING_HEADINGS, window=2, rejoin=True, cooldown=1)
    agent = EnsembleAgent(up, straight(), config)
    run(agent, [0] * 20)
    assert [s.to for s in agent.switches] == [Mode.IL]
    assert agent.mode is Mode.IL


def test_a_rejoin_needs_the_policys_gripper_state() -> None:
    # back on the line heading along +x, but with the fingers closed: the open plan is not it
    closed = _leave_at_5_then(
        lambda t, obs: np.stack([_goal(_x_cm(obs) + k + 1, CLOSED) for k in range(K)])
    )
    agent = EnsembleAgent(closed, straight(), replace(MOVING_HEADINGS, window=5, rejoin=True))
    run(agent, list(range(5)) + [12.0] * 10)
    assert [s.to for s in agent.switches] == [Mode.IL]


def test_a_policy_without_a_chunk_is_judged_by_its_action() -> None:
    class OneGoal(Agent):
        name = "one-goal"

        def reset(self, first: Observation) -> None:
            pass

        def act(self, obs: Observation) -> NDArray[np.float64]:
            return _goal(_x_cm(obs), OPEN, 10.0)  # 10 cm off to the side

    agent = EnsembleAgent(OneGoal(), straight(), replace(MOVING_HEADINGS, window=3))
    run(agent, list(range(10)))
    assert [(s.step, s.reason) for s in agent.switches] == [(2, Reason.DISAGREEMENT)]


def test_a_scene_without_a_plan_runs_on_il() -> None:
    il = ScriptedIL(lambda t, obs: np.stack([_goal(30.0)] * K))
    agent = EnsembleAgent(il, ScriptedPlan([0, 1], fail=True))
    agent.reset(_obs(0, 0))
    assert np.allclose(agent.act(_obs(0, 0)), _goal(30.0))
    log = agent.episode_log()
    assert "outside the workspace" in log["plan_error"] and log["il_steps"] == 1


def test_the_episode_log_is_json_ready() -> None:
    import json

    agent = EnsembleAgent(moving_on(stop_cm=20.0), straight(20), EnsembleConfig(window=2))
    run(agent, list(range(20)) + [20] * 5)
    log = json.loads(json.dumps(agent.episode_log(), allow_nan=False))
    assert log["switches"] == [
        {"step": 21, "to": "il", "plan_index": 20, "distance": None, "reason": "plan ended"}
    ]
    assert (log["il_steps"], log["ff_steps"]) == (4, 21)


def test_ensemble_config_validation() -> None:
    with pytest.raises(ValueError, match=r"grasp_distance must be positive \[m\], got 0"):
        EnsembleConfig(grasp_distance=0)
    with pytest.raises(ValueError, match=r"heading_distance must be positive \[m\], got nan"):
        EnsembleConfig(heading_distance=float("nan"))
    with pytest.raises(ValueError, match=r"rejoin_distance must be positive \[m\], got -0.01"):
        EnsembleConfig(rejoin_distance=-0.01)
    with pytest.raises(ValueError, match=r"rejoin must be True or False, got 1"):
        EnsembleConfig(rejoin=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="window must be a positive integer, got 0"):
        EnsembleConfig(window=0)
    with pytest.raises(ValueError, match="lookahead must be a non-negative integer, got -1"):
        EnsembleConfig(lookahead=-1)
    with pytest.raises(ValueError, match="cooldown must be a positive integer, got True"):
        EnsembleConfig(cooldown=True)
    with pytest.raises(ValueError, match=r"trust_distance must be positive \[m\], got 0"):
        EnsembleConfig(trust_distance=0)
    assert EnsembleConfig(trust_distance=None).trust_distance is None
    with pytest.raises(ValueError, match=r"moved_distance must be positive \[m\], got 0"):
        EnsembleConfig(moved_distance=0)
    with pytest.raises(ValueError, match=r"near_distance must be positive \[m\], got None"):
        EnsembleConfig(near_distance=None)  # type: ignore[arg-type]
