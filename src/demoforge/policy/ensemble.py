"""The ensemble agent (paper §III-E): the feed-forward plan, corrected by the IL policy.

The agent starts on the feed-forward (FF) plan. Every step it also asks the IL agent for the
chunk of goals it predicts from this observation alone (:meth:`Agent.fresh_chunk`) and
judges where that chunk is heading against where the plan goes
(:mod:`demoforge.policy.heading`): the policy's next grasp against the plan's grasps, or,
with none in the chunk and the plan's fingers open, the chunk's end against the plan's next
goals. With ``approach`` set, grasps are judged only on the plan's final approach to one,
and with ``steadiness`` set, the disagreeing headings of a handover's window must point at
one place: the policy's view of the plan's own states, off the routes it was trained on, was
measured to wander there. A plan that has run out while the task is unsolved disagrees by
definition. When ``window`` judged steps in a row disagree (a step that tells nothing
neither counts nor breaks the run), the plan has gone wrong: the IL agent takes over.
Beside a policy that is given every object's pose (the state policy), the agent also
watches the plan's world: once an object the hand has not yet come within ``near_distance``
of lies farther than ``moved_distance`` (horizontally) from where the scene's first
observation put it, the key poses placed there are stale and the IL agent takes over at
once, before the plan's hand descends on a block that is no longer there (a block that
walked, or was moved). Forced handovers measured a handover to be worth most early
(benchmarks/results/forced-handover.md); the heading test alone sees a walked block only
on the plan's final approach to it. With ``heading_needs_motion``, the heading test counts
only once some object has moved that far: until then the world is the plan's own, and a
policy that heads elsewhere is the one that is wrong (a weak policy that passed the trust
check was measured to hand good plans over to itself on pick-place).
With ``rejoin`` on, while on IL each step looks for the first plan index, from where control
left the plan up to ``rejoin_horizon`` steps past where the plan's own clock would be now,
whose goal is within ``rejoin_distance`` of the policy's goal (same gripper state) and from
where the plan goes where the policy heads (:func:`~demoforge.policy.heading.first_rejoin`);
the plan resumes there. At least ``cooldown`` steps separate two switches. By default the
policy keeps control once it has it: the plan's later key poses were placed in the world the
policy has just shown to be gone (a block that walked, or was moved), and the tuning measured
rejoining to cost on stack-walking and to gain nothing on disturbed stack. A scene the plan
cannot be made for is run on IL alone.

Whether to trust the policy's heading at all is asked once an episode, at its start: where
would the policy make the plan's first grasp if the hand were where the plan puts it
``trust_lead`` steps before it, in the scene as first observed (the plan's own world, right
by construction; :meth:`Agent.query_chunk`)? A policy that answers farther than
``trust_distance`` from the plan's grasp, or not with a grasp at all, cannot place a grasp
well enough to overrule the plan: the agent then hands over only once the plan has run out.
(A policy reading images is shown the first image, the robot in it at its start.)

This replaces the paper's step-by-step similarity of the two actions (which the tuning
measured to read the policy's lead in time as disagreement, and a plan standing still as
agreement; benchmarks/results/ensemble-tuning.md).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Observation, Pose
from demoforge.policy.agent import Agent
from demoforge.policy.feedforward import PLAN_FAILURES, FeedForwardAgent, FeedForwardPlan
from demoforge.policy.heading import (
    HeadingConfig,
    Verdict,
    chunk_heading,
    first_rejoin,
    judge,
    plan_grasps,
    require_distance,
    require_steps,
)


@dataclass(frozen=True)
class EnsembleConfig:
    """Settings of the ensemble, validated at construction.

    The paper gives no values. The defaults were chosen on scenes apart from every
    evaluation's, on stack, stack-walking, disturbed stack and pick-place with the IL
    study's 25- and 200-demo policies (benchmarks/results/ensemble-tuning.md, which says
    why), and the trust distance with its policies at 25, 50, 100 and 200 demos
    (benchmarks/results/ensemble-tuning-7.md).

    Attributes:
        grasp_distance: the policy's next grasp agrees with a plan grasp this close [m].
        heading_distance: the end of the policy's chunk agrees with a plan goal this close
            [m] (while the plan's fingers are open); ``None``: chunk ends are not judged.
        window: disagreeing steps in a row that make the agent hand over to IL.
        lookahead: plan goals past the current index the policy's heading is compared with.
        lookback: plan grasps before the current index a policy grasp may match (it may lag).
        rejoin: whether the agent goes back to the plan from IL (the paper's re-attachment);
            off: the policy keeps control to the episode's end (see the module doc).
        rejoin_distance: a rejoin point's goal lies this close to the policy's goal [m].
        rejoin_horizon: how far past the plan's clock (the index where control left the plan
            plus the steps since) a rejoin point may lie [steps].
        rejoin_confirms_grasp: a rejoin point with a plan grasp in its lookahead needs the
            policy's heading to be a grasp that agrees with it.
        cooldown: steps that must pass after a switch before the next one (paper: 5).
        trust_distance: the policy's heading counts in an episode only if it places the
            plan's first grasp this close [m] (see the module doc); ``None``: always.
        trust_lead: plan steps before its first grasp the hand is put for that question.
        approach: the policy's grasps are judged only on the plan's final approach to a
            grasp, this many steps or fewer before it (:class:`HeadingConfig`); ``None``:
            wherever a plan grasp lies within the lookahead.
        steadiness: a handover also needs the window's disagreeing headings to lie within
            this of their mean [m]: a policy that sees a block where the plan does not
            points at one place, while one that is lost wanders; ``None``: no such test.
        moved_distance: an object the hand has not come near that lies this far from where
            the scene's first observation put it, horizontally [m], hands control to a
            trusted policy at once (see the module doc); ``None``: no such test. Only beside
            a policy given every object's pose (:attr:`Agent.sees_object_poses`): with one
            that sees images, no object pose is read after the first observation.
        near_distance: an object the hand's centre has come this close to [m] is the
            robot's to move from then on: its moves do not count.
        heading_needs_motion: beside a policy given every object's pose, the heading test
            counts only once an object (any, the robot's too) has moved ``moved_distance``
            from where the plan put it: until then the world is the plan's own, where its key
            poses are right by construction, and a policy heading elsewhere is wrong.
    """

    grasp_distance: float = 0.0075
    heading_distance: float | None = 0.04
    window: int = 2
    lookahead: int = 60
    lookback: int = 20
    rejoin: bool = False
    rejoin_distance: float = 0.01
    rejoin_horizon: int = 20
    rejoin_confirms_grasp: bool = False
    cooldown: int = 5
    trust_distance: float | None = 0.01
    trust_lead: int = 10
    approach: int | None = 20
    steadiness: float | None = 0.003
    moved_distance: float | None = 0.006
    near_distance: float = 0.08
    heading_needs_motion: bool = True

    def __post_init__(self) -> None:
        for name in ("grasp_distance", "rejoin_distance", "near_distance"):
            require_distance(self, name)
        for name in ("heading_distance", "trust_distance", "steadiness", "moved_distance"):
            require_distance(self, name, optional=True)
        for name in ("rejoin", "rejoin_confirms_grasp", "heading_needs_motion"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(
                    f"EnsembleConfig.{name} must be True or False, got {getattr(self, name)!r}"
                )
        for name, least in (("window", 1), ("cooldown", 1), ("lookahead", 0), ("lookback", 0),
                            ("rejoin_horizon", 0), ("trust_lead", 0)):  # fmt: skip
            require_steps(self, name, least)
        require_steps(self, "approach", optional=True)

    @property
    def heading(self) -> HeadingConfig:
        """The heading test's part of these settings."""
        return HeadingConfig(
            self.grasp_distance,
            self.heading_distance,
            self.lookahead,
            self.lookback,
            self.approach,
        )


class Mode(StrEnum):
    """Who is in control."""

    FF = "ff"
    IL = "il"


class Reason(StrEnum):
    """Why control changed: disagreement, a plan run out, a moved object, or a rejoin.

    An object moved: from where the plan placed its key poses, before the hand came near it.
    """

    DISAGREEMENT = "disagreement"
    PLAN_ENDED = "plan ended"
    OBJECT_MOVED = "object moved"
    REJOIN = "rejoin"


@dataclass(frozen=True)
class Switch:
    """One change of control at ``step``: to ``to``, at plan index ``plan_index``, and why.

    ``distance`` [m] decided it: the last disagreeing step's (``None``: nothing in the plan
    to match, or the plan had run out), how far the object had moved, or the rejoin goal's
    from the policy's goal.
    """

    step: int
    to: Mode
    plan_index: int
    distance: float | None
    reason: Reason


@dataclass(frozen=True)
class Trust:
    """The episode's trust check, and whether the policy passed it.

    ``distance`` [m]: the policy's answer's from the plan's first grasp (``None``: no grasp
    in its answer, or no question asked).
    """

    distance: float | None
    trusted: bool


class EnsembleAgent(Agent):
    """FF plan first, IL when it heads elsewhere for long; with ``rejoin``, the plan again."""

    name = "ensemble"

    def __init__(
        self, il: Agent, ff: FeedForwardAgent, config: EnsembleConfig | None = None
    ) -> None:
        self.il, self.ff = il, ff
        self.config = config or EnsembleConfig()
        self._heading = self.config.heading
        # the world is watched only through a policy's eyes: poses only if it has them
        self._watches = self.config.moved_distance is not None and il.sees_object_poses
        self._start_episode()

    def _start_episode(self) -> None:
        self.mode = Mode.FF
        self.plan: FeedForwardPlan | None = None
        self.index = 0  # next plan step to execute
        self.left_at = 0  # the step control last went to IL
        self.step_count = 0
        self.last_switch = -self.config.cooldown
        self.disagreement = 0
        # the headings of the last disagreeing steps, as many as a handover's window
        self.disagreeing: deque[NDArray[np.float64]] = deque(maxlen=self.config.window)
        self.switches: list[Switch] = []
        self.il_steps = 0
        self.plan_error: str | None = None
        self._grasps: NDArray[np.intp] | None = None
        self.trust = Trust(None, True)
        self._placed: dict[str, NDArray[np.float64]] = {}  # where the plan put each object
        self._near: set[str] = set()  # the objects the hand has come near
        self._still = False  # watched, and no object has moved from where the plan put it

    def reset(self, first: Observation) -> None:
        """Reset both agents and plan the scene (IL alone if no plan can be made)."""
        self._start_episode()
        self.il.reset(first)
        try:
            self.ff.reset(first)
        except PLAN_FAILURES as exc:
            self.plan_error = str(exc)
            self.mode = Mode.IL
            return
        self.plan = self.ff.plan
        assert self.plan is not None
        self._grasps = plan_grasps(self.plan.goals)
        self.trust = self._check_trust(self.plan, self._grasps, first)
        if self._watches:
            self._placed = {k: p.position[:2].copy() for k, p in first.object_poses.items()}
            self._still = True

    def _check_trust(
        self, plan: FeedForwardPlan, grasps: NDArray[np.intp], first: Observation
    ) -> Trust:
        """Ask the policy where it would make the plan's first grasp (see the module doc)."""
        limit = self.config.trust_distance
        if limit is None or len(grasps) == 0:
            return Trust(None, True)
        at = max(0, int(grasps[0]) - self.config.trust_lead)
        width = first.gripper_width if plan.widths is None else float(plan.widths[at])
        there = Observation(
            at, Pose.from_pos_quat(plan.eef[at]), width, first.object_poses, first.images
        )
        chunk = self.il.query_chunk(there)
        if chunk is None:
            return Trust(None, True)  # a policy that cannot be asked is taken at its word
        heading = chunk_heading(chunk)
        if not heading.grasp:
            return Trust(None, False)
        distance = judge(heading, plan.goals, at, self._heading, grasps).distance
        return Trust(distance if math.isfinite(distance) else None, distance <= limit)

    def act(self, obs: Observation) -> NDArray[np.float64]:
        """One step: judge, maybe switch, return the controlling agent's goal."""
        a_il = self.il.act(obs)  # every step, so the IL agent's temporal ensemble stays fed
        if self.plan is None:
            self.step_count += 1
            self.il_steps += 1
            return a_il
        # the policy's view from this observation alone: its blend of earlier predictions
        # assumed they were executed, and while the plan runs they were not
        chunk = self.il.fresh_chunk()
        chunk = a_il[None] if chunk is None else chunk
        if self.mode is Mode.FF:
            action = self._follow_plan(chunk, self._moved(obs))
        else:
            action = self._recover(chunk, a_il)
        self.step_count += 1
        return action

    def _can_switch(self) -> bool:
        return self.step_count - self.last_switch >= self.config.cooldown

    def _switch(self, to: Mode, distance: float, reason: Reason) -> None:
        shown = distance if math.isfinite(distance) else None
        self.switches.append(Switch(self.step_count, to, self.index, shown, reason))
        self.mode, self.last_switch, self.disagreement = to, self.step_count, 0
        self.disagreeing.clear()

    def _steady(self, ended: bool) -> bool:
        """Whether the window's disagreeing headings lie within ``steadiness`` of their mean."""
        limit = self.config.steadiness
        if ended or limit is None:
            return True
        last = np.array(self.disagreeing)
        return bool(np.linalg.norm(last - last.mean(axis=0), axis=1).max() <= limit)

    def _moved(self, obs: Observation) -> float:
        """How far an untouched object has moved from where the plan put it [m].

        The first object the hand has not come near that lies past ``moved_distance``; 0:
        none has, or none is watched.
        """
        limit = self.config.moved_distance
        if not self._placed or limit is None:
            return 0.0
        hand = obs.eef_pose.position
        for name, placed in self._placed.items():
            pose = obs.object_poses.get(name)
            if pose is None:
                continue
            moved = float(np.linalg.norm(pose.position[:2] - placed))
            if moved > limit:
                self._still = False  # no longer the plan's world, whoever moved it
            if name in self._near:
                continue
            if np.linalg.norm(pose.position - hand) <= self.config.near_distance:
                self._near.add(name)
            elif moved > limit:
                return moved
        return 0.0

    def _follow_plan(self, chunk: NDArray[np.float64], moved: float) -> NDArray[np.float64]:
        assert self.plan is not None
        ended = self.index >= len(self.plan)
        if moved and self.trust.trusted and self._can_switch():
            self._placed = {}  # its world is gone: a rejoined plan is judged by headings
            return self._hand_over(chunk, moved, Reason.OBJECT_MOVED)
        if ended:
            verdict, distance = Verdict.DISAGREE, math.inf
        elif not self.trust.trusted or (self._still and self.config.heading_needs_motion):
            verdict, distance = Verdict.UNKNOWN, math.nan
        else:
            heading = chunk_heading(chunk)
            judged = judge(heading, self.plan.goals, self.index, self._heading, self._grasps)
            verdict, distance = judged.verdict, judged.distance
            if verdict is Verdict.DISAGREE:
                self.disagreeing.append(heading.position)
        if verdict is Verdict.DISAGREE:
            self.disagreement += 1
        elif verdict is Verdict.AGREE:
            self.disagreement = 0
            self.disagreeing.clear()
        if self.disagreement >= self.config.window and self._can_switch() and self._steady(ended):
            reason = Reason.PLAN_ENDED if ended else Reason.DISAGREEMENT
            return self._hand_over(chunk, distance, reason)
        goal = self.plan.goals[min(self.index, len(self.plan) - 1)]
        self.index = min(self.index + 1, len(self.plan))  # its last goal held once run out
        return goal.copy()

    def _hand_over(
        self, chunk: NDArray[np.float64], distance: float, reason: Reason
    ) -> NDArray[np.float64]:
        self.left_at = self.step_count
        self._switch(Mode.IL, distance, reason)
        self.il.take_control()  # its stale blend goes; from now on it blends its own
        self.il_steps += 1
        return chunk[0].copy()

    def _recover(
        self, chunk: NDArray[np.float64], a_il: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        assert self.plan is not None
        start = self.index
        clock = start + self.step_count - self.left_at
        stop = min(len(self.plan), clock + self.config.rejoin_horizon + 1)
        rejoin = None
        if self.config.rejoin and self._can_switch() and stop > start:
            rejoin = first_rejoin(
                self.plan.goals,
                range(start, stop),
                a_il,
                chunk_heading(chunk),
                self._heading,
                self.config.rejoin_distance,
                self.config.rejoin_confirms_grasp,
            )
        if rejoin is None:
            self.il_steps += 1
            return a_il
        self.index = rejoin
        goal = self.plan.goals[rejoin]
        self._switch(Mode.FF, float(np.linalg.norm(goal[:3] - a_il[:3])), Reason.REJOIN)
        self.index += 1
        return goal.copy()

    def episode_log(self) -> dict[str, Any]:
        """Every switch of the episode, the steps under each agent, why there was no plan."""
        return {
            "switches": [
                {**asdict(s), "to": s.to.value, "reason": s.reason.value} for s in self.switches
            ],
            "il_steps": self.il_steps,
            "ff_steps": self.step_count - self.il_steps,
            "plan_error": self.plan_error,
            "trust": asdict(self.trust),
            **self.il.episode_log(),
        }
