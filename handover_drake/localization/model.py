"""The object model of the proximity likelihood (Eqs. 6-7): exact distances to mesh faces.

Eq. 6 takes, for a measurement y, the most likely face, i.e. the face at the
shortest Euclidean distance d_i(y, x) (Eq. 7). The closest point over all
faces is exactly what Open3D's RaycastingScene answers (a BVH over the
triangles), so the model wraps one. Meshes above `max_faces` are decimated
first (the original used ~100 faces for boxes, ~250 for cylinders).
"""

import numpy as np
import open3d as o3d
import trimesh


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
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            o3d.core.Tensor(vertices.astype(np.float32)), o3d.core.Tensor(faces.astype(np.uint32))
        )
        hull = self.mesh.convex_hull.vertices
        self.diameter = float(np.max(np.linalg.norm(hull[:, None] - hull[None], axis=-1)))

    def closest_points(self, p_O: np.ndarray) -> np.ndarray:
        """Closest surface points (..., 3) to the points p_O (..., 3), both in frame O."""
        query = np.ascontiguousarray(p_O.reshape(-1, 3), dtype=np.float32)
        closest = self._scene.compute_closest_points(o3d.core.Tensor(query))["points"].numpy()
        return closest.astype(np.float64).reshape(p_O.shape)

    def closest_points_and_normals(self, p_O: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest surface points (..., 3) to p_O (..., 3) and the unit normals of their faces."""
        query = np.ascontiguousarray(p_O.reshape(-1, 3), dtype=np.float32)
        answer = self._scene.compute_closest_points(o3d.core.Tensor(query))
        closest = answer["points"].numpy().astype(np.float64).reshape(p_O.shape)
        normals = answer["primitive_normals"].numpy().astype(np.float64).reshape(p_O.shape)
        return closest, normals

    def distances(self, p_O: np.ndarray) -> np.ndarray:
        """Unsigned distances (...) of the points p_O (..., 3) to the surface: min_i d_i (Eq. 7)."""
        query = np.ascontiguousarray(p_O.reshape(-1, 3), dtype=np.float32)
        distance = self._scene.compute_distance(o3d.core.Tensor(query)).numpy()
        return distance.astype(np.float64).reshape(p_O.shape[:-1])
