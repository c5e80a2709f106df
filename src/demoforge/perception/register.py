"""Rigid registration of two point clouds: global (RANSAC on FPFH features), then ICP.

Both steps have two backends with one interface: open3d's pipelines (the default when
open3d is installed) and a numpy/scipy fallback (:mod:`demoforge.perception.register_numpy`).
Clouds are ``(n, 3)`` arrays in one frame (the world) [m]; a result maps ``source`` points
onto ``target`` points (``T_source→target``). :func:`score` measures any candidate transform
the same way whichever backend produced it, so candidates can be compared.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from demoforge.core import Pose
from demoforge.perception.deps import have_open3d
from demoforge.perception.errors import PerceptionError

Points = NDArray[np.float64]


class Backend(StrEnum):
    """Which library registers: ``auto`` is open3d when it is installed, else numpy."""

    AUTO = "auto"
    OPEN3D = "open3d"
    NUMPY = "numpy"


@dataclass(frozen=True)
class RegistrationConfig:
    """Scales [m] and budgets of registration.

    Global registration works on clouds downsampled to ``global_voxel_size``: normals use
    ``normal_radius``, FPFH features ``feature_radius``, RANSAC accepts a correspondence
    within ``ransac_distance`` (all multiples of ``global_voxel_size``). ICP works on the
    finer ``voxel_size`` grid and pairs points within ``icp_distance`` (a multiple of it).
    """

    voxel_size: float = 0.003
    global_voxel_size: float = 0.006
    normal_radius_factor: float = 2.5
    feature_radius_factor: float = 6.0
    ransac_distance_factor: float = 1.5
    icp_distance_factor: float = 2.0
    ransac_iterations: int = 2000
    ransac_confidence: float = 0.999
    icp_iterations: int = 60
    backend: Backend = Backend.AUTO

    def __post_init__(self) -> None:
        if not (self.voxel_size > 0.0 and self.global_voxel_size > 0.0):
            raise PerceptionError(
                f"voxel sizes must be positive [m], got voxel_size {self.voxel_size}, "
                f"global_voxel_size {self.global_voxel_size}"
            )
        for name in ("normal_radius_factor", "feature_radius_factor", "icp_distance_factor"):
            if not getattr(self, name) > 0.0:
                raise PerceptionError(f"{name} must be positive, got {getattr(self, name)}")
        if self.ransac_iterations < 1 or self.icp_iterations < 1:
            raise PerceptionError(
                f"iteration budgets must be >= 1, got ransac {self.ransac_iterations}, "
                f"icp {self.icp_iterations}"
            )

    @property
    def normal_radius(self) -> float:
        """Neighbourhood radius of normal estimation for global registration [m]."""
        return self.global_voxel_size * self.normal_radius_factor

    @property
    def feature_radius(self) -> float:
        """Neighbourhood radius of FPFH features [m]."""
        return self.global_voxel_size * self.feature_radius_factor

    @property
    def ransac_distance(self) -> float:
        """Inlier distance of RANSAC [m]."""
        return self.global_voxel_size * self.ransac_distance_factor

    @property
    def icp_distance(self) -> float:
        """Largest pair distance of ICP and of :func:`score` [m]."""
        return self.voxel_size * self.icp_distance_factor

    def resolved_backend(self) -> Backend:
        """The backend ``auto`` stands for on this machine."""
        if self.backend is Backend.AUTO:
            return Backend.OPEN3D if have_open3d() else Backend.NUMPY
        return self.backend


@dataclass(frozen=True, eq=False)
class Registration:
    """A transform ``T_source→target`` and how well it fits.

    ``fitness``: fraction of source points with a target point within the ICP distance;
    ``rmse`` [m]: root-mean-square distance of those pairs.
    """

    transform: Pose
    fitness: float
    rmse: float


class RegistrationBackend(Protocol):
    """What a backend provides: global registration and ICP refinement of a start transform."""

    def register_global(
        self, source: Points, target: Points, config: RegistrationConfig, seed: int
    ) -> Pose:
        """A coarse ``T_source→target`` from feature matching, without a start guess."""
        ...

    def refine(
        self, source: Points, target: Points, init: Pose, voxel: float, config: RegistrationConfig
    ) -> Pose:
        """ICP from ``init`` on clouds downsampled to ``voxel`` [m].

        Pairs lie within ``voxel * icp_distance_factor``, normals span
        ``voxel * normal_radius_factor``.
        """
        ...


def backend_of(config: RegistrationConfig) -> RegistrationBackend:
    """The backend module the config names."""
    if config.resolved_backend() is Backend.OPEN3D:
        from demoforge.perception import register_open3d

        return register_open3d
    from demoforge.perception import register_numpy

    return register_numpy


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
