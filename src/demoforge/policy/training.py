"""Train a policy on a generated dataset: ``demoforge train`` (an entry point).

:func:`train_policy` is an entry point: it seeds torch's global RNG (dropout draws from it)
from ``config.seed``; every other random choice (initial weights, batch order, observation
noise, the CVAE's latent noise) comes from one ``torch.Generator`` seeded the same way. The
checkpoint keeps both RNG states. The family (:mod:`demoforge.policy.families`) is the
config's; its network provides the loss.

Output folder ``OUT/``: ``policy.pt`` (the checkpoint), ``loss.json`` and ``loss.csv`` (the
loss curve per epoch) and ``loss.png`` (its plot).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import torch
from pydantic import BaseModel, ConfigDict, Field, InstanceOf, model_validator

from demoforge.data.hdf5_layout import dataset_summary
from demoforge.policy.checkpoint import CHECKPOINT_NAME, save_checkpoint
from demoforge.policy.config import PolicyConfig
from demoforge.policy.curves import EpochStats, write_curve
from demoforge.policy.dataset import (
    ChunkData,
    EEFShift,
    build_chunk_data,
    fit_statistics,
    load_training_demos,
    missing_images,
    observation_layout,
    position_dim,
    without_idle_steps,
)
from demoforge.policy.deps import require_pyplot
from demoforge.policy.errors import PolicyError
from demoforge.policy.families import DEFAULT_FAMILY, build_network, policy_family
from demoforge.policy.image_encoder import random_shift
from demoforge.policy.mlp.model import ChunkMLP
from demoforge.policy.network import PolicyNetwork
from demoforge.policy.trained import TrainedPolicy

DEFAULT_EEF_SHIFT = 0.01
"""[m] Std of the corrective EE shift (:class:`~demoforge.policy.dataset.EEFShift`): on stack
at 100 demos it lifted IL alone from 44 to 80 % (benchmarks/results/il-ablation.md)."""
DEFAULT_IMAGE_SHIFT = 4
"""[px] A policy that reads images sees each training image moved by up to this many pixels
each way (:func:`~demoforge.policy.image_encoder.random_shift`; DrQ's 4 at 84 px)."""
PRETRAIN_STEPS = 2000
"""Steps of the image encoder's pretraining on drawn scenes (``pretrain_scenes``)."""
WARMUP_FRACTION = 0.02  # of all optimiser steps: linear warm-up, then cosine decay
FINAL_LR_FRACTION = 0.1


def _default_policy() -> PolicyConfig:
    return policy_family(DEFAULT_FAMILY).config()


class TrainConfig(BaseModel):
    """Everything that decides what a training run does.

    ``num_demos``: the first that many successful demos of ``data`` (all by default);
    ``eef_shift``: std [m] of the corrective augmentation
    (:class:`~demoforge.policy.dataset.EEFShift`; 0: none); ``keep_idle``: train on the
    demos' idle steps too (they are dropped by default:
    :func:`~demoforge.policy.dataset.active_steps`);
    ``image_shift``: the largest random shift [px] of a training image (0: none; only for
    a policy that reads images); ``epochs``: passes over the data; ``steps``: optimiser
    steps (rounded up to whole epochs). Given neither, a run takes the policy family's
    ``default_epochs`` epochs and at least its ``min_steps`` steps
    (:class:`~demoforge.policy.config.PolicyConfig`). ``obs_noise``: std of the Gaussian noise
    added to the normalised training states; ``lr_schedule``: ``cosine`` (linear warm-up,
    then cosine decay to a tenth) or ``constant``; ``threads``: torch's CPU threads
    (``None``: torch's default). One by default: on a shared CPU a second thread makes every
    step wait for a core (measured 13x slower on a busy 2-core machine). ``pretrain_scenes``:
    before it sees a demo, a vision policy's image encoder learns where every object is in
    that many scenes the task's env samples and draws (in as many processes as ``threads``),
    for ``pretrain_steps`` steps
    (:mod:`~demoforge.policy.pretrain`; 0: none; ``None``: the family's
    ``default_pretrain_scenes``, 10,000 for the vision policy, 0 for the others).
    """

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True)

    data: Path
    out: Path
    num_demos: int | None = Field(default=None, ge=1)
    epochs: int | None = Field(default=None, ge=1)
    steps: int | None = Field(default=None, ge=1)
    seed: int = Field(default=0, ge=0)
    batch_size: int = Field(default=256, ge=1)
    lr: float = Field(default=1e-3, gt=0.0)
    lr_schedule: Literal["cosine", "constant"] = "cosine"
    weight_decay: float = Field(default=1e-4, ge=0.0)
    grad_clip: float = Field(default=10.0, gt=0.0)
    obs_noise: float = Field(default=0.0, ge=0.0, allow_inf_nan=False)
    eef_shift: float = Field(default=DEFAULT_EEF_SHIFT, ge=0.0, allow_inf_nan=False)
    image_shift: int = Field(default=DEFAULT_IMAGE_SHIFT, ge=0)
    keep_idle: bool = False
    pretrain_scenes: int | None = Field(default=None, ge=0)
    pretrain_steps: int = Field(default=PRETRAIN_STEPS, ge=1)
    threads: int | None = Field(default=1, ge=1)
    policy: InstanceOf[PolicyConfig] = Field(default_factory=_default_policy)
    force: bool = False

    @model_validator(mode="after")
    def _one_length(self) -> TrainConfig:
        if self.epochs is not None and self.steps is not None:
            raise ValueError("give epochs or steps, not both")
        if self.pretrain_scenes and not self.policy.use_images:
            raise ValueError("pretrain_scenes pretrains an image encoder: the policy reads none")
        if self.pretrain_scenes and not self.policy.has_position_head:
            raise ValueError(
                f"pretrain_scenes trains a position head, which --policy {self.policy.family} "
                "has not (the mlp and vision policies have)"
            )
        if self.policy.position_inputs and not (
            self.scenes_to_pretrain or self.policy.object_position_loss > 0.0
        ):
            raise ValueError(
                "position_inputs read a position head nothing trains: give pretrain_scenes or "
                "an object_position_loss"
            )
        return self

    @property
    def scenes_to_pretrain(self) -> int:
        """``pretrain_scenes``, or the family's default where it is not given."""
        if self.pretrain_scenes is not None:
            return self.pretrain_scenes
        return self.policy.default_pretrain_scenes if self.policy.use_images else 0

    def epochs_for(self, steps_per_epoch: int) -> int:
        """Passes over data of ``steps_per_epoch`` minibatches this run takes."""
        if self.epochs is not None:
            return self.epochs
        if self.steps is not None:
            return math.ceil(self.steps / steps_per_epoch)
        policy = self.policy
        return max(policy.default_epochs, math.ceil(policy.min_steps / steps_per_epoch))


