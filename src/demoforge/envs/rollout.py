"""Run a policy or a stored action sequence in a task env and record the episode as a Demo."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Protocol, cast

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Demo, Observation, Scene
from demoforge.core.camera import CameraView
from demoforge.envs.base import Redrawable, TaskEnv

Policy = Callable[[Observation], NDArray[np.float64]]
CAMERA = "overview"  # the camera a recorded episode keeps


class StagedPlan(Protocol):
    """Actions made a stage at a time, each from the observation at the stage's start.

    MimicGen's subtasks are such stages: each is moved with its object where the object is
    when the subtask starts. An implementation provides:

    - ``stages``: how many stages there are;
    - :meth:`stage`: stage ``index``'s actions ``(T_i, 8)`` from ``obs``, asked in order;
    - :meth:`preview`: all the actions as if every stage were made from the first
      observation, without using up the plan (what is checked before anything moves).
    """

    @property
    def stages(self) -> int:
        """How many stages the plan has."""
        ...

    def stage(self, index: int, obs: Observation) -> NDArray[np.float64]:
        """Stage ``index``'s actions, made from the observation at its start."""
        ...

    def preview(self, first: Observation) -> NDArray[np.float64]:
        """Every stage's actions made from ``first``."""
        ...


class EpisodeRecorder:
    """Collects observations and actions step by step, then builds the Demo.

    With ``images``, a :class:`~demoforge.envs.base.Redrawable` env keeps a pose snapshot a
    step and draws the frames when the episode is over, and only when they are kept: a failed
    episode is drawn only if ``images_of_failures``. Other envs render each step as it comes.
    """

    def __init__(
        self, env: TaskEnv, first: Observation, *, images: bool, images_of_failures: bool = True
    ) -> None:
        self.env = env
        self.images = images
        self.images_of_failures = images_of_failures
        self._redrawable = isinstance(env, Redrawable)  # a protocol check costs 7 us: once
        self._obs: list[Observation] = []
        self._snapshots: dict[int, object] = {}  # step -> the state to draw its frame from
        self._actions: list[NDArray[np.float64]] = []
        self._next = first

    def step(self, action: NDArray[np.float64]) -> Observation:
        """Record the current observation with ``action``, apply it, return the next one."""
        obs = self._next
        if self.images and CAMERA not in obs.images:
            if self._redrawable:
                self._snapshots[len(self._obs)] = cast(Redrawable, self.env).pose_snapshot()
            else:
                obs = _with_image(obs, self.env.render(CAMERA))
        self._obs.append(obs)
        self._actions.append(np.asarray(action, dtype=np.float64))
        self._next = self.env.step(action)
        return self._next

    def finish(self, source: str) -> Demo:
        """The recorded episode, with the env's success verdict on its final state."""
        obs = self._obs
        names = list(obs[0].object_poses)
        success = self.env.is_success()
        images = {}
        if self.images and (success or self.images_of_failures):
            images = {CAMERA: np.stack(self._frames())}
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
            success=success,
            source=source,
        )

    def _frames(self) -> list[NDArray[np.uint8]]:
        """One frame a step: those seen live, the others drawn now from their snapshots."""
        if not self._snapshots:
            return [o.images[CAMERA] for o in self._obs]
        env = cast(Redrawable, self.env)
        now = env.pose_snapshot()
        drawn = dict(zip(self._snapshots, draw(env, self._snapshots.values(), CAMERA), strict=True))
        env.show_snapshot(now)  # leave the world as the episode left it
        return [drawn[t] if t in drawn else o.images[CAMERA] for t, o in enumerate(self._obs)]


def draw(
    env: Redrawable, snapshots: Iterable[object], camera: str | CameraView
) -> list[NDArray[np.uint8]]:
    """The frames of ``snapshots`` from a named camera of the task or from a ``CameraView``."""
    frames = []
    for snapshot in snapshots:
        env.show_snapshot(snapshot)
        frames.append(
            env.render_view(camera) if isinstance(camera, CameraView) else env.render(camera)
        )
    return frames


def _with_image(obs: Observation, image: NDArray[np.uint8]) -> Observation:
    return Observation(
        obs.step, obs.eef_pose, obs.gripper_width, obs.object_poses, {**obs.images, CAMERA: image}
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
    images_of_failures: bool = True,
) -> Demo:
    """Execute a fixed action sequence from ``scene``; the Demo records what happened.

    ``first``: the observation that ``env.reset_to(scene)`` (or ``env.reset``) just returned,
    when the caller has already reset the env to plan from it; it saves a second reset.
    ``until_success``: end the episode at the first step after which the task is solved, as
    an evaluation episode (and panda-gym) ends it. A block carried through a pick-place goal
    in the air has solved the task there; the rest of the plan (releasing it, so that it
    falls) is not part of the demo. Only for envs whose success check is a cheap read.
    ``images_of_failures``: whether a failed episode's frames are drawn (see
    :class:`EpisodeRecorder`); generation keeps only successes and need not draw the others.
    """
    if first is None:
        first = env.reset_to(scene)
    elif first.step != 0 or env.scene is not scene:
        raise ValueError("first must be the observation of a reset to scene, at step 0")
    recorder = EpisodeRecorder(env, first, images=images, images_of_failures=images_of_failures)
    for action in actions:
        recorder.step(action)
        if until_success and env.is_success():
            break
    return recorder.finish(source)


def execute_stages(
    env: TaskEnv,
    scene: Scene,
    plan: StagedPlan,
    *,
    first: Observation,
    images: bool = False,
    source: str = "generated",
    until_success: bool = False,
    images_of_failures: bool = True,
) -> Demo:
    """Execute ``plan`` from ``scene``, each stage made from the observation at its start.

    ``first`` is the observation that ``env.reset_to(scene)`` (or ``env.reset``) just
    returned; the other arguments are :func:`execute_actions`'. An error making a stage
    propagates, the episode so far unrecorded.
    """
    if first.step != 0 or env.scene is not scene:
        raise ValueError("first must be the observation of a reset to scene, at step 0")
    recorder = EpisodeRecorder(env, first, images=images, images_of_failures=images_of_failures)
    obs = first
    for index in range(plan.stages):
        for action in plan.stage(index, obs):
            obs = recorder.step(action)
            if until_success and env.is_success():
                return recorder.finish(source)
    return recorder.finish(source)
