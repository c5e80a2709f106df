"""A vision policy's image encoder, pretrained on scenes the simulator draws: where things are.

No demos and no actions: the task's env samples ``scenes`` scenes and draws each one's first
observation with the policy's camera; the encoder and the position head learn every object's
position from those images (:func:`~demoforge.policy.dataset.position_targets`' units), with
the random shift training uses. ACT starts from an ImageNet-pretrained backbone, which this
machine cannot download; a task's own scenes are what a simulator offers instead, many more
of them than any demo count (25 demos are 25 scenes).
"""

from __future__ import annotations

import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from itertools import repeat

import numpy as np
import torch
from numpy.typing import NDArray

from demoforge.envs import make_env
from demoforge.envs.registry import camera_options, task_spec
from demoforge.policy.dataset import scaled_positions
from demoforge.policy.image_encoder import prepare_images, random_shift
from demoforge.policy.mlp.model import ChunkMLP

PRETRAIN_STREAM = 0x5EED_1A6E
"""Mixed into the scene seeds, apart from every evaluation's (``EVAL_STREAM``)."""


@dataclass(frozen=True)
class SceneImages:
    """Images ``(N, 3, S, S)`` uint8 of ``N`` scenes and their object positions ``(N, 3n)``."""

    images: torch.Tensor
    positions: torch.Tensor


def scene_seeds(seed: int, n: int) -> list[int]:
    """The ``n`` scene seeds of pretraining seed ``seed``: a stream of their own."""
    return [
        int(np.random.SeedSequence([seed, PRETRAIN_STREAM, j]).generate_state(1)[0])
        for j in range(n)
    ]


def draw_scenes(
    task: str,
    camera: str,
    frame_shape: tuple[int, int],
    image_size: int,
    n: int,
    seed: int,
    workers: int = 1,
) -> SceneImages:
    """The first observation of ``n`` sampled scenes of ``task``, drawn by ``camera``.

    ``frame_shape``: ``(height, width)`` [px] the camera draws at (the training data's);
    ``workers``: processes drawing them, each a contiguous share of the seeds. Each scene
    comes from its own seed, so any number of workers draws the same images.
    """
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    seeds = scene_seeds(seed, n)
    workers = min(workers, max(n, 1))
    if workers == 1:
        drawn = [_draw_share(task, camera, frame_shape, seeds)]
    else:
        shares = [seeds[i * n // workers : (i + 1) * n // workers] for i in range(workers)]
        context = multiprocessing.get_context("spawn")  # pybullet and torch are not fork-safe
        with ProcessPoolExecutor(workers, mp_context=context) as pool:
            drawn = list(pool.map(_draw_share, repeat(task), repeat(camera), repeat(frame_shape),
                                  shares))  # fmt: skip
    return SceneImages(
        prepare_images(np.concatenate([frames for frames, _ in drawn]), image_size),
        torch.from_numpy(
            scaled_positions(np.concatenate([positions for _, positions in drawn]), task)
        ).float(),
    )


def _draw_share(
    task: str, camera: str, frame_shape: tuple[int, int], seeds: list[int]
) -> tuple[NDArray[np.uint8], NDArray[np.float64]]:
    """The frames ``(len(seeds), H, W, 3)`` of these scene seeds and their objects' positions."""
    height, width = frame_shape
    env = make_env(task, render_on_reset=True, image_size=(width, height),
                   **camera_options((camera,)))  # fmt: skip
    spec = task_spec(task)
    frames: list[NDArray[np.uint8]] = []
    positions: list[NDArray[np.float64]] = []
    try:
        for scene_seed in seeds:
            obs = env.reset(scene_seed)
            frames.append(np.asarray(obs.images[camera]))
            names = spec.objects_by_role(env.scene.params)  # as the demos' targets
            positions.append(np.concatenate([obs.object_poses[k].position for k in names]))
    finally:
        env.close()
    return np.stack(frames), np.stack(positions)


def pretrain_encoder(
    model: ChunkMLP,
    scenes: SceneImages,
    steps: int,
    batch_size: int,
    lr: float,
    image_shift: int,
    generator: torch.Generator,
) -> list[float]:
    """Train ``model``'s image encoder and position head on ``scenes``; the loss per step."""
    parameters = [p for name, p in model.named_parameters()
                  if name.split(".", 1)[0] in ("image_encoder", "position_head")]  # fmt: skip
    optimizer = torch.optim.AdamW(parameters, lr=lr)
    model.train()
    losses: list[float] = []
    per_epoch = math.ceil(len(scenes.images) / batch_size)
    order = torch.randperm(len(scenes.images), generator=generator)
    for step in range(steps):
        if step % per_epoch == 0 and step:
            order = torch.randperm(len(scenes.images), generator=generator)
        rows = order[(step % per_epoch) * batch_size : (step % per_epoch + 1) * batch_size]
        images = random_shift(scenes.images[rows], image_shift, generator)
        loss = model.position_loss(images, scenes.positions[rows])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
    return losses
