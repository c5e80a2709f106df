"""Shared fixtures of the policy tests: a small generated stack run (also with images), and
synthetic demos."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from demoforge.core import Demo, Pose, Scene

SourceFile = Callable[[str, int], Path]


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread() -> None:
    """Tiny networks run fastest on one thread, and do not stall when the CPU is shared."""
    try:
        import torch
    except ImportError:
        return
    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def stack_run(source_file: SourceFile, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A generation run folder with 4 stack demos made from one scripted source demo."""
    from demoforge.generate.config import GenerateConfig
    from demoforge.generate.loop import generate

    out = tmp_path_factory.mktemp("policy") / "run"
    result = generate(
        GenerateConfig(task="stack", source=source_file("stack", 0), out=out, num_demos=4)
    )
    assert result.complete, result.message
    return out


IMAGE_SIZE = 32  # [px] of the overview images of stack_images: small, for fast tests


@pytest.fixture(scope="session")
def stack_images(stack_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``stack_run``'s demos with overview images drawn at ``IMAGE_SIZE`` px, by replay."""
    from demoforge.data.render import render_dataset

    out = tmp_path_factory.mktemp("images") / "demos.hdf5"
    render_dataset(stack_run / "demos.hdf5", out, "overview", size=(IMAGE_SIZE, IMAGE_SIZE))
    return out


def synthetic_demo(
    seed: int, steps: int = 30, task: str = "stack", image_size: int | None = None
) -> Demo:
    """A smooth made-up demo of ``task`` (no simulator): for tests of the data path.

    With ``image_size``, it has random overview frames of that many px a side.
    """
    from demoforge.envs.registry import task_spec

    rng = np.random.default_rng(seed)
    names = task_spec(task).object_names
    t = np.linspace(0.0, 1.0, steps)[:, None]
    start, end = rng.uniform(-0.2, 0.2, 3), rng.uniform(-0.2, 0.2, 3)
    pos = start + (end - start) * t
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (steps, 1))
    eef = np.concatenate([pos, quat], axis=1)
    gripper = np.where(t[:, 0] > 0.5, 1.0, -1.0)
    actions = np.concatenate([pos + 0.01, quat, gripper[:, None]], axis=1)
    objects = {
        n: np.tile(np.concatenate([rng.uniform(-0.2, 0.2, 3), [0, 0, 0, 1]]), (steps, 1))
        for n in names
    }
    scene = Scene(task, {n: Pose.from_pos_quat(v[0]) for n, v in objects.items()}, seed=seed)
    return Demo(
        task=task,
        scene=scene,
        eef_poses=eef,
        gripper_widths=np.where(gripper > 0, 0.04, 0.08),
        actions=actions,
        object_poses=objects,
        success=True,
        source="synthetic",
        images={}
        if image_size is None
        else {"overview": rng.integers(0, 256, (steps, image_size, image_size, 3), np.uint8)},
    )


def train_steps(model: Any, batch: Any, generator: Any, steps: int, lr: float) -> list[Any]:
    """``steps`` Adam steps of ``model`` on one ``batch``: every step's loss terms, detached."""
    import torch

    optimizer = torch.optim.Adam(model.parameters(), lr=lr)
    history = []
    for _ in range(steps):
        terms = model.loss(batch, generator)
        optimizer.zero_grad()
        terms.total.backward()
        optimizer.step()
        history.append(type(terms)(*(t.detach() for t in terms)))
    return history
