"""Source demos for a run, checked before anything is written."""

from __future__ import annotations

from pathlib import Path

from demoforge.core import Demo
from demoforge.data.hdf5_layout import dataset_summary, iter_demos
from demoforge.data.sources import replay_demo
from demoforge.envs import make_env
from demoforge.errors import DatasetError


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
    env = make_env(task)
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
