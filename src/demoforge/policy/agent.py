"""The agent extension point: what ``demoforge evaluate`` runs in a task env, step by step."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Observation


class Agent(ABC):
    """Chooses an absolute EE goal (8 values) for each observation of an episode.

    A subclass provides:

    - ``name``: a class attribute naming the agent (checked when the subclass is defined);
    - :meth:`reset`: start an episode from its first observation (plan, clear buffers);
    - :meth:`act`: the action for the current observation, called once per step.

    :meth:`episode_log` may report what happened in the episode (JSON-ready), e.g. the
    ensemble's switches. An agent that runs beside another one, as the ensemble's IL agent
    does, may also override :meth:`fresh_goal` and :meth:`take_control`.
    """

    name: ClassVar[str]

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        concrete = not getattr(cls.act, "__isabstractmethod__", False)
        if concrete and not isinstance(getattr(cls, "name", None), str):
            raise TypeError(f"agent {cls.__name__} must set a class attribute name: str")

    @abstractmethod
    def reset(self, first: Observation) -> None:
        """Start an episode whose first observation is ``first``."""

    @abstractmethod
    def act(self, obs: Observation) -> NDArray[np.float64]:
        """The absolute EE goal ``(8,)`` for ``obs``."""

    def fresh_goal(self) -> NDArray[np.float64] | None:
        """What the agent wants next from the last observation alone, or ``None``.

        For an agent that blends what it predicted at earlier steps into its action (temporal
        ensembling), the earlier predictions assume their own actions were executed: while
        another agent is in control they are stale, and this is the agent's view without them.
        ``None``: the last :meth:`act` is that view already.
        """
        return None

    def take_control(self) -> None:  # noqa: B027 - an optional hook, empty by design
        """Called when this agent gets control after running beside another one."""

    def episode_log(self) -> dict[str, Any]:
        """What the agent did this episode, JSON-ready (nothing by default)."""
        return {}
