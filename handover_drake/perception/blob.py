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


def blob_labels(points: np.ndarray, config: AcquisitionConfig) -> np.ndarray:
    """Blob label (N,) of each point of `points` (N, 3, finite); NOISE for the points of
    blobs with fewer than config.min_cluster_points points."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) == 0:
        return np.zeros(0, dtype=int)
    keys = np.floor(points / config.voxel_size).astype(np.int64)
    _, voxel_of_point = np.unique(keys, axis=0, return_inverse=True)
    voxel_of_point = voxel_of_point.reshape(-1)
    n_voxels = voxel_of_point.max() + 1
    centroids = np.zeros((n_voxels, 3))
    np.add.at(centroids, voxel_of_point, points)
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
