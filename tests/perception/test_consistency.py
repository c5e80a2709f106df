"""Poses stay consistent across a demo: a cube keeps one of its symmetric solutions.

A cube fits its cloud under 24 rotations; a tracker that takes whichever fits a little
better in each frame jumps between them (a "flip") while the cube barely moves. These
tests perceive rendered ``stack`` episodes (the benchmark's cameras and masks) and count
the frames whose rotation jumps more than 30 deg beyond the true change.
"""

from __future__ import annotations

import numpy as np
import pytest

from demoforge.perception.evaluate import CUBE_SYMMETRY, episode_errors, flips
from demoforge.perception.masks import RecordedMasks
from demoforge.perception.pipeline import perceive_episode
from demoforge.perception.registration.register import Backend, RegistrationConfig
from demoforge.perception.sim.blocks import render_block_episode
from demoforge.perception.track import PoseEstimate, TrackerConfig

FLIP = np.radians(30.0)


def check_consistent(seed: int, depth_noise: float) -> None:
    """Zero flips, at most 2 frames left unposed per cube, median errors <= 5 deg and 5 mm."""
    pytest.importorskip("open3d")
    pytest.importorskip("pybullet")
    rendered = render_block_episode("stack", seed=seed, depth_noise=depth_noise)
    config = TrackerConfig(registration=RegistrationConfig(backend=Backend.OPEN3D))
    objects = list(rendered.truth)
    result = perceive_episode(
        rendered.episode, objects, RecordedMasks(), config, np.random.default_rng(seed)
    )
    errors = []
    for name in objects:
        rows, truth = result.results[name], rendered.truth[name]
        posed = sum(isinstance(r, PoseEstimate) for r in rows)
        # fewer posed frames would hide flips behind failures
        assert posed >= len(rows) - 2, [r for r in rows if not isinstance(r, PoseEstimate)]
        assert flips(rows, truth, FLIP) == 0, name
        errors += episode_errors(rows, truth, CUBE_SYMMETRY)
    assert np.degrees(np.median([e.rotation for e in errors])) <= 5.0
    assert 1000.0 * np.median([e.position for e in errors]) <= 5.0


def test_cubes_keep_one_solution_through_an_episode() -> None:
    # seed 1 flipped three times (a quarter turn each) before the tracker kept its solution
    check_consistent(1, 0.0)


@pytest.mark.slow
@pytest.mark.parametrize("depth_noise", [0.0, 0.001])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_benchmark_episodes_have_no_flips(seed: int, depth_noise: float) -> None:
    check_consistent(seed, depth_noise)
