"""Export to the robomimic layout: a copy through :class:`DatasetWriter`, plus ``next_obs``.

demoforge's own files already use robomimic's layout (``data/demo_<i>/{actions, rewards,
dones, obs/...}``, ``mask/{train, valid, successful}``, ``data.attrs["env_args"]``), so the
export re-writes every demo through the same writer (fresh ``rewards``, ``dones`` and a new
train/valid split drawn from ``seed``) and adds what robomimic's offline-RL algorithms read
and demoforge does not store: ``next_obs/<key>``, the observation after each step (the
last step repeats its own observation, as the episode ends there).

robomimic's observation keys are the datasets under ``obs/``: ``robot0_eef_pos`` (3),
``robot0_eef_quat`` (4, ``xyzw``), ``robot0_gripper_qpos`` (2), ``object`` (7 per object)
and ``<camera>_image`` (uint8 HWC); list the ones a policy uses in its robomimic config
(``observation.modalities.obs.low_dim`` / ``.rgb``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from demoforge.data.hdf5_codec import IMAGE_SUFFIX, attr_text
from demoforge.data.hdf5_layout import iter_demos
from demoforge.data.hdf5_writer import DatasetWriter
from demoforge.errors import DatasetError

DATASET_NAME = "demos.hdf5"


def _env_kwargs(source: Path) -> dict[str, Any]:
    with h5py.File(source, "r") as handle:
        text = attr_text(handle["data"], "env_args")
    env_args = json.loads(text) if text else {}
    kwargs = env_args.get("env_kwargs", {})
    return dict(kwargs) if isinstance(kwargs, dict) else {}


def shifted_next(values: np.ndarray) -> np.ndarray:
    """``next[t] = values[t + 1]``; the last step repeats ``values[-1]`` (the episode ends)."""
    if len(values) == 0:
        return values.copy()
    return np.concatenate([values[1:], values[-1:]], axis=0)


def add_next_obs(path: Path) -> None:
    """Add ``next_obs/<key>`` beside every demo's ``obs/<key>`` in the file at ``path``."""
    with h5py.File(path, "a") as handle:
        for name, group in handle["data"].items():
            obs = group.get("obs")
            if not isinstance(obs, h5py.Group):
                raise DatasetError(f"{path}: demo {name!r} has no 'obs' group")
            next_obs = group.require_group("next_obs")
            for key, item in obs.items():
                values = np.asarray(item[()])
                if key.endswith(IMAGE_SUFFIX):
                    next_obs.create_dataset(
                        key,
                        data=shifted_next(values),
                        chunks=(1, *values.shape[1:]),
                        compression="gzip",
                    )
                else:
                    next_obs.create_dataset(key, data=shifted_next(values))


def write_robomimic(
    source: Path,
    folder: Path,
    *,
    seed: int = 0,
    next_obs: bool = True,
    on_demo: Callable[[], None] | None = None,
) -> Path:
    """Write ``folder/demos.hdf5`` (``folder`` is created) from the dataset at ``source``.

    ``on_demo`` is called after each demo is copied.
    """
    try:
        folder.mkdir(parents=True)
    except OSError as exc:
        raise DatasetError(f"cannot create the export folder {folder}: {exc}") from exc
    path = folder / DATASET_NAME
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    with DatasetWriter(path, _env_kwargs(source), rng) as writer:
        for demo in iter_demos(source):
            writer.add(demo)
            if on_demo is not None:
                on_demo()
    if next_obs:
        add_next_obs(path)
    return path
