"""Corrections of the second hand's approach from what the robot senses (issue 22), pure.

:func:`shift_hand` moves an arm's joint target so that its hand translates by a given vector
with its orientation kept: a few Gauss-Newton steps of the differential kinematics, the
look's offsets being centimetres, where one linearization is off by a fraction of a
millimetre. :func:`shifted_plan` applies it to the approach's via points and final target.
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
