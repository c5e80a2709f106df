"""The types of registration every backend shares: clouds, settings, results, the protocol."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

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
