"""The open3d backend of :mod:`demoforge.perception.registration.register`: FPFH features and ICP.

Clouds arrive already downsampled. open3d computes normals, FPFH features and ICP; the
RANSAC loop over the feature matches is :func:`ransac_on_features` (see its module for why).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from demoforge.core import Pose
from demoforge.perception.deps import require
from demoforge.perception.registration.base import Points, RegistrationConfig
from demoforge.perception.registration.numpy_backend import ransac_on_features


def _o3d() -> Any:
    return require("open3d", "registration with the open3d backend")


def _cloud(points: Points, normal_radius: float) -> Any:
    o3d = _o3d()
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points)))
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=normal_radius, max_nn=30))
    return cloud


def register_global(source: Points, target: Points, config: RegistrationConfig, seed: int) -> Pose:
    """open3d's FPFH features, matched and sampled by :func:`ransac_on_features`."""
    o3d = _o3d()
    reg = o3d.pipelines.registration
    search = o3d.geometry.KDTreeSearchParamHybrid(radius=config.feature_radius, max_nn=100)
    features = [
        np.asarray(reg.compute_fpfh_feature(_cloud(points, config.normal_radius), search).data).T
        for points in (source, target)
    ]
    return ransac_on_features(source, target, features[0], features[1], config, seed)


def refine(
    source: Points, target: Points, init: Pose, voxel: float, config: RegistrationConfig
) -> Pose:
    """ICP from ``init`` (see :meth:`RegistrationBackend.refine`).

    Point-to-plane on the fine grid, point-to-point on a coarser one (the normals of a small
    object on a coarse grid are unreliable).
    """
    o3d = _o3d()
    reg = o3d.pipelines.registration
    normal_radius = voxel * config.normal_radius_factor
    fine = voxel <= config.voxel_size
    result = reg.registration_icp(
        _cloud(source, normal_radius),
        _cloud(target, normal_radius),
        voxel * config.icp_distance_factor,
        init.as_matrix(),
        reg.TransformationEstimationPointToPlane()
        if fine
        else reg.TransformationEstimationPointToPoint(False),
        reg.ICPConvergenceCriteria(max_iteration=config.icp_iterations),
    )
    return Pose.from_matrix(np.asarray(result.transformation))
