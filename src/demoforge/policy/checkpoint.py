"""Policy checkpoints: one torch file with the family, weights, config, statistics, task, RNG.

``sees`` says in words what the policy is given at every step (camera images, the robot's
own state, the ground-truth pose of every object), for anyone who reads the file.

Written atomically (a reader never sees half a checkpoint). Read with ``weights_only=True``:
the file holds tensors and plain data only, so loading runs no code from it. Every failure
to read is one :class:`~demoforge.policy.errors.CheckpointError` naming the file.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from demoforge.data.atomic import write_file_atomic
from demoforge.policy.dataset import DatasetStats, position_dim
from demoforge.policy.errors import CheckpointError, PolicyError
from demoforge.policy.families import build_network, config_from_dict, family_of
from demoforge.policy.features import ActionCodec, ObsLayout
from demoforge.policy.normalize import DeltaScale, Normalizer
from demoforge.policy.trained import TrainedPolicy

FORMAT = "demoforge-policy"
VERSION = 2  # 2: a policy family, a target frame and object offsets
CHECKPOINT_NAME = "policy.pt"


def checkpoint_path(path: str | os.PathLike[str]) -> Path:
    """The checkpoint file of ``path``: the file itself, or ``policy.pt`` in a policy folder."""
    p = Path(path)
    return p / CHECKPOINT_NAME if p.is_dir() else p


def _stats_record(stats: DatasetStats) -> dict[str, Any]:
    return {
        "layout": stats.layout.to_dict(),
        "codec": stats.codec.to_dict(),
        "state_norm": stats.state_norm.to_dict(),
        "action_norm": stats.action_norm.to_dict(),
        "target_norm": stats.target_norm.to_dict(),
        "delta_scale": stats.delta_scale.to_dict(),
        "n_demos": stats.n_demos,
        "n_frames": stats.n_frames,
        "scene_seeds": list(stats.scene_seeds),
    }


def _stats_from(record: Mapping[str, Any]) -> DatasetStats:
    return DatasetStats(
        layout=ObsLayout.from_dict(record["layout"]),
        codec=ActionCodec.from_dict(record["codec"]),
        state_norm=Normalizer.from_dict(record["state_norm"]),
        action_norm=Normalizer.from_dict(record["action_norm"]),
        target_norm=Normalizer.from_dict(record["target_norm"]),
        delta_scale=DeltaScale.from_dict(record["delta_scale"]),
        n_demos=int(record["n_demos"]),
        n_frames=int(record["n_frames"]),
        scene_seeds=tuple(int(s) for s in record["scene_seeds"]),
    )


def save_checkpoint(path: str | os.PathLike[str], policy: TrainedPolicy) -> Path:
    """Write ``policy`` to ``path`` atomically; return the path."""
    target = Path(path)
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "task": policy.task,
        "family": family_of(policy.config).name,
        "config": policy.config.to_dict(),
        "sees": policy.layout.sees(),
        "stats": _stats_record(policy.stats),
        "obs_dim": policy.layout.state_dim,
        "action_dim": policy.stats.codec.dim,
        "training": dict(policy.training),
        "state_dict": policy.model.deployed_state_dict(),
    }
    write_file_atomic(target, lambda handle: torch.save(payload, handle))
    return target


def _read(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise CheckpointError(f"policy checkpoint {path} not found; train one with demoforge train")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for damaged files; all mean the same
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(
            f"policy checkpoint {path} is not readable (corrupt or truncated?): {reason}"
        ) from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a demoforge policy checkpoint (no {FORMAT!r} tag)")
    if payload.get("version") != VERSION:
        raise CheckpointError(
            f"policy checkpoint {path} has format version {payload.get('version')!r}; "
            f"this demoforge reads version {VERSION}"
        )
    return payload


def load_checkpoint(path: str | os.PathLike[str], task: str | None = None) -> TrainedPolicy:
    """Read the checkpoint at ``path`` (a file or a policy folder).

    With ``task``, the task's observations must fit the network (same objects, so the same
    observation size); a policy trained on ``stack`` also runs ``stack-walking``.
    """
    file = checkpoint_path(path)
    payload = _read(file)
    try:
        config = config_from_dict(str(payload["family"]), payload["config"])
        stats = _stats_from(payload["stats"])
        object_dim = position_dim(stats.layout.task) if config.position_inputs else 0
        model = build_network(
            config, stats.layout.state_dim, stats.codec.dim, torch.Generator(), object_dim
        )
        model.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, ValueError, RuntimeError, PolicyError) as exc:
        reason = str(exc).strip().splitlines()[0]
        raise CheckpointError(f"policy checkpoint {file} is damaged: {reason}") from None
    if int(payload.get("obs_dim", -1)) != stats.layout.state_dim:
        raise CheckpointError(f"policy checkpoint {file} is damaged: its obs_dim disagrees")
    model.eval()
    policy = TrainedPolicy(model, config, stats, str(payload["task"]), payload.get("training", {}))
    if task is not None:
        policy.check_task(task, f"policy checkpoint {file}")
    return policy
