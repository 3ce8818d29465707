"""ZYZ Euler angles of the filter state (Eq. 3): R = Rz(phi) Ry(theta) Rz(psi), vectorized."""

import numpy as np


def euler_zyz_to_matrix(angles: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of ZYZ Euler angles (..., 3) = (phi, theta, psi)."""
    cf, ct, cp = (np.cos(angles[..., i]) for i in range(3))
    sf, st, sp = (np.sin(angles[..., i]) for i in range(3))
    rotation = np.empty(angles.shape[:-1] + (3, 3))
    rotation[..., 0, 0] = cf * ct * cp - sf * sp
    rotation[..., 0, 1] = -cf * ct * sp - sf * cp
    rotation[..., 0, 2] = cf * st
    rotation[..., 1, 0] = sf * ct * cp + cf * sp
    rotation[..., 1, 1] = -sf * ct * sp + cf * cp
    rotation[..., 1, 2] = sf * st
    rotation[..., 2, 0] = -st * cp
    rotation[..., 2, 1] = st * sp
    rotation[..., 2, 2] = ct
    return rotation


def matrix_to_euler_zyz(rotation: np.ndarray) -> np.ndarray:
    """ZYZ Euler angles (..., 3), theta in [0, pi]; at gimbal lock psi = 0."""
    theta = np.arccos(np.clip(rotation[..., 2, 2], -1.0, 1.0))
    regular = np.sin(theta) > 1e-9
    phi = np.where(
        regular,
        np.arctan2(rotation[..., 1, 2], rotation[..., 0, 2]),
        np.arctan2(-rotation[..., 0, 1], rotation[..., 1, 1]),
    )
    psi = np.where(regular, np.arctan2(rotation[..., 2, 1], -rotation[..., 2, 0]), 0.0)
    return np.stack([phi, theta, psi], axis=-1)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def random_rotations(count: int, rng: np.random.Generator) -> np.ndarray:
    """`count` rotation matrices uniform on SO(3) (normalized Gaussian quaternions)."""
    q = rng.normal(size=(count, 4))
    w, x, y, z = (q / np.linalg.norm(q, axis=1, keepdims=True)).T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def rotate_zyz(
    cos: np.ndarray, sin: np.ndarray, vectors: np.ndarray, inverse: bool = False
) -> np.ndarray:
    """R v, or R^T v when `inverse`, for the cosines and sines (3, K) of ZYZ angles and
    vectors (3, K), coordinates first: three planar rotations (R = Rz(phi) Ry(theta)
    Rz(psi)), a third of the products of euler_zyz_to_matrix's matrices and none of their
    temporaries."""
    x, y, z = vectors
    for axis in (0, 1, 2) if inverse else (2, 1, 0):
        c, s = cos[axis], (-sin[axis] if inverse else sin[axis])
        if axis == 1:
            x, z = c * x + s * z, c * z - s * x
        else:
            x, y = c * x - s * y, s * x + c * y
    return np.stack([x, y, z])
