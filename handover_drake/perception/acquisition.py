"""Point cloud acquisition (paper Sec. 3.2): the nearest blob seen by the head camera,
expressed in the first hand's frame H1."""

import numpy as np

from handover_drake.perception.blob import nearest_blob
from handover_drake.perception.config import AcquisitionConfig
from handover_drake.perception.results import CloudResult


def acquire(
    points_C: np.ndarray,
    colors: np.ndarray,
    X_WC: np.ndarray,
    X_WH1: np.ndarray,
    config: AcquisitionConfig,
) -> CloudResult:
    """The nearest blob of the camera cloud, in H1, or a failure with the reason.

    points_C (N, 3) in the camera frame C (NaN or inf rows are invalid pixels);
    colors (N, 3) RGB 0-255; X_WC, X_WH1 4x4 poses of the camera and the first
    hand in the world. Counts: "valid" (finite, within range), "blob". The result's
    indices are the rows of points_C.
    """
    points_C = np.asarray(points_C, dtype=float).reshape(-1, 3)
    colors = np.asarray(colors, dtype=np.uint8).reshape(-1, 3)
    distance = np.linalg.norm(points_C, axis=1)
    valid = (distance >= config.min_range) & (distance <= config.max_range)  # False on NaN
    result = CloudResult(
        ok=False,
        frame="C",
        points=points_C[valid],
        colors=colors[valid],
        indices=np.flatnonzero(valid),
    )
    result.counts["valid"] = len(result)
    if len(result) == 0:
        result.reason = (
            f"no valid point within [{config.min_range}, {config.max_range}] m of the camera"
        )
        return result
    blob = result.subset(nearest_blob(result.points, config))
    blob.counts["blob"] = len(blob)
    if len(blob) < config.min_blob_points:
        blob.reason = (
            f"nearest blob has {len(blob)} points, fewer than min_blob_points = "
            f"{config.min_blob_points}; try another acquisition pose"
        )
        return blob
    X_H1C = np.linalg.inv(np.asarray(X_WH1, dtype=float)) @ np.asarray(X_WC, dtype=float)
    blob.points = blob.points @ X_H1C[:3, :3].T + X_H1C[:3, 3]
    blob.frame, blob.ok, blob.reason = "H1", True, ""
    return blob
