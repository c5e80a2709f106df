"""Read demo datasets in the robomimic/MimicGen HDF5 layout (the file-level layout).

File layout (one group per demo, see :mod:`demoforge.data.hdf5_codec` for its contents)::

    data                attrs: total (sum of num_samples), env_args (JSON, robomimic style:
                               {"env_name": task, "type": 2, "env_kwargs": {...}})
    ├── demo_0, demo_1, ...
    mask                robomimic filter keys, arrays of demo names as fixed-length bytes
    ├── successful      demos whose success attr is true
    ├── train           90 % of the demos (at least one), chosen by the given Generator
    └── valid           the other 10 %

This module reads; :mod:`demoforge.data.hdf5_writer` writes (atomically). Every read
failure is a :class:`~demoforge.errors.DatasetError` naming the file and what is wrong:
h5py and OS errors never escape.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import h5py
import numpy as np

from demoforge.core.demo import Demo
from demoforge.data.hdf5_codec import (
    IMAGE_SUFFIX,
    attr_text,
    check_demo_datasets,
    read_demo_group,
    read_object_names,
    read_source,
    read_success,
)
from demoforge.errors import DatasetError
from demoforge.text import counted

_DEMO_KEY = re.compile(r"demo_(\d+)")


class DemoRecord(NamedTuple):
    """One line of a dataset summary."""

    name: str
    num_samples: int
    success: bool | None
    source: str


@contextmanager
def _open_data(path: str | os.PathLike[str]) -> Iterator[h5py.Group]:
    file_path = Path(path)
    if not file_path.is_file():
        what = "is a directory, not" if file_path.is_dir() else "not found; expected"
        raise DatasetError(f"dataset {file_path} {what} an HDF5 file")
    try:
        handle = h5py.File(file_path, "r")
    except OSError as exc:
        raise DatasetError(
            f"dataset {file_path} is not a readable HDF5 file (corrupt or truncated?): {exc}"
        ) from exc
    with handle:
        data = handle.get("data")
        if not isinstance(data, h5py.Group):
            raise DatasetError(
                f"dataset {file_path} has no 'data' group; expected the robomimic layout "
                "data/demo_0, data/demo_1, ..."
            )
        yield data


def _demo_names(data: h5py.Group) -> list[str]:
    """Demo group names sorted by their index (``demo_2`` before ``demo_10``)."""
    matches = [m for m in map(_DEMO_KEY.fullmatch, data.keys()) if m is not None]
    return [m.group(0) for m in sorted(matches, key=lambda m: int(m.group(1)))]


def _env_args(data: h5py.Group, path: str | os.PathLike[str]) -> dict[str, Any]:
    text = attr_text(data, "env_args")
    if text is None:
        raise DatasetError(f"dataset {path}: group 'data' has no 'env_args' attribute")
    try:
        env_args = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise DatasetError(f"dataset {path}: 'env_args' is not valid JSON: {exc!r}") from None
    if not isinstance(env_args, dict) or not isinstance(env_args.get("env_name"), str):
        raise DatasetError(f"dataset {path}: 'env_args' has no string 'env_name'")
    return env_args


@contextmanager
def _as_dataset_error(where: str) -> Iterator[None]:
    """Turn h5py/numpy failures on a damaged file into one DatasetError naming ``where``."""
    try:
        yield
    except DatasetError:
        raise
    except (OSError, KeyError, ValueError, TypeError, IndexError) as exc:  # arrays of bad shapes
        raise DatasetError(f"{where} cannot be read: {exc}") from exc
    except RecursionError:  # an attribute's JSON nested deeper than Python's parser goes
        raise DatasetError(f"{where} cannot be read: an attribute is nested too deeply") from None


def _read(data: h5py.Group, name: str, env_name: str, path: str | os.PathLike[str]) -> Demo:
    where = f"dataset {path}, demo {name!r}"
    with _as_dataset_error(where):
        return read_demo_group(data[name], env_name, where)


def _check(data: h5py.Group, name: str, path: str | os.PathLike[str]) -> None:
    """Every dataset demo ``name`` must have is there (names only: nothing is read)."""
    where = f"dataset {path}, demo {name!r}"
    with _as_dataset_error(where):
        check_demo_datasets(data[name], where)


def read_demo(path: str | os.PathLike[str], index: int) -> Demo:
    """Read the ``index``-th demo (in ``demo_<i>`` order) of the dataset at ``path``."""
    with _open_data(path) as data:
        names = _demo_names(data)
        if not 0 <= index < len(names):
            valid = f"; valid indices are 0..{len(names) - 1}" if names else ""
            raise DatasetError(
                f"dataset {path}: demo index {index} is out of range, the file has "
                f"{counted(len(names), 'demo')}{valid}"
            )
        return _read(data, names[index], _env_args(data, path)["env_name"], path)


def iter_demos(path: str | os.PathLike[str]) -> Iterator[Demo]:
    """Yield the demos of the dataset at ``path`` one at a time (the file is checked now)."""
    with _open_data(path) as data:
        names = _demo_names(data)
        env_name = _env_args(data, path)["env_name"]
        for name in names:
            _check(data, name, path)
    return _iter_demos(path, names, env_name)


def _iter_demos(path: str | os.PathLike[str], names: list[str], env_name: str) -> Iterator[Demo]:
    with _open_data(path) as data:
        for name in names:
            yield _read(data, name, env_name, path)


@dataclass(frozen=True)
class DatasetHeader:
    """What a dataset says of itself beside its demos: ``env_args`` and the filter keys."""

    env_args: dict[str, Any]
    masks: dict[str, tuple[str, ...]]


def dataset_header(path: str | os.PathLike[str]) -> DatasetHeader:
    """The ``env_args`` attribute and the ``mask`` filter keys of the dataset at ``path``."""
    with _open_data(path) as data, _as_dataset_error(f"dataset {path}"):
        env_args = _env_args(data, path)
        mask = data.file.get("mask")
        masks = {}
        if isinstance(mask, h5py.Group):
            for key, names in mask.items():
                if isinstance(names, h5py.Dataset) and names.ndim == 1:
                    masks[key] = tuple(bytes(n).decode("utf-8") for n in names[()])
        return DatasetHeader(env_args, masks)


@contextmanager
def stored_demo(path: str | os.PathLike[str]) -> Iterator[tuple[h5py.Group, str, int, bool]]:
    """The group of the one demo in the file at ``path``, its task, length and success flag."""
    with _open_data(path) as data, _as_dataset_error(f"dataset {path}"):
        names = _demo_names(data)
        if len(names) != 1:
            raise DatasetError(f"dataset {path} holds {counted(len(names), 'demo')}, not one")
        group = data[names[0]]
        yield (
            group,
            _env_args(data, path)["env_name"],
            _num_samples(group),
            bool(read_success(group)),
        )


@dataclass(frozen=True)
class DatasetSummary:
    """What ``demoforge inspect`` shows about a dataset, read from metadata only.

    ``obs_keys``, ``object_names`` and ``cameras`` are the union over all demos.
    """

    path: Path
    env_name: str
    n_demos: int
    total_steps: int
    demos: tuple[DemoRecord, ...]
    obs_keys: tuple[str, ...]
    object_names: tuple[str, ...]
    cameras: tuple[str, ...]

    @property
    def n_successful(self) -> int:
        """How many demos are marked successful."""
        return sum(record.success is True for record in self.demos)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (``demoforge inspect --json``)."""
        return {
            "path": str(self.path),
            "task": self.env_name,
            "demos": self.n_demos,
            "total_steps": self.total_steps,
            "successful": self.n_successful,
            "obs_keys": list(self.obs_keys),
            "objects": list(self.object_names),
            "cameras": list(self.cameras),
            "per_demo": [
                {"name": d.name, "steps": d.num_samples, "success": d.success, "source": d.source}
                for d in self.demos
            ],
        }


