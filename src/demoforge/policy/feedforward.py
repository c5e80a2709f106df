"""The feed-forward agent: the run's best annotation retargeted to each scene, run open loop.

For a new scene, the best annotation of a generation run (the arm with the highest
posterior mean in the run's ``stats.json``, read by
:meth:`~demoforge.generate.store.RunFolder.best_annotation`) is retargeted (by default with
:class:`~demoforge.retarget.geometric.GeometricRetargeter`, the annotation's rules applied
geometrically; or, as the paper's feed-forward agent, by the LLM's G with one call per
scene), checked, and the source demo is warped through the new key poses
(:func:`~demoforge.retarget.plan.plan_scene`): the goal trajectory is executed step by
step, and its last goal is held once it runs out.

The plan also warps the source demo's *end-effector* trajectory through the same key
poses: where the plan expects the EE to be at each step; with the source demo's gripper
widths, what the plan expects the robot's own state to be (the ensemble asks the policy
what it would do there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Demo, Observation
from demoforge.core.annotation import Annotation, AnnotationError
from demoforge.envs.base import Workspace
from demoforge.geometry.warp import warp_trajectory_segments
from demoforge.llm.errors import LLMResponseError
from demoforge.policy.agent import Agent
from demoforge.retarget.base import Retargeter, RetargetError
from demoforge.retarget.geometric import GeometricRetargeter
from demoforge.retarget.plan import plan_scene

PLAN_FAILURES = (RetargetError, AnnotationError, LLMResponseError)
"""Why a scene gets no plan: the annotation does not place there, or G answered nonsense.

Not an unreachable LLM server or a refused key: those end an evaluation."""


@dataclass(frozen=True, eq=False)
class FeedForwardPlan:
    """Goals ``(T, 8)`` to execute and the EE poses ``(T, 7)`` the plan expects at each step.

    ``widths`` ``(T,)`` [m]: the finger opening the plan expects at each step (the source
    demo's; ``None`` where unknown).
    """

    goals: NDArray[np.float64]
    eef: NDArray[np.float64]
    widths: NDArray[np.float64] | None = None

    def __len__(self) -> int:
        return len(self.goals)


def plan_feedforward(
    annotation: Annotation,
    demo: Demo,
    first: Observation,
    workspace: Workspace,
    retargeter: Retargeter | None = None,
) -> FeedForwardPlan:
    """The open-loop plan for the scene whose first observation is ``first``.

    ``retargeter`` places the key poses (default: the geometric rules). Raises one of
    :data:`PLAN_FAILURES` when the annotation cannot be placed in this scene.
    """
    planned = plan_scene(annotation, demo, first, retargeter or GeometricRetargeter(), workspace)
    eef = warp_trajectory_segments(demo.eef_poses, planned.timesteps, planned.key_poses).poses
    widths = np.array(demo.gripper_widths) if len(demo.gripper_widths) == len(eef) else None
    return FeedForwardPlan(np.array(planned.actions), np.asarray(eef), widths)


class FeedForwardAgent(Agent):
    """Executes the plan of :func:`plan_feedforward` open loop, holding its last goal.

    ``retargeter`` places the key poses in each scene (default: the geometric rules).
    """

    name = "ff"

    def __init__(
        self,
        annotation: Annotation,
        source: Demo,
        workspace: Workspace,
        retargeter: Retargeter | None = None,
    ) -> None:
        self.annotation, self.source, self.workspace = annotation, source, workspace
        self.retargeter = retargeter or GeometricRetargeter()
        self.plan: FeedForwardPlan | None = None
        self.t = 0

    def reset(self, first: Observation) -> None:
        """Plan the episode (raises one of :data:`PLAN_FAILURES` when it cannot)."""
        self.plan = None
        self.plan = plan_feedforward(
            self.annotation, self.source, first, self.workspace, self.retargeter
        )
        self.t = 0

    def act(self, obs: Observation) -> NDArray[np.float64]:
        """The plan's next goal (its last one once it has run out)."""
        if self.plan is None:
            raise RuntimeError("call reset() before act()")
        goal = self.plan.goals[min(self.t, len(self.plan) - 1)]
        self.t += 1
        return goal.copy()

    def episode_log(self) -> dict[str, Any]:
        """Which annotation ran, how it was retargeted, and how long its plan was."""
        return {
            "annotation": self.annotation.annotation_id,
            "retarget": self.retargeter.name,
            "plan_steps": len(self.plan) if self.plan is not None else 0,
        }
