"""The numpy/scipy backend of registration (:mod:`.register`), and its RANSAC loop.

Global registration: mutual nearest neighbours in FPFH space, RANSAC over triples that pass
an edge-length check, the best hypothesis refitted on its inliers. Refinement: point-to-point
ICP. The open3d backend reuses the RANSAC loop (:func:`ransac_on_features`) on open3d's
features: open3d's own RANSAC, which ranks hypotheses by their feature matches, returns the
handle-less fit of a mug (the wall matches, the handle does not) too often. Rotations are
fitted with :meth:`scipy.spatial.transform.Rotation.align_vectors`.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from demoforge.core import Pose
from demoforge.perception.registration.base import Points, RegistrationConfig
from demoforge.perception.registration.features import estimate_normals, fpfh

EDGE_RATIO = 0.9  # a triple's edges must agree within this ratio (open3d's checker)
SCORE_POINTS = 200  # source points each RANSAC hypothesis is scored on
ICP_TOLERANCE = 1e-6  # [m] stop when the mean pair distance changes less than this


def fit_rigid(source: Points, target: Points) -> Pose:
    """The least-squares rigid transform mapping ``source`` onto ``target`` (paired rows)."""
    source_mean, target_mean = source.mean(axis=0), target.mean(axis=0)
    if len(source) < 2:
        return Pose.from_position(target_mean - source_mean)
    with warnings.catch_warnings():  # a degenerate RANSAC sample: its fit just scores badly
        warnings.simplefilter("ignore", UserWarning)
        rotation, _ = Rotation.align_vectors(target - target_mean, source - source_mean)
    return Pose(target_mean - rotation.apply(source_mean), rotation)


def _features(points: Points, config: RegistrationConfig) -> NDArray[np.float64]:
    return fpfh(points, estimate_normals(points, config.normal_radius), config.feature_radius)


def _mutual_matches(source_f: NDArray, target_f: NDArray) -> NDArray[np.int64]:
    """Pairs ``(m, 2)`` of source and target indices that are each other's nearest feature."""
    _, forward = cKDTree(target_f).query(source_f)
    _, backward = cKDTree(source_f).query(target_f)
    source_index = np.arange(len(source_f))
    mutual = backward[forward] == source_index
    return np.stack([source_index[mutual], forward[mutual]], axis=1)


def _edges_agree(a: Points, b: Points) -> NDArray[np.bool_]:
    """Which triples ``(h, 3, 3)`` have edges that agree in length within ``EDGE_RATIO``."""
    la = np.linalg.norm(a - np.roll(a, 1, axis=1), axis=2)
    lb = np.linalg.norm(b - np.roll(b, 1, axis=1), axis=2)
    return np.all(np.minimum(la, lb) >= EDGE_RATIO * np.maximum(la, lb), axis=1)


def register_global(source: Points, target: Points, config: RegistrationConfig, seed: int) -> Pose:
    """RANSAC on mutual FPFH matches (features computed here, in numpy)."""
    return ransac_on_features(
        source, target, _features(source, config), _features(target, config), config, seed
    )


def ransac_on_features(
    source: Points,
    target: Points,
    source_features: NDArray[np.float64],
    target_features: NDArray[np.float64],
    config: RegistrationConfig,
    seed: int,
) -> Pose:
    """RANSAC over mutual feature matches, hypotheses scored by geometric fitness.

    Each hypothesis (three matches that pass the edge-length check) is scored by how many of
    a fixed subsample of source points land within ``ransac_distance`` of the target; the
    best is refitted on its inlier matches. Without three matches only the centroids align.
    """
    rng = np.random.default_rng(seed)
    pairs = _mutual_matches(source_features, target_features)
    best = Pose.from_position(target.mean(axis=0) - source.mean(axis=0))
    if len(pairs) < 3:
        return best
    src, tgt = source[pairs[:, 0]], target[pairs[:, 1]]
    picks = rng.integers(len(pairs), size=(config.ransac_iterations, 3))
    distinct = (
        (picks[:, 0] != picks[:, 1]) & (picks[:, 1] != picks[:, 2]) & (picks[:, 0] != picks[:, 2])
    )
    picks = picks[distinct & _edges_agree(src[picks], tgt[picks])]
    if len(picks) == 0:
        return best
    hypotheses = [fit_rigid(src[pick], tgt[pick]) for pick in picks]
    probe = source[rng.choice(len(source), size=min(len(source), SCORE_POINTS), replace=False)]
    moved = np.stack([h.transform_points(probe) for h in hypotheses])  # (h, m, 3)
    gaps, _ = cKDTree(target).query(
        moved.reshape(-1, 3), distance_upper_bound=config.ransac_distance
    )
    fitness = np.isfinite(gaps).reshape(len(hypotheses), -1).sum(axis=1)
    best = hypotheses[int(np.argmax(fitness))]
    keep = np.linalg.norm(best.transform_points(src) - tgt, axis=1) < config.ransac_distance
    return fit_rigid(src[keep], tgt[keep]) if np.count_nonzero(keep) >= 3 else best


def refine(
    source: Points, target: Points, init: Pose, voxel: float, config: RegistrationConfig
) -> Pose:
    """Point-to-point ICP from ``init``, pairs within ``voxel * icp_distance_factor``."""
    distance = voxel * config.icp_distance_factor
    tree = cKDTree(target)
    transform = init
    previous = np.inf
    for _ in range(config.icp_iterations):
        moved = transform.transform_points(source)
        gaps, index = tree.query(moved, distance_upper_bound=distance)
        keep = np.isfinite(gaps)
        if np.count_nonzero(keep) < 3:
            break
        transform = fit_rigid(source[keep], target[index[keep]])
        mean_gap = float(gaps[keep].mean())
        if abs(previous - mean_gap) < ICP_TOLERANCE:
            break
        previous = mean_gap
    return transform
