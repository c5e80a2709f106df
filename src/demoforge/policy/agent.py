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
    does, may also override :meth:`fresh_chunk`, :meth:`query_chunk` and
    :meth:`take_control`.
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

    @property
    def sees_object_poses(self) -> bool:
        """Whether the agent is given every object's pose at every step (none by default).

        The ensemble reads the objects' poses after a scene's first observation only beside
        a policy that is given them.
        """
        return False

    def fresh_chunk(self) -> NDArray[np.float64] | None:
        """The goals ``(K, 8)`` the agent predicts from the last observation alone, or ``None``.

        Row 0 is its goal for the step just asked (:meth:`act`), row ``k`` the one ``k``
        steps on. For an agent that blends what it predicted at earlier steps into its action
        (temporal ensembling), the earlier predictions assume their own actions were
        executed: while another agent is in control they are stale, and this is the agent's
        view without them; the rows past 0 tell where it is heading. ``None``: the agent
        predicts no further than its last :meth:`act`, which is that view already.
        """
        return None

    def query_chunk(self, obs: Observation) -> NDArray[np.float64] | None:
        """The goals ``(K, 8)`` the agent would predict for ``obs``, changing nothing.

        A question about an observation that is not the episode's (the ensemble asks what
        the policy would do where the plan expects the robot to be): no buffer is fed, no
        step counted. ``None``: the agent cannot answer it.
        """
        return None

    def take_control(self) -> None:  # noqa: B027 - an optional hook, empty by design
        """Called when this agent gets control after running beside another one."""

    def episode_log(self) -> dict[str, Any]:
        """What the agent did this episode, JSON-ready (nothing by default)."""
        return {}
