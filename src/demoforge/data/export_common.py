"""Export a demoforge dataset to where users train: robomimic HDF5 or a LeRobot v3.0 dataset.

:func:`export_dataset` checks its inputs before anything is written (a source with no
demos, or an ``out`` folder that already exists, is refused and nothing is touched), then
writes the whole export into a hidden staging folder beside ``out`` and renames it onto
``out`` only when it is complete. A failure part-way leaves no ``out`` folder and no
staging folder.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from demoforge.data.hdf5_layout import DatasetSummary, dataset_summary
from demoforge.envs.registry import task_spec
from demoforge.errors import ExportError


class ExportFormat(StrEnum):
    """Where the exported data goes."""

    ROBOMIMIC = "robomimic"
    """robomimic/MimicGen HDF5 (``OUT/demos.hdf5``), with ``next_obs`` for offline RL."""
    LEROBOT = "lerobot"
    """A LeRobot v3.0 dataset folder, written by lerobot's own ``LeRobotDataset``."""


@dataclass(frozen=True)
class ExportResult:
    """What an export wrote: the folder, its format, and how many episodes and frames."""

    out: Path
    format: ExportFormat
    n_episodes: int
    n_frames: int
    cameras: tuple[str, ...]
    video: bool = False


def check_export(source: str | os.PathLike[str], out: str | os.PathLike[str]) -> DatasetSummary:
    """Refuse an export before anything is written; return the source's summary.

    Raises :class:`ExportError` when ``out`` exists or the source holds no demos, and
    :class:`~demoforge.errors.DatasetError` when the source is not a readable dataset.
    """
    out_path = Path(out)
    if out_path.exists() or out_path.is_symlink():
        raise ExportError(f"{out_path} already exists; choose a new --out folder")
    summary = dataset_summary(source)
    if summary.n_demos == 0:
        raise ExportError(f"dataset {summary.path} holds no demos; there is nothing to export")
    return summary


@contextlib.contextmanager
def staged_folder(out: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a fresh staging path beside ``out`` (not yet created); rename it onto ``out``.

    The caller creates and fills the yielded path. On a clean exit it becomes ``out``
    (which must still not exist); on an exception it is removed and ``out`` is untouched.
    """
    target = Path(out)
    stage = target.with_name(f".{target.name}.{uuid.uuid4().hex[:12]}.tmp")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ExportError(f"cannot create the folder {target.parent}: {exc}") from exc
    try:
        yield stage
        if target.exists():
            raise ExportError(f"{target} appeared while exporting; the export was discarded")
        os.rename(stage, target)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def export_dataset(
    source: str | os.PathLike[str],
    out: str | os.PathLike[str],
    fmt: ExportFormat | str,
    *,
    fps: int | None = None,
    video: bool = False,
    repo_id: str | None = None,
    seed: int = 0,
    next_obs: bool = True,
    on_progress: Callable[[int, int], None] | None = None,
) -> ExportResult:
    """Export the dataset at ``source`` (or a run folder's) to the new folder ``out``.

    ``fps`` [Hz] is the frame rate recorded in a LeRobot dataset (and its videos; default:
    the task's control rate, one frame an action);
    ``video`` stores LeRobot camera features as mp4 instead of per-frame PNG images;
    ``repo_id`` names the LeRobot dataset (default ``demoforge/<task>``); ``seed`` draws
    the robomimic train/valid split; ``next_obs`` adds robomimic's ``next_obs`` groups.
    ``on_progress(done, total)`` is called after each demo is written.
    """
    try:
        fmt = ExportFormat(fmt)
    except ValueError:
        known = ", ".join(f.value for f in ExportFormat)
        raise ExportError(f"unknown export format {fmt!r}; choose one of: {known}") from None
    if fps is not None and fps <= 0:
        raise ExportError(f"--fps must be a positive number of frames per second, got {fps}")
    if video and fmt is not ExportFormat.LEROBOT:
        raise ExportError("--video applies to --format lerobot only")
    source = Path(source)
    if source.is_dir():  # a run folder: its dataset
        source = source / "demos.hdf5"
    summary = check_export(source, out)
    if fps is None:
        fps = round(1.0 / task_spec(summary.env_name).control_period)
    written = 0

    def on_demo() -> None:
        nonlocal written
        written += 1
        if on_progress is not None:
            on_progress(written, summary.n_demos)

    if fmt is ExportFormat.ROBOMIMIC:
        from demoforge.data.export_robomimic import write_robomimic

        with staged_folder(out) as stage:
            write_robomimic(summary.path, stage, seed=seed, next_obs=next_obs, on_demo=on_demo)
        return ExportResult(
            Path(out), fmt, summary.n_demos, summary.total_steps, summary.cameras, video=False
        )
    from demoforge.data.export_lerobot import write_lerobot

    with staged_folder(out) as stage:
        n_episodes, n_frames = write_lerobot(
            summary,
            stage,
            fps=fps,
            video=video,
            repo_id=repo_id or f"demoforge/{summary.env_name}",
            on_demo=on_demo,
        )
    return ExportResult(Path(out), fmt, n_episodes, n_frames, summary.cameras, video=video)
