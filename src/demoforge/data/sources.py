"""Source demos: recorded from a scripted expert, or imported from an external trajectory."""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from demoforge import __version__
from demoforge.core import Demo, Scene
from demoforge.core.seeding import derive_rng
from demoforge.data.hdf5_layout import dataset_header, dataset_summary, iter_demos
from demoforge.data.hdf5_writer import DatasetWriter
from demoforge.data.scene_import import load_scene_objects
from demoforge.data.trajectory_import import load_trajectory_csv, resample_to_steps
from demoforge.envs import TaskEnv, make_env, task_spec
from demoforge.envs.experts import make_expert
from demoforge.envs.rollout import EpisodeRecorder, execute_actions
from demoforge.errors import DatasetError

EXPERT_STREAM = 1  # the expert's RNG stream of a seed; the scene is drawn from the seed itself
SPLIT_STREAM = 2  # the train/valid split's stream


def record_expert_demo(
    env: TaskEnv, seed: int, *, images: bool = True, scene: Scene | None = None
) -> Demo:
    """One scripted-expert demo in the scene drawn from ``seed`` (with overview images).

    ``scene``: start there instead (the expert still draws its choices from ``seed``).
    """
    first = env.reset(seed) if scene is None else env.reset_to(scene)
    expert = make_expert(env.scene, first, derive_rng(seed, EXPERT_STREAM))
    recorder = EpisodeRecorder(env, first, images=images)
    obs = first
    for _ in range(env.spec.step_budget):
        if expert.done:
            break
        obs = recorder.step(expert.act(obs))
    return recorder.finish("scripted-expert")


def record_expert_demos(
    task: str, num: int, seed: int, arm: str | None = None
) -> Generator[Demo, None, None]:
    """``num`` scripted demos of ``task`` in the scenes of seeds ``seed .. seed+num-1``.

    Its env closes when the generator does: close it (``contextlib.closing``) where the
    consumer may stop early.
    """
    env = make_env(task, arm=arm)
    try:
        for i in range(num):
            yield record_expert_demo(env, seed + i)
    finally:
        env.close()


def replay_demo(env: TaskEnv, demo: Demo) -> Demo:
    """Re-execute ``demo``'s stored actions from its stored initial scene."""
    return execute_actions(env, demo.scene, demo.actions, source="replay")


def import_trajectory_demo(
    task: str, trajectory: Path, scene_file: Path, *, gripper_width: bool = False
) -> Demo:
    """Replay an external EE trajectory in ``task`` to make a full source demo.

    The trajectory is time-rescaled to the task's step budget; its orientation defaults to the
    task's home orientation where the file has none.
    """
    env = make_env(task)
    try:
        objects = load_scene_objects(scene_file, env.spec.object_names)
        home_quat = env.reset(0).eef_pose.as_quat()
        traj = load_trajectory_csv(trajectory, gripper_width=gripper_width, default_quat=home_quat)
        actions = resample_to_steps(traj, env.spec.step_budget)
        scene = Scene(task, objects, params=default_scene_params(env), seed=None)
        return execute_actions(
            env, scene, actions, images=True, source=f"trajectory:{trajectory.name}"
        )
    finally:
        env.close()


def default_scene_params(env: TaskEnv) -> dict[str, bool | int | float | str]:
    """Task parameters of an imported scene: seed 0's (e.g. ``flipped``), never flipped."""
    env.reset(0)
    params = dict(env.scene.params)
    if "flipped" in params:
        params["flipped"] = False
    return params


@dataclass(frozen=True)
class ReplayResult:
    """Outcome of re-executing one stored demo."""

    name: str
    num_samples: int
    stored_success: bool | None
    replay_success: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (``demoforge replay --json``)."""
        return asdict(self)


def env_kwargs_for(task: str, arm: str | None = None) -> dict[str, Any]:
    """The ``env_args.env_kwargs`` written with every dataset of ``task``, made on ``arm``.

    A task's ``extra`` settings (e.g. a robosuite task's initial ``distribution``) go in too,
    and the arm (default: the task's own), so that ``replay`` knows which arm made the demos.
    """
    spec = task_spec(task)
    return {
        "task": task,
        "robot": spec.check_arm(arm),
        "simulator": spec.simulator,
        "step_budget": spec.step_budget,
        "action": "absolute EE goal: position [m], quaternion xyzw, gripper (-1 open)",
        **spec.extra,
        "demoforge_version": __version__,
    }


def write_source_dataset(
    out: Path,
    task: str,
    demos: Iterable[Demo],
    seed: int,
    on_demo: Callable[[Demo], None] | None = None,
    arm: str | None = None,
) -> int:
    """Stream ``demos`` (made on ``arm``) into a new dataset at ``out`` (atomically)."""
    with DatasetWriter(
        out, env_kwargs_for(task, arm), derive_rng(seed, SPLIT_STREAM), env_name=task
    ) as writer:
        for demo in demos:
            writer.add(demo)
            if on_demo is not None:
                on_demo(demo)
    return writer.n_demos


def dataset_arm(path: Path, task: str) -> str:
    """The arm the demos of ``path`` were made on (datasets from before arms: the task's own)."""
    kwargs = dataset_header(path).env_args.get("env_kwargs")
    arm = kwargs.get("robot") if isinstance(kwargs, dict) else None
    return str(arm) if arm else task_spec(task).check_arm(None)


def replay_dataset(
    path: Path,
    task: str,
    on_result: Callable[[ReplayResult, int], None] | None = None,
    *,
    arm: str | None = None,
) -> list[ReplayResult]:
    """Re-execute every demo of ``path`` in ``task`` from its stored scene, on ``arm``.

    ``arm`` (default: the task's own) must be the arm the demos were made on.
    ``on_result(result, total)`` is called after each demo, with the number of demos.
    """
    summary = dataset_summary(path)
    if summary.env_name != task:
        raise DatasetError(f"{path} holds demos of task {summary.env_name!r}, not {task!r}")
    asked, made = task_spec(task).check_arm(arm), dataset_arm(path, task)
    if asked != made:
        raise DatasetError(
            f"{path} was recorded on {made}, not {asked}: a replay re-executes the stored "
            f"actions on the arm that made them (--robot-arm {made})"
        )
    results = []
    env = make_env(task, arm=arm)
    try:
        for record, demo in zip(summary.demos, iter_demos(path), strict=True):
            replayed = replay_demo(env, demo)
            result = ReplayResult(record.name, len(demo), demo.success, bool(replayed.success))
            results.append(result)
            if on_result is not None:
                on_result(result, summary.n_demos)
    finally:
        env.close()
    return results
