"""Cameras after the fact: a copy of a dataset with a camera's images added or drawn again.

Each demo is replayed from its stored scene with its stored actions; the replay must pass
through the stored states (the simulators here are deterministic), and each step's state is
then drawn by the same :func:`~demoforge.envs.rollout.draw` that ``generate --images`` uses.
The original file is only read; the copy is written atomically, demo by demo, with the
original's ``env_args`` and train/valid split.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any, cast

import numpy as np

from demoforge.core import Demo, Observation
from demoforge.core.camera import CameraView
from demoforge.data.hdf5_layout import dataset_header, dataset_summary, read_demo
from demoforge.data.hdf5_writer import DatasetWriter
from demoforge.envs import make_env, task_spec
from demoforge.envs.base import Redrawable, TaskEnv
from demoforge.envs.rollout import draw
from demoforge.errors import DatasetError, DemoforgeError
from demoforge.text import did_you_mean

REPLAY_TOLERANCE = 1e-6  # [m] how far a replayed position may stray from the stored one


def render_dataset(
    path: Path,
    out: Path,
    camera: str | CameraView = "overview",
    *,
    size: tuple[int, int] = (128, 128),
    workers: int = 1,
    force: bool = False,
    on_demo: Callable[[int, int], None] | None = None,
) -> int:
    """Write ``out``: the demos of ``path`` with ``camera``'s images; return how many demos.

    ``camera`` is a camera the task names, drawn at ``size`` (width, height) [px], or a
    :class:`CameraView` (its own size). An existing ``out`` is replaced only with ``force``.
    ``on_demo(done, total)`` follows the progress.
    """
    if out.resolve() == path.resolve():
        raise DatasetError(f"--out must be a new file: {path} itself is never changed")
    if out.exists() and not force:
        raise DatasetError(f"{out} exists; pass --force to replace it")
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    summary = dataset_summary(path)
    header = dataset_header(path)
    spec = task_spec(summary.env_name)
    if isinstance(camera, str) and camera not in spec.cameras:
        hint = did_you_mean(camera, spec.cameras)
        raise DatasetError(
            f"task {spec.name!r} has no camera {camera!r} (it has {', '.join(spec.cameras)}){hint} "
            "A new viewpoint needs --camera-pose."
        )
    settings = _Settings(path, spec.name, camera, size)
    env_kwargs = header.env_args.get("env_kwargs")
    with DatasetWriter(
        out,
        env_kwargs if isinstance(env_kwargs, dict) else {},
        np.random.default_rng(0),  # draws nothing: the copy keeps the original's split
        env_name=spec.name,
        valid=header.masks.get("valid", ()),
    ) as writer:
        for done, demo in enumerate(_drawn_demos(settings, summary.n_demos, workers), start=1):
            writer.add(demo)
            if on_demo is not None:
                on_demo(done, summary.n_demos)
    return writer.n_demos


@dataclasses.dataclass(frozen=True)
class _Settings:
    path: Path
    task: str
    camera: str | CameraView
    size: tuple[int, int]


def _drawn_demos(settings: _Settings, n_demos: int, workers: int) -> Iterator[Demo]:
    """The demos in order, drawn inline or by ``workers`` processes (a few demos ahead)."""
    if workers == 1:
        env = _make_env(settings)
        try:
            for index in range(n_demos):
                yield _draw(settings, env, index)
        finally:
            env.close()
        return
    pool = ProcessPoolExecutor(
        workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_init_worker,
        initargs=(settings,),
    )
    try:
        pending: deque[Future[Demo]] = deque()
        submitted = 0
        while submitted < n_demos or pending:
            while submitted < n_demos and len(pending) < 2 * workers:  # memory stays flat
                pending.append(pool.submit(_draw_in_worker, submitted))
                submitted += 1
            yield pending.popleft().result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _make_env(settings: _Settings) -> TaskEnv:
    env = make_env(settings.task, render_on_reset=False, image_size=settings.size)
    if not isinstance(env, Redrawable):
        env.close()
        raise DatasetError(f"task {settings.task!r} cannot draw a past state again")
    return env


_WORKER: tuple[_Settings, TaskEnv] | None = None


def _init_worker(settings: _Settings) -> None:
    global _WORKER
    _WORKER = (settings, _make_env(settings))


def _draw_in_worker(index: int) -> Demo:
    assert _WORKER is not None, "_init_worker runs first in every worker"
    settings, env = _WORKER
    return _draw(settings, env, index)


def _draw(settings: _Settings, env: TaskEnv, index: int) -> Demo:
    try:
        return draw_demo(env, read_demo(settings.path, index), settings.camera)
    except DemoforgeError as exc:
        raise DatasetError(f"{settings.path}, demo {index}: {exc}") from None


def draw_demo(env: TaskEnv, demo: Demo, camera: str | CameraView) -> Demo:
    """``demo`` with ``camera``'s images, drawn from a replay that must retrace its states."""
    redrawable = cast(Redrawable, env)
    obs = env.reset_to(demo.scene)
    snapshots = []
    for step, action in enumerate(demo.actions):
        _check_retraced(demo, step, obs)
        snapshots.append(redrawable.pose_snapshot())
        obs = env.step(action)
    name = camera.name if isinstance(camera, CameraView) else camera
    frames = np.stack(draw(redrawable, snapshots, camera))
    return dataclasses.replace(demo, images={**demo.images, name: frames})


def _check_retraced(demo: Demo, step: int, obs: Observation) -> None:
    stored: dict[str, Any] = {"the end effector": demo.eef_poses[step, :3]}
    replayed: dict[str, Any] = {"the end effector": obs.eef_pose.position}
    for name, poses in demo.object_poses.items():
        if name not in obs.object_poses:
            raise DatasetError(f"the demo has an object {name!r} that task {demo.task!r} lacks")
        stored[name], replayed[name] = poses[step, :3], obs.object_poses[name].position
    for what, position in stored.items():
        gap = float(np.linalg.norm(replayed[what] - position))
        if not gap <= REPLAY_TOLERANCE:
            raise DatasetError(
                f"its replay leaves the stored states at step {step} ({what} is "
                f"{gap * 1000:.3g} mm off), so its images cannot be drawn again; the demo was "
                f"made by another version of task {demo.task!r}, or changed since"
            )
