"""The hand's geometry as primitive shapes, for the kinematic hand filter.

A :class:`HandShapes` holds boxes (the palm), capsules (finger links) and
spheres (fingertips), all expressed in one frame F, normally the cloud's frame
H1. Whoever knows the robot (the station) fills it from the MultibodyPlant at
the measured joint angles; this module only measures signed distances to it
and perturbs it to inject a kinematic error.
"""

import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation


def _rows(shape: tuple[int, ...]) -> np.ndarray:
    return np.zeros(shape)


@dataclasses.dataclass
class HandShapes:
    """Primitive shapes in frame `frame`; every array has one row per shape.

    box_poses (K, 4, 4): X_FB, the pose of each box's centre frame B in F;
    box_half_extents (K, 3): half side lengths along B's axes.
    capsule_starts, capsule_ends (K, 3): segment end points in F;
    capsule_radii (K,). A cylinder is well approximated by its capsule.
    sphere_centers (K, 3) in F; sphere_radii (K,).
    Any array-like is accepted and stored as float arrays of these shapes.
    """

    frame: str = ""
    box_poses: np.ndarray = dataclasses.field(default_factory=lambda: _rows((0, 4, 4)))
    box_half_extents: np.ndarray = dataclasses.field(default_factory=lambda: _rows((0, 3)))
    capsule_starts: np.ndarray = dataclasses.field(default_factory=lambda: _rows((0, 3)))
    capsule_ends: np.ndarray = dataclasses.field(default_factory=lambda: _rows((0, 3)))
    capsule_radii: np.ndarray = dataclasses.field(default_factory=lambda: _rows((0,)))
    sphere_centers: np.ndarray = dataclasses.field(default_factory=lambda: _rows((0, 3)))
    sphere_radii: np.ndarray = dataclasses.field(default_factory=lambda: _rows((0,)))

    def __post_init__(self) -> None:
        for name, width in _WIDTHS.items():
            value = np.asarray(getattr(self, name), dtype=float)
            setattr(self, name, value.reshape((-1, *width)) if value.size else _rows((0, *width)))

    def __len__(self) -> int:
        return len(self.box_poses) + len(self.capsule_radii) + len(self.sphere_radii)

    def signed_distance(self, points_F: np.ndarray) -> np.ndarray:
        """Signed distance (N,) from each point to the union of the shapes: negative inside,
        +inf when there is no shape."""
        points_F = np.asarray(points_F, dtype=float).reshape(-1, 3)
        distances = [np.full(len(points_F), np.inf)]
        if len(self.box_poses):
            distances.append(_box_distance(points_F, self.box_poses, self.box_half_extents))
        if len(self.capsule_radii):
            distances.append(
                _capsule_distance(
                    points_F, self.capsule_starts, self.capsule_ends, self.capsule_radii
                )
            )
        if len(self.sphere_radii):
            distances.append(_sphere_distance(points_F, self.sphere_centers, self.sphere_radii))
        return np.min(distances, axis=0)

    def penetration(self, points_F: np.ndarray) -> float:
        """How deep (m, >= 0) the deepest of `points_F` (N, 3) lies inside the shapes."""
        return float(max(0.0, -self.signed_distance(points_F).min()))

    def gradient(self, points_F: np.ndarray, step: float = 1e-4) -> np.ndarray:
        """Central-difference gradients (N, 3) of :meth:`signed_distance` at `points_F` (N, 3):
        the outward normal of the nearest surface, for points off the shapes' medial axes."""
        points_F = np.asarray(points_F, dtype=float).reshape(-1, 3)
        steps = step * np.eye(3)
        probes = np.concatenate([points_F[None] + steps[:, None], points_F[None] - steps[:, None]])
        distances = self.signed_distance(probes.reshape(-1, 3)).reshape(2, 3, len(points_F))
        return (distances[0] - distances[1]).T / (2.0 * step)

    def transformed(self, X_AF: np.ndarray, frame: str | None = None) -> "HandShapes":
        """The same shapes expressed in frame A, given the 4x4 pose X_AF of F in A."""
        X_AF = np.asarray(X_AF, dtype=float)
        R, p = X_AF[:3, :3], X_AF[:3, 3]
        return HandShapes(
            frame=self.frame if frame is None else frame,
            box_poses=X_AF @ self.box_poses,
            box_half_extents=self.box_half_extents.copy(),
            capsule_starts=self.capsule_starts @ R.T + p,
            capsule_ends=self.capsule_ends @ R.T + p,
            capsule_radii=self.capsule_radii.copy(),
            sphere_centers=self.sphere_centers @ R.T + p,
            sphere_radii=self.sphere_radii.copy(),
        )

    @staticmethod
    def union(parts: list["HandShapes"]) -> "HandShapes":
        """All shapes of `parts`, which must share one frame."""
        frames = {part.frame for part in parts}
        if len(frames) > 1:
            raise ValueError(f"HandShapes.union: parts in different frames {sorted(frames)}")
        empty = HandShapes()
        stacked = {
            name: np.concatenate([getattr(empty, name)] + [getattr(p, name) for p in parts])
            for name in _WIDTHS
        }
        return HandShapes(frame=frames.pop() if frames else "", **stacked)


_WIDTHS = {
    "box_poses": (4, 4),
    "box_half_extents": (3,),
    "capsule_starts": (3,),
    "capsule_ends": (3,),
    "capsule_radii": (),
    "sphere_centers": (3,),
    "sphere_radii": (),
}


def _box_distance(points: np.ndarray, poses: np.ndarray, half_extents: np.ndarray) -> np.ndarray:
    R, p = poses[:, :3, :3], poses[:, :3, 3]
    local = np.einsum("kji,nkj->nki", R, points[:, None, :] - p[None])  # R^T (x - p) per box
    q = np.abs(local) - half_extents[None]
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=2)
    inside = np.minimum(q.max(axis=2), 0.0)
    return (outside + inside).min(axis=1)


def _capsule_distance(
    points: np.ndarray, starts: np.ndarray, ends: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    axis = ends - starts
    length2 = np.einsum("kj,kj->k", axis, axis)
    offset = points[:, None, :] - starts[None]
    t = np.einsum("nkj,kj->nk", offset, axis) / np.where(length2 > 0, length2, 1.0)
    t = np.clip(t, 0.0, 1.0)
    closest = starts[None] + t[..., None] * axis[None]
    return (np.linalg.norm(points[:, None, :] - closest, axis=2) - radii[None]).min(axis=1)


def _sphere_distance(points: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    gaps = np.linalg.norm(points[:, None, :] - centers[None], axis=2) - radii[None]
    return gaps.min(axis=1)


def random_rigid_error(translation: float, rotation: float, rng: np.random.Generator) -> np.ndarray:
    """A 4x4 rigid error moving by exactly `translation` metres and turning by exactly
    `rotation` radians about the frame's origin, in directions drawn from `rng`."""
    directions = rng.normal(size=(2, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    error = np.eye(4)
    error[:3, :3] = Rotation.from_rotvec(rotation * directions[1]).as_matrix()
    error[:3, 3] = translation * directions[0]
    return error


def perturb_hand_shapes(
    shapes: HandShapes, translation: float, rotation: float, rng: np.random.Generator
) -> HandShapes:
    """The shapes moved by :func:`random_rigid_error`: a kinematic error on the hand pose.

    A point at distance rho from the frame's origin moves by at most
    translation + 2 rho sin(rotation / 2), which bounds how far the filter's
    idea of the hand drifts from the true hand.
    """
    return shapes.transformed(random_rigid_error(translation, rotation, rng))
