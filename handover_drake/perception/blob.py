"""The nearest blob of a point cloud (paper Sec. 3.2, "the nearest blob in the robot
visual field").

Blobs are the connected components of a radius graph. To keep the graph small
on a full camera frame the points are first gathered into voxels, and two
voxels are linked when their centroids are within the radius; every point
takes the blob of its voxel.
"""

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from handover_drake.perception.config import AcquisitionConfig

NOISE = -1


def voxel_of_points(points: np.ndarray, voxel_size: float) -> np.ndarray:
    """The voxel (edge `voxel_size`) index (N,) of each of `points` (N >= 1, 3, finite), the
    voxels numbered in the lexicographic order of their integer coordinates, as
    np.unique(axis=0) numbers them. Each voxel's coordinates are packed into one integer,
    which keeps that order: a sort of N integers instead of N rows, several times faster."""
    keys = np.floor(points / voxel_size).astype(np.int64)
    keys -= keys.min(axis=0)
    sizes = [int(v) + 1 for v in keys.max(axis=0)]
    if sizes[0] * sizes[1] * sizes[2] >= 2**63:
        raise ValueError(f"{sizes} voxels of {voxel_size} m: too many to number; give a "
                         "larger voxel size")
    packed = (keys[:, 0] * sizes[1] + keys[:, 1]) * sizes[2] + keys[:, 2]
    return np.unique(packed, return_inverse=True)[1].reshape(-1)


def blob_labels(points: np.ndarray, config: AcquisitionConfig) -> np.ndarray:
    """Blob label (N,) of each point of `points` (N, 3, finite); NOISE for the points of
    blobs with fewer than config.min_cluster_points points."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros(0, dtype=int)
    voxel_of_point = voxel_of_points(points, config.voxel_size)
    n_voxels = voxel_of_point.max() + 1
    centroids = np.column_stack([np.bincount(voxel_of_point, points[:, k]) for k in range(3)])
    centroids /= np.bincount(voxel_of_point, minlength=n_voxels)[:, None]
    pairs = cKDTree(centroids).query_pairs(config.cluster_radius, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), pairs.T), shape=(n_voxels, n_voxels))
    _, voxel_labels = connected_components(graph, directed=False)
    labels = voxel_labels[voxel_of_point]
    sizes = np.bincount(labels)
    return np.where(sizes[labels] >= config.min_cluster_points, labels, NOISE)


def nearest_blob(
    points: np.ndarray, config: AcquisitionConfig, reference: np.ndarray | None = None
) -> np.ndarray:
    """Mask (N,) of the blob holding the non-noise point nearest to `reference` (default
    the origin, i.e. the camera when `points` are in its frame); all False if none."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    labels = blob_labels(points, config)
    candidates = np.flatnonzero(labels != NOISE)
    if len(candidates) == 0:
        return np.zeros(len(points), dtype=bool)
    origin = np.zeros(3) if reference is None else np.asarray(reference, dtype=float)
    nearest = candidates[np.argmin(np.linalg.norm(points[candidates] - origin, axis=1))]
    return labels == labels[nearest]
