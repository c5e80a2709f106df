"""Run a policy or a stored action sequence in a task env and record the episode as a Demo."""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Demo, Observation, Scene
from demoforge.envs.base import TaskEnv

Policy = Callable[[Observation], NDArray[np.float64]]


class EpisodeRecorder:
    """Collects observations and actions step by step, then builds the Demo."""

    def __init__(self, env: TaskEnv, first: Observation, *, images: bool) -> None:
        self.env = env
        self.images = images
        self._obs: list[Observation] = []
        self._actions: list[NDArray[np.float64]] = []
        self._next = first

    def step(self, action: NDArray[np.float64]) -> Observation:
        """Record the current observation with ``action``, apply it, return the next one."""
        obs = self._next
        if self.images and not obs.images:
            obs = Observation(
                obs.step,
                obs.eef_pose,
                obs.gripper_width,
                obs.object_poses,
                {"overview": self.env.render()},
            )
        self._obs.append(obs)
        self._actions.append(np.asarray(action, dtype=np.float64))
        self._next = self.env.step(action)
        return self._next

    def finish(self, source: str) -> Demo:
        """The recorded episode, with the env's success verdict on its final state."""
        obs = self._obs
        names = list(obs[0].object_poses)
        images = (
            {cam: np.stack([o.images[cam] for o in obs]) for cam in obs[0].images}
            if self.images
            else {}
        )
        return Demo(
            task=self.env.spec.name,
            scene=self.env.scene,
            eef_poses=np.stack([o.eef_pose.as_pos_quat() for o in obs]),
            gripper_widths=np.array([o.gripper_width for o in obs]),
            actions=np.stack(self._actions),
            object_poses={
                n: np.stack([o.object_poses[n].as_pos_quat() for o in obs]) for n in names
            },
            images=images,
            success=self.env.is_success(),
            source=source,
        )


def run_policy(
    env: TaskEnv,
    scene: Scene,
    make_policy: Callable[[Observation], Policy],
    *,
    max_steps: int | None = None,
    images: bool = True,
    source: str = "policy",
    until_done: Callable[[], bool] | None = None,
) -> Demo:
    """Run the policy built from the first observation until ``until_done()`` or the budget."""
    first = env.reset_to(scene)
    recorder = EpisodeRecorder(env, first, images=images)
    policy = make_policy(first)
    obs = first
    for _ in range(max_steps or env.spec.step_budget):
        if until_done is not None and until_done():
            break
        obs = recorder.step(policy(obs))
    return recorder.finish(source)


def execute_actions(
    env: TaskEnv,
    scene: Scene,
    actions: Iterable[NDArray[np.float64]],
    *,
    images: bool = False,
    source: str = "replay",
    first: Observation | None = None,
    until_success: bool = False,
) -> Demo:
    """Execute a fixed action sequence from ``scene``; the Demo records what happened.

    ``first``: the observation that ``env.reset_to(scene)`` (or ``env.reset``) just returned,
    when the caller has already reset the env to plan from it; it saves a second reset.
    ``until_success``: end the episode at the first step after which the task is solved, as
    an evaluation episode (and panda-gym) ends it. A block carried through a pick-place goal
    in the air has solved the task there; the rest of the plan (releasing it, so that it
    falls) is not part of the demo. Only for envs whose success check is a cheap read.
    """
    if first is None:
        first = env.reset_to(scene)
    elif first.step != 0 or env.scene is not scene:
        raise ValueError("first must be the observation of a reset to scene, at step 0")
    recorder = EpisodeRecorder(env, first, images=images)
    for action in actions:
        recorder.step(action)
        if until_success and env.is_success():
            break
    return recorder.finish(source)
