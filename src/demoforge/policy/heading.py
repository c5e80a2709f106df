"""Where the policy is heading against where the plan goes: the ensemble's test (pure numpy).

The IL policy predicts a chunk of ``K`` absolute goals ``(K, 8)`` (position [m], quaternion
``xyzw``, gripper command: -1 open, +1 closed). Its *heading* is where that chunk says the
hand is going:

- its next *grasp*, when the chunk commits to closing the fingers (a command that starts
  open and passes ``+GRIPPER_COMMIT``): the position where the command crosses 0;
- otherwise the chunk's last goal.

The heading is judged against the plan's goals ``(T, 8)`` from plan index ``i``:

- a grasp agrees when it lies within ``grasp_distance`` of one of the plan's own grasps (the
  goals where its command turns closed) at indices ``i - lookback .. i + lookahead``; with
  no plan grasp there, it disagrees. With ``approach`` set, a grasp is judged only on a
  plan grasp's final approach, against the plan grasps at ``i - lookback .. i + approach``,
  and tells nothing elsewhere: on its way between two blocks the hand is where the plan
  puts it, on a route of the plan's, and there a policy trained on other routes was
  measured to place grasps 5 to 20 cm from any block;
- a chunk end, while both the plan's current command and the chunk's first are open (the
  hand is on its way to a grasp, or away from one), agrees when it lies within
  ``heading_distance`` of one of the plan's goals ``i .. i + lookahead`` (no
  ``heading_distance``: chunk ends tell nothing);
- a chunk end while either holds the fingers closed tells nothing (:attr:`Verdict.UNKNOWN`):
  there the policy, trained without the plan's idle steps, is far ahead along a carrying
  route of its own, measured 5 to 10 cm off the plan's in scenes where the plan succeeds.

So ordinary timing (the policy ahead of the plan along the same route) is agreement, and a
policy that means to grasp, or to go, somewhere the plan will not, is disagreement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

GRIPPER_COMMIT = 0.5
"""A chunk commits to a grasp when its gripper command, open at first, passes this."""


@dataclass(frozen=True)
class HeadingConfig:
    """The distances and plan windows of the heading test, validated at construction.

    Attributes:
        grasp_distance: the policy's next grasp agrees with a plan grasp this close [m].
        heading_distance: a chunk end agrees with a plan goal this close [m]; ``None``: chunk
            ends are not judged.
        lookahead: plan goals past the current index the heading is compared with [steps].
        lookback: plan grasps before the current index a policy grasp may match [steps]
            (the policy may also lag the plan).
        approach: grasps are judged only this many steps or fewer before a plan grasp
            [steps]; ``None``: wherever a plan grasp lies within the lookahead.
    """

    grasp_distance: float = 0.025
    heading_distance: float | None = 0.04
    lookahead: int = 60
    lookback: int = 20
    approach: int | None = None

    def __post_init__(self) -> None:
        require_distance(self, "grasp_distance")
        require_distance(self, "heading_distance", optional=True)
        for name in ("lookahead", "lookback"):
            require_steps(self, name)
        require_steps(self, "approach", optional=True)


def require_distance(owner: object, name: str, *, optional: bool = False) -> None:
    """``owner.name`` is a finite distance above 0 [m] (or ``None``, where ``optional``)."""
    value = getattr(owner, name)
    if value is None and optional:
        return
    if isinstance(value, bool) or not (
        isinstance(value, int | float) and math.isfinite(value) and value > 0
    ):
        raise ValueError(f"{type(owner).__name__}.{name} must be positive [m], got {value!r}")


def require_steps(owner: object, name: str, least: int = 0, *, optional: bool = False) -> None:
    """``owner.name`` is an integer of at least ``least`` (or ``None``, where ``optional``)."""
    value = getattr(owner, name)
    if value is None and optional:
        return
    if isinstance(value, bool) or not (isinstance(value, int) and value >= least):
        kind = "a positive integer" if least else "a non-negative integer"
        raise ValueError(f"{type(owner).__name__}.{name} must be {kind}, got {value!r}")


@dataclass(frozen=True)
class Heading:
    """Where a chunk is going: ``position`` [m] ``(3,)``; ``grasp``: the fingers close there.

    ``holding``: the chunk's first command is closed (the policy grasps, or carries, now).
    """

    position: NDArray[np.float64]
    grasp: bool
    holding: bool = False


def chunk_heading(chunk: ArrayLike) -> Heading:
    """The heading of a chunk of absolute goals ``(K, 8)`` (see the module doc)."""
    c = np.asarray(chunk, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 8 or len(c) == 0:
        raise ValueError(f"a chunk must be (K, 8) absolute goals, got {c.shape}")
    gripper = c[:, 7]
    if gripper[0] <= 0 and np.any(gripper > GRIPPER_COMMIT):
        closing = int(np.flatnonzero(gripper > 0)[0])
        return Heading(c[closing, :3].copy(), True)
    return Heading(c[-1, :3].copy(), False, bool(gripper[0] > 0))


def plan_grasps(goals: ArrayLike) -> NDArray[np.intp]:
    """The plan indices whose gripper command turns closed (from open, or closed at 0)."""
    closed = np.asarray(goals, dtype=np.float64)[:, 7] > 0
    turns = np.flatnonzero(closed[1:] & ~closed[:-1]) + 1
    return np.concatenate([[0], turns]) if len(closed) and closed[0] else turns


class Verdict(StrEnum):
    """What the heading test says of one step."""

    AGREE = "agree"
    DISAGREE = "disagree"
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class Judgement:
    """A step's verdict and the distance that decided it [m] (``inf``: nothing to match)."""

    verdict: Verdict
    distance: float