@dataclass(frozen=True)
class TrainResult:
    """Where the outputs are and how training went (``samples_per_s``: training throughput).

    ``sees``: what the policy is given at every step, in words; ``pretrain_seconds``: the
    image encoder's pretraining, drawing its scenes included (``seconds`` is after it).
    """

    out: Path
    checkpoint: Path
    curve: tuple[EpochStats, ...]
    epochs: int
    n_demos: int
    n_frames: int
    seconds: float
    samples_per_s: float
    sees: str
    pretrain_seconds: float = 0.0


EpochHook = Callable[[EpochStats, int], None]
"""Called after every epoch with its statistics and the number of epochs of the run."""


def _learning_rate(step: int, total: int, base: float, schedule: str) -> float:
    if schedule == "constant":
        return base
    warmup = max(1, int(WARMUP_FRACTION * total))
    if step < warmup:
        return base * (step + 1) / warmup
    progress = (step - warmup) / max(1, total - warmup)
    cosine = 0.5 * (1.0 + math.cos(math.pi * min(progress, 1.0)))
    return base * (FINAL_LR_FRACTION + (1.0 - FINAL_LR_FRACTION) * cosine)


def _prepare_out(config: TrainConfig) -> None:
    if (config.out / CHECKPOINT_NAME).exists() and not config.force:
        raise PolicyError(f"{config.out} already holds a policy; pass --force to replace it")
    if config.out.exists() and not config.out.is_dir():
        raise PolicyError(f"--out {config.out} is a file; it must be a folder")
    try:
        config.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PolicyError(f"cannot create the policy folder {config.out}: {exc}") from None


def _epoch(
    model: PolicyNetwork,
    data: ChunkData,
    optimizer: torch.optim.Optimizer,
    schedule: tuple[int, int],
    config: TrainConfig,
    generator: torch.Generator,
    shift: EEFShift | None,
) -> tuple[float, float, float]:
    """One pass over ``data`` in a random order; the mean (loss, l1, kl) over samples."""
    model.train()
    step, total = schedule
    order = torch.randperm(len(data), generator=generator)
    sums, seen = [0.0, 0.0, 0.0], 0
    for start in range(0, len(data), config.batch_size):
        batch = data.batch(order[start : start + config.batch_size])
        if shift is not None:
            batch = shift.apply(batch, generator)
        if batch.images is not None:
            moved = random_shift(batch.images, config.image_shift, generator)
            batch = batch._replace(images=moved)
        if config.obs_noise > 0.0:
            noise = torch.randn(batch.states.shape, generator=generator) * config.obs_noise
            batch = batch._replace(states=batch.states + noise)
        for group in optimizer.param_groups:
            group["lr"] = _learning_rate(step, total, config.lr, config.lr_schedule)
        terms = model.loss(batch, generator)
        optimizer.zero_grad(set_to_none=True)
        terms.total.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
        optimizer.step()
        n = len(batch.states)
        for i, value in enumerate(terms):
            sums[i] += float(value.detach()) * n
        seen += n
        step += 1
    return sums[0] / seen, sums[1] / seen, sums[2] / seen


