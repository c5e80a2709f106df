"""Rigid registration of two point clouds: global (RANSAC on FPFH features), then ICP.

Both steps have two backends with one interface: open3d's pipelines (the default when
open3d is installed) and a numpy/scipy fallback
(:mod:`demoforge.perception.registration.numpy_backend`).
Clouds are ``(n, 3)`` arrays in one frame (the world) [m]; a result maps ``source`` points
onto ``target`` points (``T_source→target``). :func:`score` measures any candidate transform
the same way whichever backend produced it, so candidates can be compared.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from demoforge.core import Pose
from demoforge.perception.errors import PerceptionError
from demoforge.perception.registration.base import (
    Backend,
    Points,
    Registration,
    RegistrationBackend,
    RegistrationConfig,
)


def backend_of(config: RegistrationConfig) -> RegistrationBackend:
    """The backend module the config names (imported now: open3d loads only when chosen)."""
    if config.resolved_backend() is Backend.OPEN3D:
        from demoforge.perception.registration import open3d_backend

        return open3d_backend
    from demoforge.perception.registration import numpy_backend

    return numpy_backend


def voxel_downsample(points: Points, voxel_size: float) -> Points:
    """The mean of the points in each occupied voxel of edge ``voxel_size`` [m]."""
    if len(points) == 0:
        return points.reshape(0, 3)
    keys = np.floor(points / voxel_size).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, inverse.reshape(-1), points)
    return np.asarray(sums / counts[:, None])


def score(source: Points, target: Points, transform: Pose, distance: float) -> Registration:
    """Fitness and inlier RMSE of ``transform`` (see :class:`Registration`)."""
    moved = transform.transform_points(source)
    gaps, _ = cKDTree(target).query(moved, distance_upper_bound=distance)
    inliers = gaps[np.isfinite(gaps)]
    fitness = len(inliers) / max(len(source), 1)
    rmse = float(np.sqrt(np.mean(inliers**2))) if len(inliers) else float("inf")
    return Registration(transform, float(fitness), rmse)


def register(
    source: Points,
    target: Points,
    config: RegistrationConfig,
    rng: np.random.Generator,
    *,
    starts: tuple[Pose, ...] = (),
) -> list[Registration]:
    """ICP-refined candidates: from global registration, then from each of ``starts``.

    ICP runs coarse to fine: on the global grid first (it pulls in parts a start misplaces
    by more than the fine pair distance), then on the fine grid.

    Every candidate is scored on the downsampled clouds with :func:`score`; the caller picks
    (see :func:`demoforge.perception.track.choose`). Raises :class:`PerceptionError` when a
    cloud has fewer than 3 points.
    """
    source, target = np.asarray(source, dtype=np.float64), np.asarray(target, dtype=np.float64)
    fine = [voxel_downsample(c, config.voxel_size) for c in (source, target)]
    coarse = [voxel_downsample(c, config.global_voxel_size) for c in (source, target)]
    if min(len(c) for c in coarse) < 3:
        raise PerceptionError(
            f"registration needs at least 3 points per cloud after downsampling to "
            f"{config.global_voxel_size} m, got {len(coarse[0])} (source) and "
            f"{len(coarse[1])} (target)"
        )
    backend = backend_of(config)
    found = backend.register_global(coarse[0], coarse[1], config, int(rng.integers(2**31 - 1)))
    results = []
    for start in (found, *starts):
        rough = backend.refine(coarse[0], coarse[1], start, config.global_voxel_size, config)
        refined = backend.refine(fine[0], fine[1], rough, config.voxel_size, config)
        results.append(score(fine[0], fine[1], refined, config.icp_distance))
    return results
