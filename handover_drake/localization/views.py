"""Synthetic partial views of an object and the ADD-S error, for tests and the benchmark.

A view is what a depth camera at the origin of the cloud frame C, looking along
+z, sees of the object at X_CO: the first ray hits on the mesh, on a grid of
rays `spacing` apart at the object's distance, with Gaussian noise (per axis, or
along the rays growing with depth squared as a stereo camera's). Fingertip
contacts are points on the far side of the object, where a hand holding it in
front of the camera would touch it. The in-hand disturbances: fingertip patches
hidden from a view, and residual hand points scattered around the object.
"""

import numpy as np
import trimesh

from handover_drake.localization.euler import random_rotations
from handover_drake.localization.model import MeshDistanceModel
from handover_drake.station.mesh_queries import MeshQueries


def random_pose(
    rng: np.random.Generator, distance: float = 0.5, spread: float = 0.05
) -> np.ndarray:
    """A random X_CO: uniform rotation, position `distance` ahead of the camera +- `spread`."""
    transform = np.eye(4)
    transform[:3, :3] = random_rotations(1, rng)[0]
    transform[:3, 3] = np.array([0.0, 0.0, distance]) + rng.uniform(-spread, spread, 3)
    return transform


def _cast(
    mesh: trimesh.Trimesh, X_CO: np.ndarray, spacing: float
) -> tuple[np.ndarray, np.ndarray, int]:
    """The rays' unit directions (H W, 3, row-major), their first hits' distances (H W, inf
    where they miss) and the grid's width W: a square grid of rays `spacing` apart at the
    object's distance, wide enough to see all of the mesh posed at X_CO."""
    posed = mesh.copy().apply_transform(X_CO)
    depth = X_CO[2, 3]
    radius = np.linalg.norm(posed.vertices[:, :2] - X_CO[:2, 3], axis=1).max()
    steps = np.arange(-radius, radius + spacing, spacing) / depth
    u, v = np.meshgrid(steps + X_CO[0, 3] / depth, steps + X_CO[1, 3] / depth)
    directions = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], axis=1)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    hit, _ = MeshQueries(posed.vertices, posed.faces).cast(np.zeros_like(directions), directions)
    return directions, hit, len(steps)


def render_view(
    mesh: trimesh.Trimesh,
    X_CO: np.ndarray,
    rng: np.random.Generator,
    noise: float = 0.0015,
    spacing: float = 0.002,
) -> np.ndarray:
    """Ray-cast points (N, 3) in C of the mesh posed at X_CO, with N(0, noise^2) per axis."""
    directions, hit, _ = _cast(mesh, X_CO, spacing)
    visible = np.isfinite(hit)
    points = directions[visible] * hit[visible, None]
    return points + rng.normal(scale=noise, size=points.shape)


def render_stereo_view(
    mesh: trimesh.Trimesh,
    X_CO: np.ndarray,
    rng: np.random.Generator,
    noise_per_z2: float,
    spacing: float = 0.002,
) -> tuple[np.ndarray, np.ndarray, int]:
    """A stereo-like view of the mesh posed at X_CO: the ray-cast points (N, 3) in C, each
    moved along its ray by N(0, (noise_per_z2 z^2)^2) (z its depth, m; noise_per_z2 in 1/m,
    a profile's NoiseConfig.depth_std_per_z2), their pixels (N, row-major) and the grid's
    width."""
    directions, hit, width = _cast(mesh, X_CO, spacing)
    pixels = np.flatnonzero(np.isfinite(hit))
    z = hit[pixels] * directions[pixels, 2]
    along = hit[pixels] + noise_per_z2 * z**2 * rng.standard_normal(len(pixels))
    return directions[pixels] * along[:, None], pixels, width


def far_side_contacts(
    mesh: trimesh.Trimesh, X_CO: np.ndarray, rng: np.random.Generator, count: int = 3
) -> np.ndarray:
    """`count` surface points (K, 3) in C whose normals face away from the camera."""
    points_O, faces = trimesh.sample.sample_surface(mesh, 400, seed=int(rng.integers(2**31)))
    points_C = points_O @ X_CO[:3, :3].T + X_CO[:3, 3]
    normals_C = mesh.face_normals[faces] @ X_CO[:3, :3].T
    away = np.einsum("ij,ij->i", normals_C, points_C) > 0.3 * np.linalg.norm(points_C, axis=1)
    candidates = points_C[away] if away.any() else points_C
    return candidates[rng.choice(len(candidates), size=count, replace=False)]


def hide_patches(
    points: np.ndarray, rng: np.random.Generator, count: int = 3, radius: float = 0.01
) -> np.ndarray:
    """The view points (N, 3) without those within `radius` (m) of `count` of them drawn at
    random: what the fingertips (about 1 cm, perception.synthetic) of a holding hand hide."""
    centres = points[rng.choice(len(points), size=count, replace=False)]
    near = np.linalg.norm(points[:, None] - centres[None], axis=-1).min(axis=1) < radius
    return points[~near]


def add_residual_points(
    points: np.ndarray,
    share: float,
    rng: np.random.Generator,
    offsets: tuple[float, float] = (0.005, 0.025),
) -> np.ndarray:
    """The view points (N, 3) with residual points appended so that they are `share` of the
    result: view points moved in a random direction by a distance uniform in `offsets` (m),
    as points of the hand that the perception filters left scatter around the object."""
    count = int(round(share * len(points) / (1.0 - share)))
    base = points[rng.integers(len(points), size=count)]
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    distance = rng.uniform(*offsets, size=(count, 1))
    return np.vstack([points, base + distance * direction])


def add_s(
    model: MeshDistanceModel,
    samples_O: np.ndarray,
    X_CO_estimate: np.ndarray,
    X_CO_true: np.ndarray,
) -> float:
    """ADD-S (m): mean over model points, placed at the estimated pose, of the distance to
    the closest point of the surface at the true pose (exact, not to a point sample).
    Symmetry-aware: zero for any pose that maps the surface onto itself."""
    X_true_estimate = np.linalg.solve(X_CO_true, X_CO_estimate)
    moved = samples_O @ X_true_estimate[:3, :3].T + X_true_estimate[:3, 3]
    return float(model.distances(moved).mean())


def add(samples_O: np.ndarray, X_CO_estimate: np.ndarray, X_CO_true: np.ndarray) -> float:
    """ADD (m): mean distance between the model points placed at the estimated and at the
    true pose; the error for objects without a symmetry."""
    X_true_estimate = np.linalg.solve(X_CO_true, X_CO_estimate)
    moved = samples_O @ X_true_estimate[:3, :3].T + X_true_estimate[:3, 3]
    return float(np.linalg.norm(moved - samples_O, axis=1).mean())