def train_policy(config: TrainConfig, on_epoch: EpochHook | None = None) -> TrainResult:
    """Train on the first ``config.num_demos`` demos of ``config.data``; write ``config.out``."""
    require_pyplot()  # fail before training, not after it
    summary, policy = dataset_summary(config.data), config.policy
    if policy.use_images and policy.camera not in summary.cameras:  # before any demo is read
        raise missing_images(policy, str(config.data), summary.cameras, str(config.data))
    _prepare_out(config)
    if config.threads is not None:
        torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)  # the entry point seeds the global RNG (dropout)
    generator = torch.Generator().manual_seed(config.seed)
    demos = load_training_demos(config.data, config.num_demos)
    if not config.keep_idle:
        demos = [without_idle_steps(d) for d in demos]
    layout = observation_layout(summary.env_name, policy, demos)
    stats = fit_statistics(demos, layout, policy)
    data = build_chunk_data(demos, stats, policy)
    learns_positions = policy.object_position_loss > 0.0 or config.scenes_to_pretrain > 0
    learns_positions |= policy.position_inputs
    object_dim = position_dim(summary.env_name) if learns_positions else 0
    model = build_network(policy, layout.state_dim, stats.codec.dim, generator, object_dim)
    pretrained: list[float] = []
    pretrain_start = time.perf_counter()
    if config.scenes_to_pretrain:
        from demoforge.policy.pretrain import draw_scenes, pretrain_encoder

        assert isinstance(model, ChunkMLP) and layout.image_shape is not None
        scenes = draw_scenes(summary.env_name, policy.camera, layout.image_shape,
                             policy.image_size, config.scenes_to_pretrain, config.seed,
                             workers=config.threads or os.cpu_count() or 1)  # fmt: skip
        pretrained = pretrain_encoder(model, scenes, config.pretrain_steps, config.batch_size,
                                      config.lr, config.image_shift, generator)  # fmt: skip
    optimizer = torch.optim.AdamW(
        model.parameters(), lr=config.lr, weight_decay=config.weight_decay
    )
    shift = EEFShift.for_data(stats, config.eef_shift) if config.eef_shift > 0 else None
    steps_per_epoch = math.ceil(len(data) / config.batch_size)
    epochs = config.epochs_for(steps_per_epoch)
    total = steps_per_epoch * epochs
    curve: list[EpochStats] = []
    start = time.perf_counter()
    for epoch in range(epochs):
        epoch_start = time.perf_counter()
        loss, l1, kl = _epoch(
            model, data, optimizer, (epoch * steps_per_epoch, total), config, generator, shift
        )
        stats_row = EpochStats(epoch + 1, loss, l1, kl, time.perf_counter() - epoch_start)
        curve.append(stats_row)
        if on_epoch is not None:
            on_epoch(stats_row, epochs)
    seconds = time.perf_counter() - start
    model.eval()
    training: dict[str, Any] = {
        "data": str(config.data),
        "epochs": epochs,
        "steps": total,
        "seed": config.seed,
        "batch_size": config.batch_size,
        "lr": config.lr,
        "lr_schedule": config.lr_schedule,
        "eef_shift": config.eef_shift,
        "image_shift": config.image_shift,
        "obs_noise": config.obs_noise,
        "keep_idle": config.keep_idle,
        "pretrain_scenes": config.scenes_to_pretrain,
        "pretrain_steps": config.pretrain_steps if config.scenes_to_pretrain else 0,
        "pretrain_final_loss": pretrained[-1] if pretrained else None,
        "pretrain_seconds": start - pretrain_start,
        "num_demos": stats.n_demos,
        "final_loss": curve[-1].loss,
        "seconds": seconds,
        "rng": {"torch_global": torch.get_rng_state(), "generator": generator.get_state()},
    }
    trained = TrainedPolicy(model, policy, stats, summary.env_name, training)
    checkpoint = save_checkpoint(config.out / CHECKPOINT_NAME, trained)
    write_curve(config.out, curve)
    return TrainResult(
        config.out,
        checkpoint,
        tuple(curve),
        epochs,
        stats.n_demos,
        stats.n_frames,
        seconds,
        stats.n_frames * epochs / seconds if seconds > 0 else float("inf"),
        layout.sees(),
        start - pretrain_start,
    )
