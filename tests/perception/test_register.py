from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoforge.core import Pose
from demoforge.perception.errors import PerceptionError
from demoforge.perception.registration.numpy_backend import fit_rigid
from demoforge.perception.registration.register import (
    Backend,
    RegistrationConfig,
    register,
    score,
    voxel_downsample,
)


def mug_surface(rng: np.random.Generator, n: int = 2500) -> np.ndarray:
    """Points on a closed cylinder with a handle near its top: no rotation maps it onto itself."""
    angle, z = rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 0.1, n)
    wall = np.stack([0.04 * np.cos(angle), 0.04 * np.sin(angle), z], axis=1)
    handle = rng.uniform([0.04, -0.006, 0.05], [0.07, 0.006, 0.09], (500, 3))
    r, a = 0.04 * np.sqrt(rng.uniform(0, 1, 600)), rng.uniform(0, 2 * np.pi, 600)
    bottom = np.stack([r * np.cos(a), r * np.sin(a), np.zeros(600)], axis=1)
    return np.concatenate([wall, handle, bottom])


MOTION = Pose(np.array([0.05, -0.03, 0.01]), Rotation.from_euler("zx", [50, 10], degrees=True))

BACKENDS = [Backend.NUMPY, Backend.OPEN3D]


@pytest.mark.parametrize("backend", BACKENDS)
def test_registration_recovers_a_known_motion(backend: Backend) -> None:
    if backend is Backend.OPEN3D:
        pytest.importorskip("open3d")
    rng = np.random.default_rng(0)
    source = mug_surface(rng)
    target = MOTION.transform_points(mug_surface(rng))  # other samples of the same surface
    config = RegistrationConfig(backend=backend, ransac_iterations=2000)
    best = max(register(source, target, config, rng), key=lambda r: r.fitness)
    angle = (best.transform.rotation.inv() * MOTION.rotation).magnitude()
    assert np.degrees(angle) < 2.0
    assert np.linalg.norm(best.transform.position - MOTION.position) < 0.003
    assert best.fitness > 0.9


def test_icp_from_a_nearby_start_converges_in_the_fallback() -> None:
    rng = np.random.default_rng(1)
    source = mug_surface(rng)
    target = MOTION.transform_points(source)
    start = Pose(
        MOTION.position + 0.004, MOTION.rotation * Rotation.from_euler("z", 6, degrees=True)
    )
    config = RegistrationConfig(backend=Backend.NUMPY, ransac_iterations=1)
    refined = register(source, target, config, rng, starts=(start,))[-1]
    assert np.degrees((refined.transform.rotation.inv() * MOTION.rotation).magnitude()) < 0.5


def test_fit_rigid_is_exact_on_paired_points() -> None:
    rng = np.random.default_rng(2)
    points = rng.normal(size=(10, 3))
    fitted = fit_rigid(points, MOTION.transform_points(points))
    assert fitted.isclose(MOTION, atol_m=1e-9, atol_rad=1e-9)


def test_score_counts_points_within_the_distance() -> None:
    source = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    target = np.array([[0.0, 0, 0.001], [5.0, 0, 0]])
    result = score(source, target, Pose.identity(), 0.01)
    assert result.fitness == 0.5 and result.rmse == pytest.approx(0.001)


def test_voxel_downsample_keeps_one_mean_per_voxel() -> None:
    points = np.array([[0.001, 0.001, 0.001], [0.002, 0.002, 0.002], [0.011, 0, 0]])
    down = voxel_downsample(points, 0.01)
    assert sorted(map(tuple, down.round(4))) == [(0.0015, 0.0015, 0.0015), (0.011, 0.0, 0.0)]


def test_too_small_clouds_are_refused_with_the_counts() -> None:
    config = RegistrationConfig(backend=Backend.NUMPY)
    with pytest.raises(PerceptionError, match=r"got 1 \(source\) and 1 \(target\)"):
        register(np.zeros((5, 3)), np.ones((5, 3)), config, np.random.default_rng(0))
