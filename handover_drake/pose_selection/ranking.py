"""The two sequential rankings of Sec. 3.4 (Eq. 10 and 11), on numpy arrays.

1. Distance (Eq. 10): d_j = ||p_Oj,H1||, the first hand's position in the
   candidate frame Oj; farther is better (less chance of touching the first
   hand). It depends only on X_H1Oj, not on the IK solution.
2. Manipulability (Eq. 11): m_j = sqrt(det(J J^T)) of the 14-DOF chain at
   q_j*; larger is better.

How the second ranking "updates" the first: each feasible candidate gets
r_d, the number of feasible candidates with a strictly smaller distance, and
r_m, likewise for manipulability (ties share the lower rank); its score is
r_d + r_m, the highest score wins and ties in the score go to the larger
distance (the first ranking has priority), then to the larger
manipulability. This is the rank sum of the original implementation
(docs/references.md#ranking-of-the-original), without its 1 / orientation-error
term: Eq. 9 already minimises the orientation error and the paper ranks on d and m
only. A near pose can therefore not win on manipulability alone unless it is also among the best
reachable (Fig. 9: the farther poses survive the first ranking, the most
manipulable of them is chosen). Infeasible candidates score -1 and rank last.

3. Hold (ours, when `hold` is given): h_j, the distance [m] of the object's centre of mass
   from the second hand's pinch axis at candidate j, the weight's lever about that axis in
   its worst orientation; nearer is better, r_h counts the feasible candidates with a
   strictly larger h, and the score is r_d + r_m + r_h. The grip is sized for the static
   moment only, so the release's jolt and the arm's moves home (moments that grow with h)
   are what a pinch far from the centre of mass cannot hold, and Eq. 10 alone favours the
   far ends of the object, away from the first hand near its centre of mass.
"""

import dataclasses

import numpy as np

TIE_TOLERANCE = 1e-9


@dataclasses.dataclass
class Ranking:
    """score (N,), order (N,) best first, selected index (-1 when none is feasible)."""

    score: np.ndarray
    order: np.ndarray
    selected: int


def ranks(values: np.ndarray, tolerance: float = TIE_TOLERANCE) -> np.ndarray:
    """For each value, how many values are smaller by more than `tolerance`."""
    values = np.asarray(values, dtype=float)
    return np.sum(values[None, :] < values[:, None] - tolerance, axis=1)


def rank_candidates(
    distance: np.ndarray, manipulability: np.ndarray, feasible: np.ndarray,
    hold: np.ndarray | None = None,
) -> Ranking:
    """Sequential ranking by distance (Eq. 10) then manipulability (Eq. 11), and with `hold`
    (m, the centre of mass's distance from each pinch axis) the hold rank of the module
    docstring in the sum."""
    distance = np.asarray(distance, dtype=float)
    manipulability = np.asarray(manipulability, dtype=float)
    feasible = np.asarray(feasible, dtype=bool)
    score = np.full(len(distance), -1.0)
    if feasible.any():
        score[feasible] = ranks(distance[feasible]) + ranks(manipulability[feasible])
        if hold is not None:
            score[feasible] += ranks(-np.asarray(hold, dtype=float)[feasible])
    # np.lexsort sorts by the last key first.
    order = np.lexsort((-manipulability, -distance, -score))
    selected = int(order[0]) if feasible.any() else -1
    return Ranking(score=score, order=order, selected=selected)
