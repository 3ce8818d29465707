"""The filtering stage of paper Sec. 3.2: coarse filter, then a hand filter."""

import numpy as np

from handover_drake.perception.config import CloudFilterConfig, KinematicFilterConfig
from handover_drake.perception.filters import (
    coarse_box_filter,
    kinematic_hand_filter,
    saturation_hand_filter,
)
from handover_drake.perception.results import CloudResult
from handover_drake.station.hand_shapes import HandShapes, random_rigid_error


def injected_error(config: KinematicFilterConfig) -> np.ndarray:
    """The 4x4 rigid error the kinematic filter applies to the hand shapes, fixed by the seed."""
    rng = np.random.default_rng(config.error_seed)
    return random_rigid_error(config.error_translation, config.error_rotation, rng)


def filter_cloud(
    cloud: CloudResult,
    config: CloudFilterConfig,
    first_hand: str,
    shapes: HandShapes | None = None,
) -> CloudResult:
    """The coarse filter then the hand filter (config.method) on an acquired cloud in H1.

    `shapes` (the hand's geometry in the cloud's frame) is needed by the
    kinematic method only. Counts: the cloud's, then "input", "coarse", "hand". Fails, with the
    reason, when the acquisition failed or fewer than config.min_points remain.
    """
    if not cloud.ok:
        reason = f"acquisition failed: {cloud.reason}"
        return CloudResult(ok=False, reason=reason, frame=cloud.frame, counts=dict(cloud.counts))
    result = cloud.subset(coarse_box_filter(cloud.points, config.coarse.box(first_hand)))
    result.counts.update(input=len(cloud), coarse=len(result))
    if config.method == "kinematic":
        if shapes is None or shapes.frame != cloud.frame:
            frame = None if shapes is None else shapes.frame
            return CloudResult(
                ok=False,
                reason=f"kinematic filter needs hand shapes in frame {cloud.frame}, got {frame}",
                frame=cloud.frame,
                counts=result.counts,
            )
        moved = shapes.transformed(injected_error(config.kinematic))
        keep = kinematic_hand_filter(result.points, moved, config.kinematic.margin)
    else:
        keep = saturation_hand_filter(result.points, result.colors, config.saturation)
    result = result.subset(keep)
    result.counts["hand"] = len(result)
    if len(result) < config.min_points:
        result.ok = False
        result.reason = (
            f"{len(result)} points left after the coarse ({result.counts['coarse']}) and "
            f"{config.method} hand filters, fewer than min_points = {config.min_points}"
        )
    return result
