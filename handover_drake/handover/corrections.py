"""Corrections of the second hand's approach from what the robot senses (issue 22), pure.

:func:`shift_hand` moves an arm's joint target so that its hand translates by a given vector
with its orientation kept: a few Gauss-Newton steps of the differential kinematics, the
look's offsets being centimetres, where one linearization is off by a fraction of a
millimetre. :func:`shifted_plan` applies it to the approach's via points and final target.
:func:`recentre_offset` is the tactile-guided second grasp's measure: where the second hand's
first contacts put the object relative to its planned pose; :func:`off_surface`, the way off
the surface they met. :func:`deeper_by` is how much deeper the grasp pose goes along the
approach (corrections.depth_margin).
"""

import dataclasses
from collections.abc import Callable

import numpy as np
from scipy.spatial.transform import Rotation

from handover_drake.handover.supervisor import Plan

STEPS = 3
"""Gauss-Newton steps of :func:`shift_hand`: each squares the relative error."""


def shift_hand(
    q: np.ndarray,
    delta_W: np.ndarray,
    pose: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], np.ndarray],
    lower: np.ndarray,
    upper: np.ndarray,
) -> np.ndarray:
    """The arm angles (n,) near `q` whose hand pose is pose(q) translated by delta_W (3,, m,
    world frame) with the same orientation.

    pose(q): the hand's 4x4 X_WH; jacobian(q): its (6, n) spatial Jacobian, angular rows
    first (Drake's order). Each step solves the 6 x n system in least squares (the minimum
    joint move for a redundant arm) and clips to [lower, upper] (rad).
    """
    q = np.asarray(q, dtype=float)
    X_goal = np.asarray(pose(q), dtype=float).copy()
    X_goal[:3, 3] += np.asarray(delta_W, dtype=float)
    for _ in range(STEPS):
        X = pose(q)
        rotation = Rotation.from_matrix(X_goal[:3, :3] @ X[:3, :3].T).as_rotvec()
        error = np.concatenate([rotation, X_goal[:3, 3] - X[:3, 3]])
        q = np.clip(q + np.linalg.lstsq(jacobian(q), error, rcond=None)[0], lower, upper)
    return q


def shifted_plan(plan: Plan, second_arm: np.ndarray, shift: Callable[[np.ndarray], np.ndarray]
                 ) -> Plan:
    """The plan with the second arm's final target, approach via points and retreat posture
    replaced by shift(their 7 angles); the waypoint stays. The via points before the look
    point are already passed: they move only for the back-off."""

    def moved(q: np.ndarray) -> np.ndarray:
        q = np.array(q, dtype=float)
        q[second_arm] = shift(q[second_arm])
        return q

    q_final = moved(plan.q_final)
    q_retreat = None if plan.q_retreat is None else np.array(plan.q_retreat, dtype=float)
    if q_retreat is not None:
        q_retreat[second_arm] = q_final[second_arm]
    return dataclasses.replace(plan, q_final=q_final, q_retreat=q_retreat,
                               approach=tuple(moved(q) for q in plan.approach))


def recentre_offset(points_H: np.ndarray, planned_H: np.ndarray, normals_H: np.ndarray,
                    touching: np.ndarray, axes_H: np.ndarray, max_correction: float
                    ) -> np.ndarray:
    """The object's offset from its planned pose (m, (3,), hand frame H) that the touching
    fingertips' contacts show, along the given hand axes only.

    points_H: the sensed contact points (n, 3); planned_H and normals_H: the closest points
    of the planned object's surface to them and its outward unit normals there (n, 3).
    A contact at p on the true surface, s = n.(p - c) outside the planned one, says the
    object moved by d with n.d = s; the minimum-norm least-squares d over the touching
    fingertips, restricted to the span of axes_H (k, 3), leaves every direction no contact
    measures unchanged, and opposite contacts that disagree (a symmetric pinch) cancel.
    A contact farther than `max_correction` from the planned surface, or not finite, is a bad
    reading, not the object, and is left out; the offset is clipped to `max_correction` in
    norm.
    """
    points_H = np.asarray(points_H, dtype=float)
    normals = np.asarray(normals_H, dtype=float)
    outside = np.einsum("ij,ij->i", normals, points_H - np.asarray(planned_H, dtype=float))
    kept = (np.asarray(touching, dtype=bool) & np.all(np.isfinite(points_H), axis=1)
            & (np.abs(np.nan_to_num(outside, nan=np.inf)) <= max_correction))
    if not kept.any():
        return np.zeros(3)
    normals, outside = normals[kept], outside[kept]
    axes = np.asarray(axes_H, dtype=float).reshape(-1, 3)
    coefficients = np.linalg.lstsq(normals @ axes.T, outside, rcond=1e-6)[0]
    offset = axes.T @ coefficients
    norm = float(np.linalg.norm(offset))
    return offset * (max_correction / norm) if norm > max_correction else offset


def off_surface(normals_H: np.ndarray, touching: np.ndarray) -> np.ndarray:
    """The unit direction (3,) that takes the touching fingertips off the surface they met:
    the mean of their planned outward normals (n, 3), the object's surface pointing at the
    hand; zero when none touches with a finite normal or the normals cancel (a pinch from
    both sides, where no step clears both)."""
    normals = np.asarray(normals_H, dtype=float)
    kept = np.asarray(touching, dtype=bool) & np.all(np.isfinite(normals), axis=1)
    if not kept.any():
        return np.zeros(3)
    mean = normals[kept].mean(axis=0)
    norm = float(np.linalg.norm(mean))
    return mean / norm if norm > 1e-6 else np.zeros(3)


def deeper_by(room: float, margin: float) -> float:
    """How much deeper (m) the grasp pose goes along its approach: `margin`, less whatever
    would leave the palm nearer than `margin` to the estimated object (`room`, m, the palm's
    clearance to it at the planned pose), never negative, so that an object `margin` nearer
    than the estimate still clears the palm; 0 for a room that is not finite."""
    if not np.isfinite(room):
        return 0.0
    return float(np.clip(room - margin, 0.0, margin))
