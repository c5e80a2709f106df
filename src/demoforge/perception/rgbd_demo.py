"""``demoforge record --from-rgbd``: a recorded real episode → a source demo.

Perception poses the task's objects in every frame of the RGB-D folder; the folder's robot
track gives the end-effector poses and the gripper. Step ``t`` of the demo is frame ``t``:
its observation is the robot and the objects there, its action the end-effector pose of the
next frame with frame ``t``'s gripper command (the last frame's action holds its own pose).
A frame in which an object has no pose keeps the object's last pose (the next one before
its first pose); an object never posed is an error, since a demo needs every object. Objects
that perception does not look for (a goal marker) can be given fixed poses instead.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

import numpy as np

from demoforge.core import Demo, Pose, Scene
from demoforge.core.demo import ParamValue
from demoforge.perception.errors import PerceptionError
from demoforge.perception.perceive import PerceiveConfig, PerceptionRun, perceive_folder


def object_prompts(text: str | None, names: Sequence[str]) -> dict[str, str]:
    """Detector prompt per object of ``names``: ``"green_block=green block, ..."``.

    An object the text leaves out is searched for by its name in words (``green block``).
    """
    prompts = {name: name.replace("_", " ") for name in names}
    for part in (text or "").split(","):
        if not part.strip():
            continue
        name, sep, prompt = (s.strip() for s in part.partition("="))
        if not sep or not prompt or name not in prompts:
            raise PerceptionError(
                f"--objects takes NAME=PROMPT pairs for the task's objects ({', '.join(names)}), "
                f"got {part.strip()!r}"
            )
        prompts[name] = prompt
    if len(set(prompts.values())) != len(prompts):
        raise PerceptionError(f"each object needs its own prompt, got {prompts}")
    return prompts


def demo_from_run(
    task: str,
    run: PerceptionRun,
    prompts: Mapping[str, str],
    params: Mapping[str, ParamValue],
    source: str,
    fixed: Mapping[str, Pose] | None = None,
) -> Demo:
    """The source demo of ``run`` (see the module docstring).

    ``prompts``: perceived object → its prompt; ``fixed``: object → pose held all along.
    """
    robot = run.episode.robot
    if robot is None:
        raise PerceptionError(
            "the folder's frames.csv has no robot columns (x, y, z, qx, qy, qz, qw, "
            "gripper_width, gripper); a source demo needs the robot's track"
        )
    never = run.poses.never_posed()
    missing = [never[prompt] for prompt in prompts.values() if prompt in never]
    if missing:
        raise PerceptionError(f"cannot build a source demo: {'; '.join(missing)}")
    objects = {name: run.poses.held_poses(prompt) for name, prompt in prompts.items()}
    n = len(run.episode.frames)
    objects |= {name: np.tile(p.as_pos_quat(), (n, 1)) for name, p in (fixed or {}).items()}
    goals = np.vstack([robot.eef_poses[1:], robot.eef_poses[-1:]])
    actions = np.hstack([goals, robot.gripper_commands[:, None]])
    overview = run.episode.overview
    images = {"overview": np.stack([f.images[overview].rgb for f in run.episode.frames])}
    scene = Scene(task, {n: Pose.from_pos_quat(p[0]) for n, p in objects.items()}, params, None)
    return Demo(
        task,
        scene,
        robot.eef_poses,
        robot.gripper_widths,
        actions,
        objects,
        images,
        success=None,  # a recorded episode is not judged by the task's success check
        source=source,
    )


def rgbd_source_demo(
    task: str,
    config: PerceiveConfig,
    prompts: Mapping[str, str],
    *,
    fixed: Mapping[str, Pose] | None = None,
    on_frame: Callable[[int], None] | None = None,
) -> tuple[Demo, PerceptionRun]:
    """Perceive the folder of ``config`` and build the source demo of ``task`` from it.

    ``prompts`` (perceived object → detector prompt, see :func:`object_prompts`) replace the
    config's objects; ``fixed`` objects keep the given pose. Together they must name every
    object of the task.
    """
    from demoforge.data.sources import default_scene_params
    from demoforge.envs import make_env, task_spec

    named = {*prompts, *(fixed or {})}
    missing = [n for n in task_spec(task).object_names if n not in named]
    if missing or len(named) < len(prompts) + len(fixed or {}):
        raise PerceptionError(
            f"every object of {task!r} must be perceived or given a fixed pose, once; "
            f"perceived {sorted(prompts)}, fixed {sorted(fixed or {})}, missing {missing}"
        )
    env = make_env(task)
    try:
        params = default_scene_params(env)
    finally:
        env.close()
    run = perceive_folder(replace(config, objects=tuple(prompts.values())), on_frame=on_frame)
    demo = demo_from_run(task, run, prompts, params, f"rgbd:{config.rgbd.name}", fixed)
    return demo, run
