"""What a run report shows, read from a run folder (I/O here) and shaped by pure helpers.

:func:`load_run` reads ``run.json``, ``stats.json``, the journal and the annotations;
:func:`source_path` and :func:`generated_path` turn a demo (and the annotation it used)
into the end-effector path and key poses the 3D plot draws; :func:`spread` picks the few
demos and frames a report shows.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from demoforge.core import Demo
from demoforge.core.annotation import Annotation
from demoforge.generate.store import AttemptRecord, RunFolder, RunStore

GENERATED_PREFIX = "generated:"  # a generated demo's ``source``: generated:<annotation_id>


@dataclass(frozen=True)
class RunData:
    """One run folder's configuration, statistics, journal and annotations."""

    root: Path
    config: dict[str, Any]
    stats: dict[str, Any]
    records: tuple[AttemptRecord, ...]
    annotations: dict[str, Annotation]

    @property
    def dataset_path(self) -> Path:
        """``demos.hdf5`` of the run (it may not exist before the run completes)."""
        return self.root / "demos.hdf5"

    @property
    def source_demo_index(self) -> int:
        """The source demo the run's annotations were made from (the first journaled)."""
        for record in sorted(self.records, key=lambda r: r.attempt):
            index = record.extra.get("source_demo")
            if isinstance(index, int):
                return index
        return 0


@dataclass(frozen=True, eq=False)
class PosePath:
    """An end-effector path ``(T, 3)`` [m] and its key poses ``(K, 3)`` at ``key_steps``."""

    label: str
    path: NDArray[np.float64]
    key_points: NDArray[np.float64]
    key_steps: tuple[int, ...]


def load_run(root: str | Path) -> RunData:
    """Read the run folder at ``root``; ``RunStoreError`` if it is not one."""
    folder = RunFolder(root)
    return RunData(
        folder.root, folder.config(), folder.stats(), tuple(folder.records()), folder.annotations()
    )


def generated_demos(run: RunData) -> Iterator[Demo]:
    """The run's demos: from ``demos.hdf5``, or from its shards while it is incomplete."""
    if run.dataset_path.exists():
        from demoforge.data.hdf5_layout import iter_demos

        return iter_demos(run.dataset_path)
    return RunStore(run.root).successful_demos()


def annotation_of(demo: Demo, annotations: dict[str, Annotation]) -> Annotation | None:
    """The annotation a generated demo was warped through (from its ``source``), if saved."""
    if demo.source.startswith(GENERATED_PREFIX):
        return annotations.get(demo.source[len(GENERATED_PREFIX) :])
    return None


def best_annotation(run: RunData) -> Annotation | None:
    """The run's best arm (``stats.json``), else the first annotation saved."""
    best = (run.stats.get("best_annotation") or {}).get("annotation_id")
    if best in run.annotations:
        return run.annotations[best]
    return next(iter(run.annotations.values()), None)


def source_path(demo: Demo, annotation: Annotation | None, label: str) -> PosePath:
    """The source demo's EE path with the annotation's key poses (recorded EE poses)."""
    if annotation is None:
        return PosePath(label, demo.eef_poses[:, :3], np.zeros((0, 3)), ())
    points = np.array([key.pose[:3] for key in annotation.key_poses], dtype=np.float64)
    steps = tuple(key.timestep for key in annotation.key_poses)
    return PosePath(label, demo.eef_poses[:, :3], points.reshape(-1, 3), steps)


def generated_path(demo: Demo, annotation: Annotation | None, label: str) -> PosePath:
    """A generated demo's EE path with its EE poses at the annotation's key timesteps.

    The warp keeps the source demo's timing, so the generated demo passes its retargeted
    key poses at the annotated timesteps; a demo whose length differs shows no key poses.
    """
    path = demo.eef_poses[:, :3]
    if annotation is None or annotation.num_steps != len(demo):
        return PosePath(label, path, np.zeros((0, 3)), ())
    steps = tuple(key.timestep for key in annotation.key_poses)
    return PosePath(label, path, path[list(steps)], steps)


def spread(n: int, k: int) -> tuple[int, ...]:
    """Up to ``k`` indices spread evenly over ``range(n)``, first and last included."""
    if n <= 0 or k <= 0:
        return ()
    if k >= n:
        return tuple(range(n))
    if k == 1:
        return (0,)
    return tuple(int(round(i * (n - 1) / (k - 1))) for i in range(k))
