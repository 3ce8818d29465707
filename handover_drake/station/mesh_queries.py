"""Ray casts, signed distances and closest points on an object's triangle mesh, by Open3D's
RaycastingScene (imported when the first query object is made)."""

import numpy as np


class MeshQueries:
    """Ray casts, signed distances and closest points on one triangle mesh (in O)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        import open3d as o3d

        self._o3d = o3d
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor(np.asarray(vertices), dtype=o3d.core.float32),
            o3d.core.Tensor(np.asarray(faces), dtype=o3d.core.uint32),
        )

    def _tensor(self, array: np.ndarray):
        return self._o3d.core.Tensor(np.ascontiguousarray(array, dtype=np.float32))

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance to the first hit (inf: none) and the hit triangle's normal, per ray."""
        shape = origins.shape[:-1]
        rays = np.concatenate([origins, directions], axis=-1).reshape(-1, 6)
        hit = self.scene.cast_rays(self._tensor(rays))
        return (hit["t_hit"].numpy().reshape(shape).astype(float),
                hit["primitive_normals"].numpy().reshape(*shape, 3).astype(float))

    def signed_distance(self, points: np.ndarray, rays: int = 1) -> np.ndarray:
        """Signed distance (m, negative inside) of points (..., 3); the side is the majority
        of `rays` rays' crossing parities (odd: one ray through an edge or a vertex can
        count a crossing twice)."""
        shape = points.shape[:-1]
        query = self._tensor(points.reshape(-1, 3))
        distance = self.scene.compute_signed_distance(query, nsamples=rays)
        return distance.numpy().reshape(shape).astype(float)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distance (m) of points (..., 3) to the surface."""
        shape = points.shape[:-1]
        query = self._tensor(points.reshape(-1, 3))
        return self.scene.compute_distance(query).numpy().reshape(shape).astype(float)

    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The closest surface points (..., 3) and their triangles' normals (..., 3)."""
        shape = points.shape[:-1]
        result = self.scene.compute_closest_points(self._tensor(points.reshape(-1, 3)))
        return (result["points"].numpy().reshape(*shape, 3).astype(float),
                result["primitive_normals"].numpy().reshape(*shape, 3).astype(float))
