"""The object model of the proximity likelihood (Eqs. 6-7): exact distances to mesh faces.

Eq. 6 takes, for a measurement y, the most likely face, i.e. the face at the
shortest Euclidean distance d_i(y, x) (Eq. 7). The closest point over all
faces is exactly what Open3D's RaycastingScene answers (a BVH over the
triangles), so the model wraps one. Meshes above `max_faces` are decimated
first (the original used ~100 faces for boxes, ~250 for cylinders).

The filter's steps ask for about 2e5 distances and closest points per look, at about 1 us
each from the BVH. :class:`DistanceGrid` answers them from the signed distance sampled once
per mesh on a regular grid (cached on disk), by trilinear interpolation in numpy.
"""

import hashlib
import itertools

import numpy as np
import open3d as o3d
import trimesh

from handover_drake.cache import cache_dir, written_as
from handover_drake.station.mesh_queries import MeshQueries


def surface_samples(mesh: trimesh.Trimesh, count: int = 2000) -> np.ndarray:
    """Evenly spread surface points (at most `count`, 3) of the mesh, deterministic: for ADD-S
    and the localizer's free-space term."""
    points, _ = trimesh.sample.sample_surface_even(mesh, count, seed=0)
    return np.asarray(points)


class MeshDistanceModel:
    """Closest points and distances of points in the object frame O to the mesh surface."""

    def __init__(self, mesh: trimesh.Trimesh, max_faces: int = 1000) -> None:
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        if len(faces) > max_faces:
            legacy = o3d.geometry.TriangleMesh(
                o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(faces)
            )
            legacy = legacy.simplify_quadric_decimation(target_number_of_triangles=max_faces)
            vertices, faces = np.asarray(legacy.vertices), np.asarray(legacy.triangles)
        self.vertices = vertices
        self.faces = faces
        self.mesh = trimesh.Trimesh(vertices, faces)
        """The (decimated) mesh whose faces the distances are to."""
        self._queries = MeshQueries(vertices, faces)
        hull = self.mesh.convex_hull.vertices
        self.diameter = float(np.max(np.linalg.norm(hull[:, None] - hull[None], axis=-1)))

    def closest_points(self, p_O: np.ndarray) -> np.ndarray:
        """Closest surface points (..., 3) to the points p_O (..., 3), both in frame O."""
        return self._queries.closest(p_O)[0]

    def closest_points_and_normals(self, p_O: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest surface points (..., 3) to p_O (..., 3) and the unit normals of their faces."""
        return self._queries.closest(p_O)

    def distances(self, p_O: np.ndarray) -> np.ndarray:
        """Unsigned distances (...) of the points p_O (..., 3) to the surface: min_i d_i (Eq. 7)."""
        return self._queries.distance(p_O)

    def signed_distances(self, p_O: np.ndarray) -> np.ndarray:
        """Signed distances (...) of p_O (..., 3), negative inside; for a watertight mesh only.
        The side is the majority of three rays' crossing parities, since one ray through an
        edge or a vertex can count a crossing twice."""
        return self._queries.signed_distance(p_O, rays=3)


GRID_FORMAT = 1
"""The version of :class:`DistanceGrid`'s cached file; a file of another version is rebuilt."""
MAX_GRID_NODES = 5_000_000
"""The most nodes of a grid (20 MB of float32; the chips can's grid at 1.5 mm has 1.2
million); a larger object's grid gets a wider spacing."""
CORNERS = np.array(list(itertools.product((0, 1), repeat=3)))
"""A grid cell's 8 corners (x the slowest), as offsets in cells."""


class DistanceGrid:
    """The signed distance to a watertight mesh, sampled on a grid `spacing` apart over the
    mesh's bounding box grown by `margin` (m), read by trilinear interpolation: the exact
    query's distances and closest points (MeshDistanceModel's methods) at a fifth to a tenth
    of its cost.

    The signed distance is 1-Lipschitz, so the interpolated one is within sqrt(3)/2 spacing
    of the exact one (the trilinear weights' mean distance to a cell's corners is at most
    that), and exact (to float32 rounding) in a cell where it is affine, i.e. the whole cell
    is closest to one face. A large object's grid keeps within `max_nodes` by a wider
    spacing. The closest point is p - d grad d / |grad d|, with the gradient
    of the interpolant. Points outside the grid, and closest points where the interpolated
    gradient is shorter than 1/2 (near the medial axis, where the closest point jumps from
    one face to another), get the exact query.
    """

    def __init__(
        self,
        model: MeshDistanceModel,
        spacing: float,
        margin: float,
        max_nodes: int = MAX_GRID_NODES,
    ) -> None:
        self.model = model
        lower = model.vertices.min(axis=0) - margin
        extent = model.vertices.max(axis=0) + margin - lower
        while np.prod(np.ceil(extent / spacing) + 1) > max_nodes:
            spacing *= 1.05
        self.spacing = spacing
        """The nodes' spacing (m): the one asked for, or wider to keep within `max_nodes`."""
        self.shape = tuple(int(n) for n in np.ceil(extent / spacing) + 1)
        self.origin = lower
        """The grid's first node (m, frame O); node (i, j, k) is origin + spacing (i, j, k)."""
        self.values = self._cached_values()
        """The signed distances (m) at the nodes, flat (x the slowest), float32."""
        self._strides = np.array([self.shape[1] * self.shape[2], self.shape[2], 1])
        self._corners = (CORNERS @ self._strides)[:, None]
        self._lower = lower[:, None].astype(np.float32)
        self._last_cell = np.array(self.shape, dtype=np.float32)[:, None] - 2.0

    def nodes(self) -> np.ndarray:
        """The grid's nodes (nx ny nz, 3) in frame O, x the slowest."""
        axes = [self.origin[k] + self.spacing * np.arange(n) for k, n in enumerate(self.shape)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)

    def _cached_values(self) -> np.ndarray:
        """The node values, from the cache, or computed by the exact query and cached."""
        digest = hashlib.sha256(self.model.vertices.tobytes() + self.model.faces.tobytes())
        digest.update(f"{self.spacing!r} {self.origin.tobytes().hex()} {GRID_FORMAT}".encode())
        path = cache_dir("distance_grids") / f"{digest.hexdigest()[:24]}.npy"
        size = int(np.prod(self.shape))
        if path.is_file():
            values = np.load(path)
            if values.shape == (size,) and values.dtype == np.float32:
                return values
        values = self.model.signed_distances(self.nodes()).astype(np.float32)
        with written_as(path) as temporary:
            np.save(temporary, values)
        return values

    def _cells(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For points p (M, 3): the values at their cells' corners (8, M), the positions in
        the cells (3, M, in cells) and the mask (M,) of the points outside the grid (their
        cell is the nearest one, to be ignored). Coordinates first, for contiguous rows, and
        in float32 like the values: a position of at most a few hundred cells is within 1e-4
        of a cell (0.2 um at 1.5 mm), and the interpolation runs at twice the float64 rate."""
        u = np.subtract(p.T, self._lower, dtype=np.float32, order="C")
        u *= np.float32(1.0 / self.spacing)
        cell = np.floor(u)
        clipped = np.minimum(np.maximum(cell, np.float32(0.0)), self._last_cell)
        outside = (cell[0] != clipped[0]) | (cell[1] != clipped[1]) | (cell[2] != clipped[2])
        u -= clipped
        index = clipped.astype(np.intp)
        flat = index[0] * self._strides[0] + index[1] * self._strides[1] + index[2]
        return self.values.take(flat + self._corners, mode="clip"), u, outside

    def signed_distances(self, p_O: np.ndarray) -> np.ndarray:
        """Interpolated signed distances (...) of p_O (..., 3); NaN outside the grid."""
        p = p_O.reshape(-1, 3)
        v, t, outside = self._cells(p)
        a = v[0:4] + t[0] * (v[4:8] - v[0:4])
        b = a[0:2] + t[1] * (a[2:4] - a[0:2])
        signed = (b[0] + t[2] * (b[1] - b[0])).astype(np.float64)
        signed[outside] = np.nan
        return signed.reshape(p_O.shape[:-1])

    def distances(self, p_O: np.ndarray) -> np.ndarray:
        """Unsigned distances (...) of p_O (..., 3) to the surface (MeshDistanceModel's)."""
        p = p_O.reshape(-1, 3)
        distance = np.abs(self.signed_distances(p))
        outside = np.isnan(distance)
        if outside.any():
            distance[outside] = self.model.distances(p[outside])
        return distance.reshape(p_O.shape[:-1])

    def closest_points(self, p_O: np.ndarray) -> np.ndarray:
        """Closest surface points (..., 3) to p_O (..., 3) (MeshDistanceModel's)."""
        return self.closest_points_and_normals(p_O)[0]

    def closest_points_and_normals(self, p_O: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest surface points (..., 3) to p_O (..., 3) and the unit outward normals there:
        the interpolant's gradient direction, or the exact query's face normals where it
        answers (MeshDistanceModel's)."""
        p = p_O.reshape(-1, 3)
        v, t, outside = self._cells(p)
        along_x = v[4:8] - v[0:4]
        a = v[0:4] + t[0] * along_x
        along_y = a[2:4] - a[0:2]
        b = a[0:2] + t[1] * along_y
        along_z = b[1] - b[0]
        signed = b[0] + t[2] * along_z
        gradient = np.empty((3, len(p)), dtype=np.float32)
        x = along_x[0:2] + t[1] * (along_x[2:4] - along_x[0:2])
        gradient[0] = x[0] + t[2] * (x[1] - x[0])
        gradient[1] = along_y[0] + t[2] * (along_y[1] - along_y[0])
        gradient[2] = along_z
        length = np.sqrt(gradient[0] ** 2 + gradient[1] ** 2 + gradient[2] ** 2)
        exact = outside | (length < 0.5 * self.spacing)
        gradient /= np.maximum(length, np.float32(1e-30))
        normals = gradient.T.astype(np.float64)
        closest = p - signed[:, None] * normals
        if exact.any():
            closest[exact], normals[exact] = self.model.closest_points_and_normals(p[exact])
        return closest.reshape(p_O.shape), normals.reshape(p_O.shape)