def judge(
    heading: Heading,
    goals: ArrayLike,
    index: int,
    config: HeadingConfig,
    grasps: NDArray[np.intp] | None = None,
) -> Judgement:
    """Whether the plan from ``index`` goes where ``heading`` does (see the module doc).

    ``goals`` is the plan ``(T, 8)``, ``index`` its current index (at most ``T - 1``);
    ``grasps`` its :func:`plan_grasps`, when already known.
    """
    g = np.asarray(goals, dtype=np.float64)
    if not 0 <= index < len(g):
        raise ValueError(f"plan index {index} is outside the plan's {len(g)} goals")
    if heading.grasp:
        grasps = plan_grasps(g) if grasps is None else grasps
        ahead = config.lookahead if config.approach is None else config.approach
        near = grasps[(grasps >= index - config.lookback) & (grasps <= index + ahead)]
        if config.approach is not None and len(near) == 0:
            return Judgement(Verdict.UNKNOWN, math.nan)
        distance = _nearest(g[near, :3], heading.position)
        agree = distance <= config.grasp_distance
    elif config.heading_distance is not None and g[index, 7] <= 0 and not heading.holding:
        distance = _nearest(g[index : index + config.lookahead + 1, :3], heading.position)
        agree = distance <= config.heading_distance
    else:
        return Judgement(Verdict.UNKNOWN, math.nan)
    return Judgement(Verdict.AGREE if agree else Verdict.DISAGREE, distance)


def _nearest(points: NDArray[np.float64], position: NDArray[np.float64]) -> float:
    if len(points) == 0:
        return math.inf
    return float(np.linalg.norm(points - position, axis=1).min())


def first_rejoin(
    goals: ArrayLike,
    candidates: range,
    il_goal: ArrayLike,
    heading: Heading,
    config: HeadingConfig,
    attach_distance: float,
    confirm_grasp: bool = False,
) -> int | None:
    """The first plan index of ``candidates`` the agent may rejoin the plan at, or ``None``.

    Index ``t`` qualifies when (1) its goal is within ``attach_distance`` [m] of the policy's
    own goal ``il_goal`` ``(8,)`` with the same gripper state (attaching there is what the
    policy would do now: the paper's ``sim(a_att_t, a_IL) > τ``), and (2) the plan from ``t``
    goes where the policy heads: a grasp within ``grasp_distance`` of a plan grasp, a chunk
    end within ``attach_distance`` of a goal ``t .. t + lookahead``, whatever the fingers do
    (the paper's ``sim(a_rec_t, a_IL) > τ``). The paper's "first point that satisfies" them.
    Rejoining is held to the tighter distance: a plan rejoined where it still goes a little
    astray (a block that walked 3 cm) fails again. With ``confirm_grasp``, a plan grasp at
    ``t .. t + lookahead`` must be confirmed by the policy's own: a heading that is no grasp
    cannot vouch for where the plan will close the fingers.
    """
    g = np.asarray(goals, dtype=np.float64)
    own = np.asarray(il_goal, dtype=np.float64).reshape(-1)
    grasps = plan_grasps(g)
    for t in candidates:
        if not 0 <= t < len(g):
            continue
        if (g[t, 7] > 0) != (own[7] > 0):
            continue
        if np.linalg.norm(g[t, :3] - own[:3]) > attach_distance:
            continue
        if heading.grasp:
            ok = judge(heading, g, t, config, grasps).verdict is Verdict.AGREE
        elif confirm_grasp and np.any((grasps >= t) & (grasps <= t + config.lookahead)):
            ok = False
        else:
            later = g[t : t + config.lookahead + 1, :3]
            ok = _nearest(later, heading.position) <= attach_distance
        if ok:
            return t
    return None
