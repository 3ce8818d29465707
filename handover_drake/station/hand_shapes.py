"""The hand's geometry as primitive shapes, for the kinematic hand filter.

A :class:`HandShapes` holds boxes (the palm), capsules (finger links) and
spheres (fingertips), all expressed in one frame F, normally the cloud's frame
H1. Whoever knows the robot (the station) fills it from the MultibodyPlant at
the measured joint angles; this module only measures signed distances to it
and perturbs it to inject a kinematic error.
"""

import dataclasses
import functools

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
    Any array-like is accepted and stored as float arrays of these shapes. Treat them as
    read-only once measured: the parts' bounds are computed at the first query and kept.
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

    def signed_distance(self, points_F: np.ndarray, cap: float = np.inf) -> np.ndarray:
        """min(signed distance, `cap`) (N,) (m) from each point (N, 3) to the union of the
        shapes: negative inside, `cap` (+inf by default) when there is no shape. A cap lets
        the points and parts that cannot come within it skip their exact distances; a cap
        <= 0 first leaves out every point outside :attr:`bounds`, tested one axis at a time
        (a reduction along a 3-wide axis costs about ten times more)."""
        points_F = np.asarray(points_F, dtype=float).reshape(-1, 3)
        if cap > 0.0:
            return self._least_distances(points_F, np.zeros((1, 3)), cap)[0]
        lower, upper = self.bounds
        within = np.ones(len(points_F), dtype=bool)
        for axis in range(3):
            within &= points_F[:, axis] >= lower[axis]
            within &= points_F[:, axis] <= upper[axis]
        distances = np.full(len(points_F), float(cap))
        near = np.flatnonzero(within)
        if len(near):
            distances[near] = self._least_distances(points_F[near], np.zeros((1, 3)), cap)[0]
        return distances

    @functools.cached_property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) corners (3,) of an axis-aligned box holding every shape, 1e-6 m
        wider; +inf and -inf (an empty box) when there is no shape. A point outside it is
        outside every shape."""
        lower, upper = [np.full((1, 3), np.inf)], [np.full((1, 3), -np.inf)]
        if len(self.box_poses):
            centres = self.box_poses[:, :3, 3]
            reach = np.einsum("kij,kj->ki", np.abs(self.box_poses[:, :3, :3]),
                              self.box_half_extents)
            lower.append(centres - reach)
            upper.append(centres + reach)
        if len(self.capsule_radii):
            radii = self.capsule_radii[:, None]
            ends = np.stack([self.capsule_starts, self.capsule_ends])
            lower.append(ends.min(axis=0) - radii)
            upper.append(ends.max(axis=0) + radii)
        if len(self.sphere_radii):
            radii = self.sphere_radii[:, None]
            lower.append(self.sphere_centers - radii)
            upper.append(self.sphere_centers + radii)
        return np.vstack(lower).min(axis=0) - 1e-6, np.vstack(upper).max(axis=0) + 1e-6

    def penetration(self, points_F: np.ndarray) -> float:
        """How deep (m, >= 0) the deepest of `points_F` (N, 3) lies inside the shapes."""
        return float(max(0.0, -self.signed_distance(points_F, cap=0.0).min(initial=0.0)))

    def gradient(self, points_F: np.ndarray, step: float = 1e-4) -> np.ndarray:
        """Central-difference gradients (N, 3) of :meth:`signed_distance` at `points_F` (N, 3):
        the outward normal of the nearest surface, for points off the shapes' medial axes."""
        points_F = np.asarray(points_F, dtype=float).reshape(-1, 3)
        steps = step * np.eye(3)
        distances = self._least_distances(points_F, np.concatenate([steps, -steps]), np.inf)
        distances = distances.reshape(2, 3, len(points_F))
        return (distances[0] - distances[1]).T / (2.0 * step)

    @functools.cached_property
    def _parts(self) -> "_Parts":
        return _Parts.of(self)

    def _least_distances(self, points: np.ndarray, offsets: np.ndarray, cap: float) -> np.ndarray:
        """min(signed distance, cap) (S, N) at every probe points[n] + offsets[s].

        Each part (boxes, capsules, spheres in turn) lies within its bounding sphere and holds
        its inscribed sphere, so |x - c| - outer <= sd_part(x) <= |x - c| - inner: a lower
        and an upper bound from one dot product per point and part. The part of least
        lower bound gets its exact distance first; that and the parts' upper bounds bound
        the union's distance from above, and only the parts whose lower bound reaches below
        it (and below cap) get theirs, the others cannot be the nearest. A probe moves both
        bounds by at most reach = max |offset|, so the choice made at points[n] holds for all
        its probes; `error` covers the rounding of the bounds (see _ROUNDING). A single part
        (the localizer's palm) is measured directly: its bounds would cost, not save."""
        parts = self._parts
        if len(parts.outer) == 1:
            only = parts.distances(points, offsets, np.zeros(len(points), dtype=np.intp))
            return np.minimum(only, cap, out=only)
        result = np.full((len(offsets), len(points)), float(cap))
        if not len(parts.outer):
            return result
        reach = float(np.sqrt(np.einsum("sj,sj->s", offsets, offsets).max()))
        squares = np.einsum("nj,nj->n", points, points)
        # x.c by coordinates, not points @ centres.T: a BLAS product this size starts threads
        # whose spinning costs more CPU than the product
        centre = points[:, 0, None] * parts.centres[:, 0]
        centre += points[:, 1, None] * parts.centres[:, 1]
        centre += points[:, 2, None] * parts.centres[:, 2]
        centre *= -2.0
        centre += squares[:, None]
        centre += parts.centre_squares
        np.maximum(centre, 0.0, out=centre)
        np.sqrt(centre, out=centre)  # |x - c| (N, P), within error
        error = 2.0 * _ROUNDING * (np.sqrt(squares) + parts.centre_norm) + 1e-12
        error += reach
        lower = centre - parts.outer
        centre -= parts.inner  # now the upper bounds
        bound = centre.min(axis=1)
        bound += error
        bound += error
        np.minimum(bound, cap + error, out=bound)
        first = lower.argmin(axis=1)
        least_lower = np.take_along_axis(lower, first[:, None], axis=1)[:, 0]
        rows = np.flatnonzero((least_lower <= bound) | np.isnan(least_lower))
        first = first[rows]
        nearest = parts.distances(points[rows], offsets, first)
        np.minimum(nearest, cap, out=nearest)
        result[:, rows] = nearest
        bound = np.minimum(bound[rows], nearest.max(axis=0) + error[rows])
        others = lower[rows] <= bound[:, None]
        others[np.arange(len(rows)), first] = False
        pair_rows, pair_parts = np.nonzero(others)
        if len(pair_rows):
            starts = np.flatnonzero(np.diff(pair_rows, prepend=-1))
            exact = parts.distances(points[rows[pair_rows]], offsets, pair_parts)
            touched = rows[pair_rows[starts]]
            result[:, touched] = np.minimum(result[:, touched],
                                            np.minimum.reduceat(exact, starts, axis=1))
        return result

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


