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

from handover_drake.perception.config import CoarseBox, SaturationFilterConfig
from handover_drake.perception.hand_shapes import HandShapes


def coarse_box_filter(points_H: np.ndarray, box: CoarseBox) -> np.ndarray:
    """Keep the points of `points_H` (N, 3), in the hand frame, inside `box` (bounds included)."""
    points_H = np.asarray(points_H, dtype=float).reshape(-1, 3)
    lower, upper = np.asarray(box.lower, dtype=float), np.asarray(box.upper, dtype=float)
    return np.all((points_H >= lower) & (points_H <= upper), axis=1)


def saturation(colors: np.ndarray) -> np.ndarray:
    """The per-point saturation measure of Eq. 2, (|R-G| + |R-B| + |B-G|) / 3, for RGB 0-255.

    It equals 2/3 (max - min) of the channels: 0 for any grey, 170 for pure red.
    """
    rgb = np.asarray(colors, dtype=float).reshape(-1, 3)
    r, g, b = rgb.T
    return (np.abs(r - g) + np.abs(r - b) + np.abs(b - g)) / 3.0


def neighbourhood_mean(
    points: np.ndarray, values: np.ndarray, r: float
) -> tuple[np.ndarray, np.ndarray]:
    """For each point, the number L of points at distance <= r (itself included), and the
    mean of `values` over them."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    values = np.asarray(values, dtype=float)
    pairs = cKDTree(points).query_pairs(r, output_type="ndarray")
    i, j = pairs.T
    n = len(points)
    counts = 1 + np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    sums = values + np.bincount(i, values[j], minlength=n) + np.bincount(j, values[i], minlength=n)
    return counts, sums / counts


def saturation_hand_filter(
    points: np.ndarray, colors: np.ndarray, config: SaturationFilterConfig
) -> np.ndarray:
    """The hand filter of Eq. 2: keep the points whose neighbourhood is saturated.

    A point's neighbourhood is the L points within distance config.r of it,
    itself included (a radius search in the cloud returns the query point, as
    in the original). The point is kept when L >= config.min_neighbours and
    S = mean saturation over the neighbourhood > config.mu (strictly).
    """
    counts, mean_saturation = neighbourhood_mean(points, saturation(colors), config.r)
    return (counts >= config.min_neighbours) & (mean_saturation > config.mu)


def kinematic_hand_filter(points: np.ndarray, shapes: HandShapes, margin: float) -> np.ndarray:
    """Keep the points farther than `margin` from the hand; `points` in the frame of `shapes`."""
    return shapes.signed_distance(points) > margin
