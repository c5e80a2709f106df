"""Write demo datasets in the robomimic/MimicGen layout, streaming and atomically.

The file layout is described in :mod:`demoforge.data.hdf5_layout` (file level) and
:mod:`demoforge.data.hdf5_codec` (one demo). A :class:`DatasetWriter` writes each demo to
disk as it is added, so a long generation run holds one demo in memory at a time; the
file appears at its path only once it is complete.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Collection, Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any, NamedTuple

import h5py
import numpy as np

from demoforge.core.demo import Demo
from demoforge.data.atomic import AtomicOutput
from demoforge.data.hdf5_codec import write_demo_group
from demoforge.errors import DatasetError

ROBOSUITE_ENV_TYPE = 2  # robomimic's EnvType.ROBOSUITE_TYPE


class _Record(NamedTuple):
    name: str
    num_samples: int
    success: bool


class DatasetWriter:
    """Stream demos into a new dataset file, one :meth:`add` at a time, atomically.

    Use as a context manager. Each demo is written to disk as soon as it is added (only
    names and flags stay in memory). On a clean exit the masks and totals are written and
    the temporary file is renamed onto ``path``; on an exception it is deleted and any
    existing file at ``path`` is left untouched. ``rng`` draws the train/valid split, unless
    ``valid`` names the validation demos (a copy of a dataset keeps the split of the original).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        env_kwargs: Mapping[str, Any],
        rng: np.random.Generator,
        *,
        env_name: str | None = None,
        valid_fraction: float = 0.1,
        valid: Collection[str] | None = None,
    ) -> None:
        if not 0.0 <= valid_fraction < 1.0:
            raise ValueError(f"valid_fraction must be in [0, 1), got {valid_fraction}")
        try:
            self._env_kwargs = json.loads(json.dumps(dict(env_kwargs)))
        except (TypeError, ValueError) as exc:
            raise DatasetError(f"env_kwargs for {path} must be JSON-serialisable: {exc}") from exc
        self.path = Path(path)
        self.env_name = env_name
        self._rng = rng
        self._valid_fraction = valid_fraction
        self._valid = None if valid is None else frozenset(valid)
        self._records: list[_Record] = []
        self._output: AtomicOutput | None = None
        self._file: h5py.File | None = None

    def __enter__(self) -> DatasetWriter:
        self._output = AtomicOutput(self.path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = h5py.File(self._output.temp_path, "x")
            self._file.create_group("data")
        except BaseException as exc:
            # __exit__ runs only once this returns: a Ctrl-C just after the file is made
            # would leave it behind.
            self._abort()
            if isinstance(exc, OSError):
                raise DatasetError(
                    f"cannot create a dataset file beside {self.path}: {exc}"
                ) from exc
            raise
        return self

    @property
    def n_demos(self) -> int:
        """How many demos have been added so far."""
        return len(self._records)

    def add(self, demo: Demo) -> str:
        """Write ``demo`` as the next ``data/demo_<i>`` group; return that name."""
        if self._file is None:
            raise RuntimeError("DatasetWriter.add() called outside its `with` block")
        self._check_task(demo.task, "demo")
        name = f"demo_{len(self._records)}"
        data = self._file["data"]
        try:
            write_demo_group(data, name, demo)
        except BaseException as exc:
            with contextlib.suppress(Exception):  # no half-written group if the caller goes on
                if name in data:
                    del data[name]
            if isinstance(exc, OSError):
                raise DatasetError(f"cannot write {name} to {self.path}: {exc}") from exc
            raise
        success = demo.success is not None and bool(demo.success)
        self._records.append(_Record(name, len(demo), success))
        return name

    def add_copy(self, path: str | os.PathLike[str]) -> str:
        """Copy the one demo of the dataset at ``path`` in as the next group; return its name.

        The group is copied as stored, compressed image chunks included, so assembling a run's
        shards costs a file copy a demo, not a decode and an encode of every frame.
        """
        from demoforge.data.hdf5_layout import stored_demo

        if self._file is None:
            raise RuntimeError("DatasetWriter.add_copy() called outside its `with` block")
        name = f"demo_{len(self._records)}"
        with stored_demo(path) as (group, env_name, num_samples, success):
            self._check_task(env_name, f"the demo of {path}")
            try:
                self._file.copy(group, self._file["data"], name=name)
            except (OSError, KeyError, ValueError) as exc:
                raise DatasetError(
                    f"cannot copy the demo of {path} into {self.path}: {exc}"
                ) from exc
        self._records.append(_Record(name, num_samples, success))
        return name

    def _check_task(self, task: str, what: str) -> None:
        """Take the task of the first demo as the dataset's; refuse ``what`` of another."""
        if self.env_name is None:
            self.env_name = task
        if task != self.env_name:
            raise DatasetError(
                f"{what} for task {task!r} cannot go into {self.path}, a dataset for "
                f"task {self.env_name!r}"
            )

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is not None:
            self._abort()
            return
        try:
            self._finish()
        except BaseException as error:
            self._abort()
            if isinstance(error, OSError):
                raise DatasetError(f"cannot finish writing {self.path}: {error}") from error
            raise

    def _finish(self) -> None:
        if not self._records or self.env_name is None:
            raise DatasetError(f"no demos were added; {self.path} was not written")
        assert self._file is not None and self._output is not None
        data = self._file["data"]
        data.attrs["total"] = sum(record.num_samples for record in self._records)
        data.attrs["env_args"] = json.dumps(
            {"env_name": self.env_name, "type": ROBOSUITE_ENV_TYPE, "env_kwargs": self._env_kwargs}
        )
        self._write_masks(self._file.create_group("mask"))
        self._file.close()
        self._file = None
        self._output.commit()

    def _write_masks(self, mask: h5py.Group) -> None:
        names = [record.name for record in self._records]
        if self._valid is None:
            order = self._rng.permutation(len(names))
            valid = {names[i] for i in order[: int(self._valid_fraction * len(names))]}
        else:
            valid = set(self._valid)
        masks = {
            "successful": [r.name for r in self._records if r.success],
            "train": [name for name in names if name not in valid],
            "valid": [name for name in names if name in valid],
        }
        for key, members in masks.items():
            mask.create_dataset(key, data=np.array(members, dtype="S"))

    def _abort(self) -> None:
        if self._file is not None:
            with contextlib.suppress(Exception):  # already failing; the discard matters more
                self._file.close()
            self._file = None
        if self._output is not None:
            self._output.discard()


def write_demos(
    path: str | os.PathLike[str],
    demos: Iterable[Demo],
    env_kwargs: Mapping[str, Any],
    rng: np.random.Generator,
) -> int:
    """Write ``demos`` (consumed one at a time) to a new dataset at ``path``; return the count.

    Atomic: on any failure, including an exception raised by the ``demos`` iterable, no
    file (and no temporary file) is left at ``path`` and an existing file stays as it was.
    """
    with DatasetWriter(path, env_kwargs, rng) as writer:
        for demo in demos:
            writer.add(demo)
    return writer.n_demos
