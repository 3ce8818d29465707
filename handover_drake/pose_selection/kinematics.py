"""The two-arm chain's forward kinematics and Jacobian in numpy, batched over configurations.

Each arm is a serial chain from the chest (welded to the world through the fixed torso):
X_WH = C_0 Rz(q_1) C_1 ... Rz(q_7) C_7, with each joint's frame on its parent turned so
that its axis is z, and C_k the constant transforms between (the welds folded in). The
constants are read once from the chain's MultibodyPlant, so these are the plant's
kinematics, evaluated for N configurations at once: the pose selection's screen steps
hundreds of candidates' Newton iterations together instead of one Drake call per
candidate and iteration.
"""

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame


def _frame_along(axis: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) whose z column is the unit vector `axis`."""
    helper = np.eye(3)[np.argmin(np.abs(axis))]
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(axis, x), axis])


def rotation_vectors(R: np.ndarray) -> np.ndarray:
    """axis * angle (N, 3) of rotation matrices (N, 3, 3), angle in [0, pi], as Eigen's
    AngleAxis gives it: from the skew part, atan2(sin, cos) for the angle, except within
    about 8 deg of pi, where the skew part vanishes and the quaternion (Shepperd's method)
    is used instead."""
    v = 0.5 * np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0],
                        R[:, 1, 0] - R[:, 0, 1]], axis=1)  # sin(angle) axis
    sin = np.linalg.norm(v, axis=1)
    cos = 0.5 * (R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2] - 1.0)
    scale = np.where(sin > 1e-12, np.arctan2(sin, cos) / np.maximum(sin, 1e-300), 1.0)
    out = scale[:, None] * v
    near_pi = cos < -0.99
    if near_pi.any():
        out[near_pi] = _quaternion_rotation_vectors(R[near_pi])
    return out


def _quaternion_rotation_vectors(R: np.ndarray) -> np.ndarray:
    """axis * angle (N, 3) through the unit quaternion of R (N, 3, 3), largest of w, x, y, z
    first (Shepperd's method), stable at pi."""
    diag = np.diagonal(R, axis1=1, axis2=2)
    trace = diag.sum(axis=1)
    pick = np.argmax(np.concatenate([trace[:, None], diag], axis=1), axis=1)
    quat = np.empty((len(R), 4))  # w, x, y, z
    w = 0.5 * np.sqrt(np.maximum(1.0 + trace, 1e-300))
    quat[:] = np.stack([w, (R[:, 2, 1] - R[:, 1, 2]) / (4 * w),
                        (R[:, 0, 2] - R[:, 2, 0]) / (4 * w),
                        (R[:, 1, 0] - R[:, 0, 1]) / (4 * w)], axis=1)
    for i in range(3):
        m = pick == i + 1
        if not m.any():
            continue
        Rm = R[m]
        j, k = (i + 1) % 3, (i + 2) % 3
        v = 0.5 * np.sqrt(np.maximum(1.0 + Rm[:, i, i] - Rm[:, j, j] - Rm[:, k, k], 0.0))
        out = np.empty((len(Rm), 4))
        out[:, 0] = (Rm[:, k, j] - Rm[:, j, k]) / (4 * v)
        out[:, 1 + i] = v
        out[:, 1 + j] = (Rm[:, j, i] + Rm[:, i, j]) / (4 * v)
        out[:, 1 + k] = (Rm[:, k, i] + Rm[:, i, k]) / (4 * v)
        quat[m] = out
    quat *= np.where(quat[:, :1] < 0.0, -1.0, 1.0)
    norm = np.linalg.norm(quat[:, 1:], axis=1)
    angle = 2.0 * np.arctan2(norm, quat[:, 0])
    return (angle / np.maximum(norm, 1e-300))[:, None] * quat[:, 1:]


class ChainKinematics:
    """X_H1H2 (N, 4, 4) and its Jacobian (N, 6, 14) for chain coordinates q (N, 14).

    `arms`: the two arms' joint names, each shoulder to wrist (the first hand's arm
    first); chain coordinates are the first arm wrist to shoulder, then the second arm
    shoulder to wrist, as :class:`.ik.TwoArmChain` orders them.
    """

    def __init__(self, plant: MultibodyPlant, frame_H1: Frame, frame_H2: Frame,
                 arms: tuple[list[str], list[str]]):
        zero = plant.CreateDefaultContext()  # the torso is welded: only arm positions
        plant.SetPositions(zero, np.zeros(plant.num_positions()))
        world = plant.world_frame()
        self._chains = []
        for names, frame_H in zip(arms, (frame_H1, frame_H2), strict=True):
            frames = [plant.GetJointByName(n).frame_on_parent() for n in names]
            # X_WF_{k+1} = X_WF_k R_k(q_k) X_F_kF_{k+1}, the last link from F_7 to H; at zero
            # angles R_k = I, so the links are relative poses there.
            links = np.array([
                plant.CalcRelativeTransform(zero, a, b).GetAsMatrix4()
                for a, b in zip(frames, [*frames[1:], frame_H], strict=True)
            ])
            # Each joint's frame turned so that its axis is z (A_k e_z = axis_k): then
            # R(axis_k, q) = A_k Rz(q) A_k^T, and the A_k fold into the constants around it.
            A = np.array([np.eye(4)] * (len(names) + 1))
            for k, n in enumerate(names):
                A[k, :3, :3] = _frame_along(np.asarray(plant.GetJointByName(n).revolute_axis()))
            X_WF0 = plant.CalcRelativeTransform(zero, world, frames[0]).GetAsMatrix4()
            links = np.swapaxes(A[:-1], 1, 2) @ links @ A[1:]
            self._chains.append((X_WF0 @ A[0], links[:, :3, :3], links[:, :3, 3]))

    def _arm(self, arm: int, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One arm, q (N, 7) shoulder to wrist: X_WH (N, 4, 4), joint axes and origins in
        the world (N, 7, 3) each."""
        X_WF0, link_R, link_p = self._chains[arm]
        n = len(q)
        R = np.broadcast_to(X_WF0[:3, :3], (n, 3, 3))
        p = np.broadcast_to(X_WF0[:3, 3], (n, 3))
        axes_W, origins_W = np.empty((n, 7, 3)), np.empty((n, 7, 3))
        c, s = np.cos(q), np.sin(q)
        for k in range(7):
            x, y, z = R[:, :, 0], R[:, :, 1], R[:, :, 2]
            axes_W[:, k], origins_W[:, k] = z, p
            ck, sk = c[:, k, None], s[:, k, None]
            turned = np.stack([ck * x + sk * y, ck * y - sk * x, z], axis=2)  # R Rz(q_k)
            p = p + turned @ link_p[k]
            R = turned @ link_R[k]
        X = np.zeros((n, 4, 4))
        X[:, :3, :3], X[:, :3, 3], X[:, 3, 3] = R, p, 1.0
        return X, axes_W, origins_W

    def relative(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """X_H1H2 (N, 4, 4) and J (N, 6, 14): the spatial velocity of H2 (at its origin) in
        H1, expressed in H1, angular rows first, as Drake's CalcJacobianSpatialVelocity."""
        q = np.atleast_2d(q)
        X_WH1, a1, o1 = self._arm(0, q[:, 6::-1])
        X_WH2, a2, o2 = self._arm(1, q[:, 7:])
        R_WH1, p_WH2 = X_WH1[:, :3, :3], X_WH2[:, :3, 3]
        R_H1W = np.swapaxes(R_WH1, 1, 2)
        X_H1H2 = np.zeros_like(X_WH2)
        X_H1H2[:, :3, :3] = R_H1W @ X_WH2[:, :3, :3]
        X_H1H2[:, :3, 3] = (R_H1W @ (p_WH2 - X_WH1[:, :3, 3])[..., None])[..., 0]
        X_H1H2[:, 3, 3] = 1.0
        # The first arm moving H1 about axis a through o: H2 turns by -a and its origin
        # moves by -a x (p_H2 - o) as seen from H1; the second arm's joints move H2 directly.
        axes = np.concatenate([-a1[:, ::-1], a2], axis=1)  # chain order (N, 14, 3)
        origins = np.concatenate([o1[:, ::-1], o2], axis=1)
        linear = np.cross(axes, p_WH2[:, None] - origins)
        J = np.empty((len(q), 6, 14))
        J[:, :3] = np.swapaxes(axes @ R_WH1, 1, 2)  # R_WH1^T a, per column
        J[:, 3:] = np.swapaxes(linear @ R_WH1, 1, 2)
        return X_H1H2, J
