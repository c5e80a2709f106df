"""The IL agent: the trained ACT policy in closed loop, with temporal ensembling."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Observation
from demoforge.policy.agent import Agent
from demoforge.policy.temporal import AdaptiveEnsembler, TemporalConfig, make_ensembler
from demoforge.policy.trained import TrainedPolicy


class ILAgent(Agent):
    """Queries the policy every step and executes the temporally ensembled action."""

    name = "il"

    def __init__(self, policy: TrainedPolicy, temporal: TemporalConfig | None = None) -> None:
        self.policy = policy
        self.temporal = temporal or TemporalConfig()
        self.ensembler = make_ensembler(self.temporal, policy.config.chunk_size)
        self._newest: NDArray[np.float64] | None = None  # the last chunk, normalised (K, A)

    @property
    def sees_object_poses(self) -> bool:
        """Whether the policy is given every object's pose at every step."""
        return self.policy.config.object_poses

    def reset(self, first: Observation) -> None:
        """Forget the previous episode's chunks."""
        self.ensembler.reset()
        self._newest = None

    def act(self, obs: Observation) -> NDArray[np.float64]:
        """The ensembled absolute goal for ``obs``."""
        chunk = self.policy.predict(obs)
        self._newest = chunk
        return self.policy.decode(self.ensembler.step(chunk))

    def fresh_chunk(self) -> NDArray[np.float64] | None:
        """The chunk predicted from the last observation, as absolute goals ``(K, 8)``.

        ``None`` before the first :meth:`act` of an episode.
        """
        return None if self._newest is None else self.policy.decode(self._newest)

    def query_chunk(self, obs: Observation) -> NDArray[np.float64] | None:
        """The chunk the policy predicts for ``obs`` ``(K, 8)``, absolute goals; nothing fed."""
        return self.policy.decode(self.policy.predict(obs))

    def take_control(self) -> None:
        """Drop the chunks predicted while another agent was in control.

        On the step it takes over, the agent's goal is the first of its :meth:`fresh_chunk`;
        from the next step it blends the chunks it predicts in control. The step count and
        the ensembler's log of resets go on.
        """
        self.ensembler.forget_chunks()

    def episode_log(self) -> dict[str, Any]:
        """The steps at which the adaptive ensembler dropped older chunks."""
        if isinstance(self.ensembler, AdaptiveEnsembler):
            return {"temporal_resets": list(self.ensembler.resets)}
        return {}
