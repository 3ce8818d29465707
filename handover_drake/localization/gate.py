"""The likelihood gate on an estimate: whether the cloud fits the object at the estimated pose.

Two checks against one limit (m): the localizer's own mean distance of its measurements
(MupfEstimate.mean_distance) and the mean distance of an even stride of the whole cloud's
points to the posed model (what the localizer's down-sampling did not see). The limit is
the larger of an absolute one (the original's fit residual) and a multiple of the cloud's
own noise scale (:func:`cloud_noise`): a camera whose depth error grows with z^2 puts a
right pose's points farther from the surface, and only that much farther.
"""

import dataclasses
import math

import numpy as np

from handover_drake.localization.model import MeshDistanceModel

FIT_POINTS = 400
"""The estimate's fit is checked on at most this many cloud points (an even stride)."""


@dataclasses.dataclass(frozen=True)
class GateVerdict:
    """The gate's decision on one estimate; reason is empty when accepted."""

    ok: bool
    reason: str
    fit_distance: float
    """Mean distance (m) of the stride of cloud points to the posed model; 0 when unchecked."""
    limit: float
    """The limit (m) both mean distances were held to."""
    noise: float
    """The cloud's own noise scale (m, :func:`cloud_noise`); 0 without pixel indices."""


def cloud_noise(points: np.ndarray, indices: np.ndarray, width: int) -> float:
    """The standard deviation (m) of the cloud's independent noise along the camera's rays,
    from the points (N, 3) and their pixels (N, row-major in an image `width` wide):
    1.4826 median |p_l - 2 p + p_r| / sqrt(6) over the points whose left and right pixels
    are in the cloud too. The second difference cancels a surface's slope, the noise of
    three pixels along nearly one ray adds to a 6 sigma^2 variance, and the median ignores
    the few triples across a depth jump; 0 with no such triple."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    finite = np.all(np.isfinite(points), axis=1)
    points, indices = points[finite], np.asarray(indices, dtype=np.int64).reshape(-1)[finite]
    if width < 3 or len(points) < 3:
        return 0.0
    row = np.full(int(indices.max()) + 2, -1, dtype=np.int64)
    row[indices] = np.arange(len(indices))
    left, right = row[np.maximum(indices - 1, 0)], row[indices + 1]
    inner = (indices % width > 0) & (indices % width < width - 1) & (left >= 0) & (right >= 0)
    if not inner.any():
        return 0.0
    second = points[left[inner]] - 2.0 * points[inner] + points[right[inner]]
    return float(1.4826 * np.median(np.linalg.norm(second, axis=1)) / math.sqrt(6.0))


def fit_distance(points: np.ndarray, X_CO: np.ndarray, model: MeshDistanceModel | None) -> float:
    """Mean distance (m) of up to FIT_POINTS of the points' (N, 3, frame C) finite rows (an
    even stride) to the model posed at X_CO (4x4); 0 without a model or points."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    points = points[np.all(np.isfinite(points), axis=1)]
    if model is None or not len(points):
        return 0.0
    points = points[:: max(1, len(points) // FIT_POINTS)]
    p_O = (points - X_CO[:3, 3]) @ X_CO[:3, :3]
    return float(np.mean(model.distances(p_O)))


def judge(
    mean_distance: float,
    points: np.ndarray,
    X_CO: np.ndarray,
    model: MeshDistanceModel | None,
    max_mean_distance: float,
    noise_ratio: float = 0.0,
    indices: np.ndarray | None = None,
    width: int = 0,
) -> GateVerdict:
    """Reject the estimate whose localizer mean distance, then whose cloud fit, exceeds the
    limit (m): max(max_mean_distance, noise_ratio times :func:`cloud_noise` of the points'
    pixels `indices` in an image `width` wide); without indices, max_mean_distance."""
    noise = 0.0 if indices is None else cloud_noise(points, indices, width)
    limit = max(max_mean_distance, noise_ratio * noise)
    if mean_distance > limit:
        return GateVerdict(False, (
            f"low localization likelihood: mean distance {1000 * mean_distance:.1f} mm > "
            f"{1000 * limit:.1f} mm"), 0.0, limit, noise)
    fit = fit_distance(points, X_CO, model)
    if fit > limit:
        return GateVerdict(False, (
            f"estimate does not fit the cloud: mean distance {1000 * fit:.1f} mm > "
            f"{1000 * limit:.1f} mm"), fit, limit, noise)
    return GateVerdict(True, "", fit, limit, noise)
