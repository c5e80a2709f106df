"""A set-up file opened as the ``TaskEnv`` that ``generate --robot`` rolls out on.

:func:`open_hardware_env` connects the set-up's driver (the Franka Panda, or the simulated
STAND-IN), builds the object-pose source its ``perception`` section describes and puts
them, with the operator, behind a :class:`~demoforge.robot.hardware_env.HardwareTaskEnv`.
Everything that can be checked before the robot is touched (the objects against the task,
the reference episode) is checked first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from demoforge.core import Pose
from demoforge.envs.base import TaskSpec
from demoforge.perception.frames import RGBDEpisode
from demoforge.perception.perceive import PerceiveConfig, build_masker
from demoforge.perception.rgbd_folder import read_rgbd_folder
from demoforge.perception.track import TrackerConfig
from demoforge.robot.errors import RobotConfigError
from demoforge.robot.hardware_env import HardwareTaskConfig, HardwareTaskEnv
from demoforge.robot.object_poses import PerceivedPoses
from demoforge.robot.operator import Operator
from demoforge.robot.protocol import Robot
from demoforge.robot.setup import DriverKind, HardwareSetup, PerceptionSetup, connect


@dataclass(frozen=True)
class ObjectPlan:
    """Which task objects perception looks for (name -> detector prompt) and which are fixed."""

    prompts: dict[str, str]
    fixed: dict[str, Pose]


def plan_objects(perception: PerceptionSetup, spec: TaskSpec) -> ObjectPlan:
    """Split ``spec``'s objects into perceived (with prompts) and fixed; names are checked."""
    names = spec.object_names
    unknown = sorted((set(perception.objects) | set(perception.fixed)) - set(names))
    if unknown:
        raise RobotConfigError(
            f"perception names {unknown}, which task {spec.name!r} does not have; its objects "
            f"are {list(names)}"
        )
    both = sorted(set(perception.objects) & set(perception.fixed))
    if both:
        raise RobotConfigError(f"perception lists {both} both as objects and as fixed")
    fixed = perception.fixed_poses()
    prompts = {
        name: perception.objects.get(name, name.replace("_", " "))
        for name in names
        if name not in fixed
    }
    if not prompts:
        raise RobotConfigError(f"perception.fixed holds every object of {spec.name!r}")
    if len(set(prompts.values())) != len(prompts):
        raise RobotConfigError(f"each perceived object needs its own prompt, got {prompts}")
    return ObjectPlan(prompts, fixed)


def reference_episode(perception: PerceptionSetup) -> RGBDEpisode:
    """The first ``reference_frames`` frames of the reference folder."""
    episode = read_rgbd_folder(perception.reference)
    frames = list(episode.frames[: perception.reference_frames])
    return RGBDEpisode(episode.cameras, frames, episode.overview)


def perceived_poses(setup: HardwareSetup, spec: TaskSpec, seed: int) -> PerceivedPoses:
    """The object-pose source of ``setup``'s perception section (loads the models it names)."""
    perception = setup.perception
    if perception is None:
        raise RobotConfigError(
            "the set-up file needs a perception: section (reference: the source demo's "
            "RGB-D folder) to pose the objects of a new scene"
        )
    objects = plan_objects(perception, spec)
    reference = reference_episode(perception)
    masker = build_masker(
        PerceiveConfig(
            rgbd=perception.reference,
            objects=tuple(objects.prompts.values()),
            masks=perception.masks,
            detector=perception.detector,
            segmenter=perception.segmenter,
            box_threshold=perception.box_threshold,
            device=perception.device,
        )
    )
    return PerceivedPoses(
        objects.prompts,
        reference,
        masker,
        TrackerConfig(),
        np.random.default_rng(seed),
        objects.fixed,
    )


def _driver(setup: HardwareSetup, operator: Operator) -> tuple[Robot, Operator]:
    """The robot of ``setup`` and the operator as it sees the scene."""
    if setup.driver is DriverKind.FRANKA:
        return connect(setup), operator
    from demoforge.robot.simulated import ScenePlayback, SimulatedRobot

    assert setup.simulated is not None  # HardwareSetup's validator
    scenes = read_rgbd_folder(setup.simulated.scenes)
    first = scenes.frames[0]
    robot = SimulatedRobot(setup.home_pose(), cameras=scenes.cameras, images=first.images)
    return robot, ScenePlayback(operator, robot, scenes.frames)


def open_hardware_env(
    setup: HardwareSetup,
    spec: TaskSpec,
    operator: Operator,
    *,
    seed: int = 0,
    render_on_reset: bool = True,
) -> HardwareTaskEnv:
    """``spec`` on the robot of ``setup`` with ``operator`` in the loop (see module doc).

    ``seed`` draws perception's random choices (RANSAC).
    """
    poses = perceived_poses(setup, spec, seed)
    config = HardwareTaskConfig(spec, setup.limits, setup.home_pose(), setup.control_period)
    robot, seen_by = _driver(setup, operator)
    return HardwareTaskEnv(robot, seen_by, poses, config, render_on_reset=render_on_reset)
