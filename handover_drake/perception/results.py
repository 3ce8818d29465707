"""The value passed between the perception systems: a coloured cloud or a failure."""

import dataclasses

import numpy as np


def _no_points() -> np.ndarray:
    return np.zeros((0, 3))


def _no_colors() -> np.ndarray:
    return np.zeros((0, 3), dtype=np.uint8)


def _no_indices() -> np.ndarray:
    return np.zeros(0, dtype=np.int64)


@dataclasses.dataclass
class CloudResult:
    """A coloured point cloud in frame `frame`, or a failure with its reason.

    points (N, 3) float64 in metres, colors (N, 3) uint8 RGB, row for row;
    indices (N,) the row of each point in the camera's cloud, i.e. its pixel
    (row-major) for a DepthImageToPointCloud cloud, to look up a label image;
    left empty with points given, it is 0..N-1.
    `counts` records how many points survived each stage, in order (e.g.
    {"valid": ..., "blob": ...} or {"input": ..., "coarse": ..., "hand": ...}).
    A failed result keeps the points of the last stage reached, for display.
    hand_shift, hand_rotation: the hand registration's correction, already applied to the
    points: each point p was moved to hand_rotation p + hand_shift (m; identity without a
    rotation fit);
    registration_note: why the registration left the points as acquired ("" otherwise).
    """

    ok: bool = False
    reason: str = "no cloud yet"
    frame: str = ""
    points: np.ndarray = dataclasses.field(default_factory=_no_points)
    colors: np.ndarray = dataclasses.field(default_factory=_no_colors)
    counts: dict[str, int] = dataclasses.field(default_factory=dict)
    indices: np.ndarray = dataclasses.field(default_factory=_no_indices)
    hand_shift: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    hand_rotation: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(3))
    registration_note: str = ""

    def __post_init__(self) -> None:
        if len(self.indices) == 0 and len(self.points):
            self.indices = np.arange(len(self.points))

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, mask: np.ndarray) -> "CloudResult":
        """The same result with only the rows where `mask` holds."""
        return dataclasses.replace(
            self,
            points=self.points[mask],
            colors=self.colors[mask],
            counts=dict(self.counts),
            indices=self.indices[mask],
        )
