"""The point cloud filters of paper Sec. 3.2, as boolean masks over (N, 3) arrays.

- :func:`coarse_box_filter`: the inside/outside test on a box around the first hand.
- :func:`saturation_hand_filter`: the colour hand filter of Eq. 2.
- :func:`kinematic_hand_filter`: the filter the paper rejects on the real iCub
  (tendon elasticity spoils the forward kinematics) and leaves as future work:
  remove the points on the hand's own geometry.

Each returns the mask of the points to keep.
"""

import numpy as np
from scipy.spatial import cKDTree

from handover_drake.perception.blob import voxel_of_points
from handover_drake.perception.color import saturation
from handover_drake.perception.config import CoarseBox, SaturationFilterConfig
from handover_drake.station.hand_shapes import HandShapes


def coarse_box_filter(points_H: np.ndarray, box: CoarseBox) -> np.ndarray:
    """Keep the points of `points_H` (N, 3), in the hand frame, inside `box` (bounds included)."""
    points_H = np.asarray(points_H, dtype=float).reshape(-1, 3)
    lower, upper = np.asarray(box.lower, dtype=float), np.asarray(box.upper, dtype=float)
    return np.all((points_H >= lower) & (points_H <= upper), axis=1)


def neighbourhood_sums(points: np.ndarray, r: float, *columns: np.ndarray) -> list[np.ndarray]:
    """For each point, the sum of every column (N,) over the points at distance <= r,
    the point itself included."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    i, j = cKDTree(points).query_pairs(r, output_type="ndarray").T
    n = len(points)
    sums = []
    for column in columns:
        column = np.asarray(column, dtype=float)
        sums.append(
            column + np.bincount(i, column[j], minlength=n) + np.bincount(j, column[i], minlength=n)
        )
    return sums


def neighbourhood_mean(
    points: np.ndarray, values: np.ndarray, r: float
) -> tuple[np.ndarray, np.ndarray]:
    """For each point, the number L of points at distance <= r (itself included), and the
    mean of `values` over them."""
    counts, sums = neighbourhood_sums(points, r, np.ones(len(values)), values)
    return counts, sums / counts


def voxel_neighbourhood_mean(
    points: np.ndarray, values: np.ndarray, r: float, voxel_size: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`neighbourhood_mean` on a voxel grid: every point of a voxel gets the count and
    mean of the points of the voxels whose centroid is within r of its voxel's centroid.

    Each voxel (edge `voxel_size`) stands for its points at their centroid, with their
    number as weight and their sum of `values`, so a neighbourhood's L and mean are
    the exact weighted sums over the voxel graph. A point's neighbourhood differs
    from the exact one only by points within about one voxel diagonal of the
    sphere of radius r; the search runs on the voxels, not on all the points.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    values = np.asarray(values, dtype=float)
    if len(points) == 0:
        return np.zeros(0), np.zeros(0)
    voxel_of_point = voxel_of_points(points, voxel_size)
    weights = np.bincount(voxel_of_point).astype(float)
    centroids = np.column_stack(
        [np.bincount(voxel_of_point, points[:, k]) / weights for k in range(3)]
    )
    counts, sums = neighbourhood_sums(
        centroids, r, weights, np.bincount(voxel_of_point, values, minlength=len(weights))
    )
    return counts[voxel_of_point], (sums / counts)[voxel_of_point]


def saturation_hand_filter(
    points: np.ndarray, colors: np.ndarray, config: SaturationFilterConfig
) -> np.ndarray:
    """The hand filter of Eq. 2: keep the points whose neighbourhood is saturated.

    A point's neighbourhood is the L points within distance config.r of it,
    itself included (a radius search in the cloud returns the query point, as
    in the original). The point is kept when L >= config.min_neighbours and
    S = mean saturation over the neighbourhood > config.mu (strictly).
    With config.voxel_size > 0, L and S come from
    :func:`voxel_neighbourhood_mean` (the neighbourhood search on the voxel
    grid); with 0 from the exact :func:`neighbourhood_mean`.
    """
    if config.voxel_size > 0:
        counts, mean_saturation = voxel_neighbourhood_mean(
            points, saturation(colors), config.r, config.voxel_size
        )
    else:
        counts, mean_saturation = neighbourhood_mean(points, saturation(colors), config.r)
    return (counts >= config.min_neighbours) & (mean_saturation > config.mu)


def kinematic_hand_filter(points: np.ndarray, shapes: HandShapes, margin: float) -> np.ndarray:
    """Keep the points farther than `margin` from the hand; `points` in the frame of `shapes`.
    The distances are capped just above the margin: a point beyond it is kept whatever its
    exact distance, so the far points skip it."""
    return shapes.signed_distance(points, cap=np.nextafter(margin, np.inf)) > margin