_ROUNDING = 4.7e-8
"""sqrt(10 eps): the rounding of |x|^2 - 2 x.c + |c|^2 is at most 10 eps (|x|^2 + |c|^2), so
the |x - c| taken from it is off by at most 4.7e-8 (|x| + |c|) (m per m); doubled in use for
the other roundings, with 1e-12 m more for the exact distances' own."""


@dataclasses.dataclass(frozen=True)
class _Parts:
    """The shapes' parts (boxes, capsules, spheres in turn) as :meth:`HandShapes.
    _least_distances` reads them: bounding and inscribed spheres, and each kind's exact
    distance data, coordinates first (3, K) so that each coordinate is one contiguous row."""

    centres: np.ndarray  # (P, 3) sphere centres: box centres, capsule midpoints, spheres'
    centre_squares: np.ndarray  # (P,) |c|^2
    centre_norm: float  # max |c|
    outer: np.ndarray  # (P,) bounding sphere radii
    inner: np.ndarray  # (P,) inscribed sphere radii
    box_rotations: np.ndarray  # (3, 3, K): [j, i, k] = R_FB[j, i] of box k
    box_centres: np.ndarray  # (3, K)
    box_half_extents: np.ndarray  # (3, K)
    capsule_starts: np.ndarray  # (3, K)
    capsule_axes: np.ndarray  # (3, K) ends - starts
    capsule_lengths2: np.ndarray  # (K,) |axis|^2, 1 for a degenerate capsule (t is 0 anyway)
    capsule_radii: np.ndarray
    sphere_centers: np.ndarray  # (3, K)
    sphere_radii: np.ndarray

    @staticmethod
    def of(shapes: HandShapes) -> "_Parts":
        axes = shapes.capsule_ends - shapes.capsule_starts
        lengths2 = np.einsum("kj,kj->k", axes, axes)
        centres = np.concatenate([shapes.box_poses[:, :3, 3],
                                  shapes.capsule_starts + 0.5 * axes, shapes.sphere_centers])
        squares = np.einsum("kj,kj->k", centres, centres)
        return _Parts(
            centres=centres, centre_squares=squares,
            centre_norm=float(np.sqrt(squares.max(initial=0.0))),
            outer=np.concatenate([np.linalg.norm(shapes.box_half_extents, axis=1),
                                  0.5 * np.sqrt(lengths2) + shapes.capsule_radii,
                                  shapes.sphere_radii]),
            inner=np.concatenate([shapes.box_half_extents.min(axis=1, initial=np.inf),
                                  shapes.capsule_radii, shapes.sphere_radii]),
            box_rotations=np.ascontiguousarray(shapes.box_poses[:, :3, :3].transpose(1, 2, 0)),
            box_centres=np.ascontiguousarray(shapes.box_poses[:, :3, 3].T),
            box_half_extents=np.ascontiguousarray(shapes.box_half_extents.T),
            capsule_starts=np.ascontiguousarray(shapes.capsule_starts.T),
            capsule_axes=np.ascontiguousarray(axes.T),
            capsule_lengths2=np.where(lengths2 > 0, lengths2, 1.0),
            capsule_radii=shapes.capsule_radii,
            sphere_centers=np.ascontiguousarray(shapes.sphere_centers.T),
            sphere_radii=shapes.sphere_radii,
        )

    def distances(self, points: np.ndarray, offsets: np.ndarray, parts: np.ndarray) -> np.ndarray:
        """The exact signed distance (S, M) from each probe points[m] + offsets[s] to the
        part parts[m] alone; one vectorized pass per kind of part, on (3, S, M) probes."""
        result = np.empty((len(offsets), len(points)))
        boxes = self.box_centres.shape[1]
        capsules = boxes + len(self.capsule_radii)
        for first, last, kernel in ((0, boxes, self._box), (boxes, capsules, self._capsule),
                                    (capsules, len(self.outer), self._sphere)):
            if first == last:
                continue
            chosen = np.flatnonzero((parts >= first) & (parts < last))
            if len(chosen):
                probes = points[chosen].T[:, None, :] + offsets.T[:, :, None]
                result[:, chosen] = kernel(probes, parts[chosen] - first)
        return result

    def _box(self, probes: np.ndarray, k: np.ndarray) -> np.ndarray:
        d = probes - self.box_centres[:, None, k]
        R = self.box_rotations[:, :, None, k]  # (3, 3, 1, M)
        q = d[0] * R[0]  # q_i = sum_j R_ji d_j: the probe in the box's frame
        q += d[1] * R[1]
        q += d[2] * R[2]
        np.abs(q, out=q)
        q -= self.box_half_extents[:, None, k]
        inside = np.maximum(q[0], q[1])
        np.maximum(inside, q[2], out=inside)
        np.minimum(inside, 0.0, out=inside)
        np.maximum(q, 0.0, out=q)
        return _norm(q) + inside

    def _capsule(self, probes: np.ndarray, k: np.ndarray) -> np.ndarray:
        axes = self.capsule_axes[:, None, k]
        d = probes - self.capsule_starts[:, None, k]
        t = d[0] * axes[0]
        t += d[1] * axes[1]
        t += d[2] * axes[2]
        t /= self.capsule_lengths2[k]
        np.clip(t, 0.0, 1.0, out=t)
        d -= t * axes
        distance = _norm(d)
        distance -= self.capsule_radii[k]
        return distance

    def _sphere(self, probes: np.ndarray, k: np.ndarray) -> np.ndarray:
        distance = _norm(probes - self.sphere_centers[:, None, k])
        distance -= self.sphere_radii[k]
        return distance


def _norm(v: np.ndarray) -> np.ndarray:
    """|v| (...) of coordinates-first vectors v (3, ...), squaring v in place: three
    contiguous rows, several times faster than a reduction along a 3-wide last axis."""
    v *= v
    total = v[0] + v[1]
    total += v[2]
    return np.sqrt(total, out=total)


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
