"""Fixtures of the perception tests: a small rendered mug episode (MuJoCo, offscreen)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from demoforge.perception.sim.blocks import RenderedEpisode, RigConfig

os.environ.setdefault("MUJOCO_GL", "egl")

SMALL_RIG = RigConfig(width=160, height=120, distance=0.45)


@pytest.fixture(scope="session")
def mug_episode() -> RenderedEpisode:
    """Six frames of the mug path seen by three 160x120 depth cameras."""
    pytest.importorskip("mujoco")
    from demoforge.perception.sim.mug import render_mug_episode

    return render_mug_episode(6, rig=SMALL_RIG)


@pytest.fixture(scope="session")
def tiny_model_dirs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Folders holding a TINY RANDOM Grounding DINO and SAM (stand-ins: plumbing only)."""
    pytest.importorskip("transformers")
    pytest.importorskip("torch")
    from .tiny_models import save_tiny_grounding_dino, save_tiny_sam

    root = tmp_path_factory.mktemp("tiny-models")
    return save_tiny_grounding_dino(root / "grounding-dino"), save_tiny_sam(root / "sam")
