"""Source demos for a run: recorded (``demoforge record``), and checked before a run starts.

:func:`record_source` makes the source file from one of three origins: the task's scripted
expert, an imported trajectory with its scene, or a recorded RGB-D episode (perception).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from demoforge.core import Demo
from demoforge.data import sources
from demoforge.data.hdf5_layout import dataset_summary, iter_demos
from demoforge.data.sources import replay_demo
from demoforge.envs import make_env, task_spec
from demoforge.errors import DatasetError, DemoforgeError, invalid_settings


@dataclass(frozen=True)
class RGBDOrigin:
    """A recorded RGB-D episode folder and how to perceive it.

    ``objects``: ``NAME=PROMPT`` pairs for the detector (default: each object's name in
    words); ``perceive``: further ``PerceiveConfig`` settings (masks, detector, segmenter).
    """

    folder: Path
    objects: str | None = None
    perceive: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class SourceRequest:
    """What ``demoforge record`` writes.

    ``num`` expert demos from scene ``seed`` on, or one demo imported from a ``trajectory``
    (CSV, with its ``scene`` JSON) or from ``rgbd``, where ``scene`` fixes the poses of
    the objects perception does not look for.
    """

    task: str
    out: Path
    num: int = 1
    seed: int = 0
    trajectory: Path | None = None
    scene: Path | None = None
    gripper_width: bool = False
    rgbd: RGBDOrigin | None = None
    arm: str | None = None  # the expert's arm (default: the task's own)


@dataclass(frozen=True)
class RecordedSource:
    """What was written: ``origin`` (expert, trajectory, rgbd), demos, successes, steps.

    ``steps`` is the imported demo's length (0 for expert demos); ``perceived`` the objects
    perception looked for and ``unposed`` the object-frames it held from a neighbour (RGB-D).
    """

    origin: str
    demos: int
    successes: int
    steps: int = 0
    perceived: int = 0
    unposed: int = 0


def record_source(
    request: SourceRequest,
    *,
    force: bool = False,
    on_demo: Callable[[Demo], None] | None = None,
    on_frame: Callable[[int], None] | None = None,
) -> RecordedSource:
    """Write the source file ``request`` asks for (whole or not at all).

    ``on_demo`` is called after each expert demo, ``on_frame`` after each perceived frame.
    """
    r = request
    spec = task_spec(r.task)
    names = spec.object_names
    imported = r.trajectory is not None or r.rgbd is not None
    if imported and spec.check_arm(r.arm) != spec.arms[0]:
        raise DemoforgeError("--robot-arm applies to scripted expert demos only")
    if r.out.exists() and not force:
        raise DemoforgeError(f"{r.out} exists; pass --force to replace it")
    if r.rgbd is not None:
        return _record_rgbd(r, r.rgbd, names, on_frame)
    if r.trajectory is not None:
        if r.scene is None:
            raise DemoforgeError(
                "--from-trajectory needs --scene FILE.json placing the task's objects"
            )
        demo = sources.import_trajectory_demo(
            r.task, r.trajectory, r.scene, gripper_width=r.gripper_width
        )
        sources.write_source_dataset(r.out, r.task, [demo], r.seed)
        return RecordedSource("trajectory", 1, int(bool(demo.success)), len(demo))
    successes = [0]

    def count(demo: Demo) -> None:
        successes[0] += bool(demo.success)
        if on_demo is not None:
            on_demo(demo)

    # closed here, not when collected: on a Ctrl-C its env disconnects from pybullet now,
    # while the interpreter still has pybullet to disconnect from
    with contextlib.closing(sources.record_expert_demos(r.task, r.num, r.seed, r.arm)) as demos:
        written = sources.write_source_dataset(r.out, r.task, demos, r.seed, count, r.arm)
    return RecordedSource("expert", written, successes[0])


def _record_rgbd(
    r: SourceRequest,
    origin: RGBDOrigin,
    names: tuple[str, ...],
    on_frame: Callable[[int], None] | None,
) -> RecordedSource:
    from demoforge.data.scene_import import load_scene_objects
    from demoforge.perception.perceive import PerceiveConfig
    from demoforge.perception.rgbd_demo import object_prompts, rgbd_source_demo

    fixed = load_scene_objects(r.scene, names, subset=True) if r.scene is not None else {}
    prompts = object_prompts(origin.objects, [n for n in names if n not in fixed])
    try:
        config = PerceiveConfig(
            rgbd=origin.folder, objects=tuple(prompts.values()), seed=r.seed, **origin.perceive
        )
    except ValueError as exc:
        raise invalid_settings(exc) from None
    demo, run = rgbd_source_demo(r.task, config, prompts, fixed=fixed, on_frame=on_frame)
    sources.write_source_dataset(r.out, r.task, [demo], r.seed)
    unposed = len(run.poses.failures())
    return RecordedSource("rgbd", 1, int(bool(demo.success)), len(demo), len(prompts), unposed)


def load_checked_sources(path: Path, task: str, *, replay: bool = True) -> list[Demo]:
    """The demos of ``path``, each checked to be of ``task`` and (``replay``) to replay to success.

    A source demo that does not replay would be warped into failures forever; better to
    say so before the run starts. A demo recorded on a robot has no simulator to replay
    in (``replay=False``): there only its task is checked.
    """
    summary = dataset_summary(path)
    if summary.env_name != task:
        raise DatasetError(f"{path} holds demos of task {summary.env_name!r}, not {task!r}")
    if summary.n_demos == 0:
        raise DatasetError(f"{path} holds no demos")
    demos = list(iter_demos(path))
    if not replay:
        return demos
    env = make_env(task, arm=sources.dataset_arm(path, task))  # the arm that made them
    try:
        for record, demo in zip(summary.demos, demos, strict=True):
            if not replay_demo(env, demo).success:
                raise DatasetError(
                    f"source demo {record.name} of {path} does not replay to success "
                    f"in {task}; re-record it or drop it"
                )
    finally:
        env.close()
    return demos
