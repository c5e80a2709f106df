"""Surface normals and FPFH features in numpy/scipy (the fallback when open3d is absent).

FPFH follows Rusu et al. (ICRA 2009), as open3d computes it: for a point pair with
normals ``n_s, n_t`` and offset ``d``, the Darboux frame ``u = n_s``, ``v = u × d̂``,
``w = u × v`` gives three angles (``α = v·n_t``, ``φ = u·d̂``, ``θ = atan2(w·n_t, u·n_t)``),
each binned into 11 bins; a point's SPFH is the histogram over its neighbours, its FPFH the
SPFH plus the distance-weighted mean of its neighbours' SPFHs (33 values).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

BINS = 11
MAX_NEIGHBOURS = 100


def _neighbours(points: NDArray[np.float64], radius: float) -> tuple[NDArray, NDArray]:
    """Indices ``(n, k)`` of up to ``MAX_NEIGHBOURS`` neighbours within ``radius``, and a mask."""
    k = min(MAX_NEIGHBOURS, len(points))
    distances, index = cKDTree(points).query(points, k=k, distance_upper_bound=radius)
    index = np.asarray(index).reshape(len(points), k)
    valid = np.isfinite(np.asarray(distances).reshape(len(points), k))
    return np.where(valid, index, 0), valid


def estimate_normals(points: NDArray[np.float64], radius: float) -> NDArray[np.float64]:
    """Unit normals ``(n, 3)``: the least-variance direction of each neighbourhood.

    Normals are oriented away from the cloud's centroid (a cloud of one object seen from
    outside), so neighbouring normals agree in sign.
    """
    index, valid = _neighbours(points, radius)
    weights = valid.astype(np.float64)
    counts = np.maximum(weights.sum(axis=1, keepdims=True), 1.0)
    neighbourhood = points[index]
    mean = (neighbourhood * weights[..., None]).sum(axis=1) / counts
    centred = (neighbourhood - mean[:, None, :]) * weights[..., None]
    covariance = np.einsum("nki,nkj->nij", centred, centred) / counts[..., None]
    _, vectors = np.linalg.eigh(covariance)
    normals = vectors[:, :, 0]
    outward = np.sum(normals * (points - points.mean(axis=0)), axis=1) < 0.0
    normals[outward] *= -1.0
    return np.asarray(normals)


def _pair_features(
    p_s: NDArray, n_s: NDArray, p_t: NDArray, n_t: NDArray
) -> tuple[NDArray, NDArray, NDArray]:
    """The three FPFH angles of point pairs (broadcast over leading axes)."""
    d = p_t - p_s
    length = np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    d = d / length
    # open3d/PCL take as source the point whose normal makes the smaller angle with d.
    swap = np.abs(np.sum(n_s * d, axis=-1)) < np.abs(np.sum(n_t * d, axis=-1))
    u = np.where(swap[..., None], n_t, n_s)
    n_other = np.where(swap[..., None], n_s, n_t)
    d = np.where(swap[..., None], -d, d)
    v = np.cross(u, d)
    v /= np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    w = np.cross(u, v)
    alpha = np.sum(v * n_other, axis=-1)
    phi = np.sum(u * d, axis=-1)
    theta = np.arctan2(np.sum(w * n_other, axis=-1), np.sum(u * n_other, axis=-1))
    return alpha, phi, theta


def _bin(values: NDArray, low: float, high: float) -> NDArray[np.int64]:
    return np.clip(((values - low) / (high - low) * BINS).astype(np.int64), 0, BINS - 1)


def fpfh(
    points: NDArray[np.float64], normals: NDArray[np.float64], radius: float
) -> NDArray[np.float64]:
    """FPFH features ``(n, 33)`` of every point, neighbourhoods within ``radius`` [m]."""
    index, valid = _neighbours(points, radius)
    valid &= index != np.arange(len(points))[:, None]
    alpha, phi, theta = _pair_features(
        points[:, None, :], normals[:, None, :], points[index], normals[index]
    )
    bins = (
        _bin(alpha, -1.0, 1.0),
        _bin(phi, -1.0, 1.0) + BINS,
        _bin(theta, -np.pi, np.pi) + 2 * BINS,
    )
    spfh = np.zeros((len(points), 3 * BINS))
    rows = np.broadcast_to(np.arange(len(points))[:, None], index.shape)
    for b in bins:
        np.add.at(spfh, (rows[valid], b[valid]), 1.0)
    counts = np.maximum(valid.sum(axis=1, keepdims=True), 1)
    spfh = spfh * (100.0 / counts)  # each of the three histograms sums to 100, as in open3d
    distances = np.linalg.norm(points[index] - points[:, None, :], axis=-1)
    weights = np.where(valid, 1.0 / np.maximum(distances, 1e-9), 0.0)
    neighbour_sum = np.einsum("nk,nkf->nf", weights, spfh[index])
    norm = np.maximum(weights.sum(axis=1, keepdims=True), 1e-12)
    return np.asarray(spfh + neighbour_sum / norm)