def _num_samples(group: h5py.Group) -> int:
    if "num_samples" in group.attrs:
        return int(group.attrs["num_samples"])
    for key in ("datagen_info/eef_pose", "actions"):
        item = group.get(key)
        if isinstance(item, h5py.Dataset):
            return int(item.shape[0])
    return 0


def dataset_summary(path: str | os.PathLike[str]) -> DatasetSummary:
    """Summarise the dataset at ``path`` without loading any demo's arrays."""
    records: list[DemoRecord] = []
    obs_keys: set[str] = set()
    objects: dict[str, None] = {}  # insertion-ordered set
    with _open_data(path) as data, _as_dataset_error(f"dataset {path}"):
        env_name = _env_args(data, path)["env_name"]
        for name in _demo_names(data):
            _check(data, name, path)
            group = data[name]
            records.append(
                DemoRecord(name, _num_samples(group), read_success(group), read_source(group))
            )
            obs = group.get("obs")
            if isinstance(obs, h5py.Group):
                obs_keys.update(obs.keys())
            objects.update(dict.fromkeys(read_object_names(group)))
    cameras = sorted(k[: -len(IMAGE_SUFFIX)] for k in obs_keys if k.endswith(IMAGE_SUFFIX))
    return DatasetSummary(
        path=Path(path),
        env_name=env_name,
        n_demos=len(records),
        total_steps=sum(record.num_samples for record in records),
        demos=tuple(records),
        obs_keys=tuple(sorted(obs_keys)),
        object_names=tuple(objects),
        cameras=tuple(cameras),
    )


def dataset_digest(path: str | os.PathLike[str], num_demos: int | None = None) -> str:
    """sha256 (hex) of the demos' arrays, in demo order: equal for equal data, however made.

    Only the arrays count (every dataset of each demo group, by name, its shape, dtype and
    values), not the file's layout or attributes, so a run made again from its seed can be
    checked against a digest recorded before. ``num_demos``: only the first that many.
    """
    digest = hashlib.sha256()
    with _open_data(path) as data:
        for name in _demo_names(data)[:num_demos]:
            for key, array in _arrays(data[name]):
                values = np.ascontiguousarray(array[()])
                digest.update(f"{name}/{key} {values.shape} {values.dtype}".encode())
                digest.update(values.tobytes())
    return digest.hexdigest()


def _arrays(group: h5py.Group) -> list[tuple[str, h5py.Dataset]]:
    """Every dataset below ``group``, by path, sorted."""
    found: list[tuple[str, h5py.Dataset]] = []

    def keep(key: str, item: object) -> None:
        if isinstance(item, h5py.Dataset):
            found.append((key, item))

    group.visititems(keep)
    return sorted(found, key=lambda pair: pair[0])
