"""What the pose selection returns: one result per candidate and the selection, with JSON.

Joint vectors are in radians; `q` of a candidate is in chain order (first arm reversed,
then the second arm), the arm vectors of :class:`PoseSelection` in iKin order (shoulder to
wrist). Failures are values: an infeasible candidate carries its reason, and `selected` is
-1 when none is feasible.
"""

import dataclasses

import numpy as np
from pydrake.math import RigidTransform


@dataclasses.dataclass
class CandidateResult:
    """One candidate after selection; q in chain order (first arm reversed, second arm)."""

    index: int
    name: str
    feasible: bool
    reason: str
    solved: bool
    position_error: float
    orientation_error: float
    distance: float
    manipulability: float
    score: float
    q: np.ndarray
    X_H1Oj: RigidTransform
    X_H1Oj_approach: RigidTransform
    moment_arm: float = float("nan")
    """Distance of the centre of mass from the second hand's pinch axis for a fingertip
    grasp, 0 for a palm grasp (the palm takes the moment); m, nan: no finger reaches."""
    finger_spread: float = float("nan")
    """Distance between the second hand's index and middle fingertips on the object (m)."""
    fingertip: bool = False
    """The candidate is a fingertip grasp (:attr:`.candidates.Candidate.fingertip`)."""

    def to_json_dict(self) -> dict:
        return {
            "index": self.index,
            "name": self.name,
            "feasible": bool(self.feasible),
            "reason": self.reason,
            "solved": bool(self.solved),
            "position_error": self.position_error,
            "orientation_error": self.orientation_error,
            "distance": self.distance,
            "manipulability": self.manipulability,
            "score": self.score,
            "moment_arm": self.moment_arm,
            "finger_spread": self.finger_spread,
            "fingertip": bool(self.fingertip),
            "q": [float(v) for v in self.q],
        }


@dataclasses.dataclass
class PoseSelection:
    """The outcome: selected index (-1: none), ranking best first, timing (s)."""

    selected: int
    order: list[int]
    seconds: float
    candidates: list[CandidateResult]
    q_first: np.ndarray
    q_second: np.ndarray
    q_first_waypoint: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(7))
    q_second_waypoint: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(7))
    """Joints (iKin order) at the approach waypoint of the selected candidate; the
    current arms when none is feasible. q_first_waypoint equals q_first."""
    waypoint_position_error: float = float("nan")
    waypoint_orientation_error: float = float("nan")
    q_first_retreat: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(7))
    """First arm joints (iKin order) with H1 backed off the object; q_first when none."""
    first_retreat: float = 0.0
    """The distance of that retreat (m); 0 when the first arm could not back off."""
    q_second_approach: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 7)))
    """Second arm joints (iKin order) on the straight approach between the waypoint and
    q_second, from the waypoint on: (approach_path_steps - 1, 7); empty when none is feasible."""
    second_moment_arm: float = 0.0
    """The selected fingertip grasp's largest moment arm of the weight about its pinch axis,
    at q_j* or with the second arm at its posture of the call (m); 0 for a palm grasp."""

    def to_json_dict(self) -> dict:
        return {
            "selected": self.selected,
            "seconds": self.seconds,
            "order": [int(j) for j in self.order],
            "q_first": [float(v) for v in self.q_first],
            "q_second": [float(v) for v in self.q_second],
            "q_first_waypoint": [float(v) for v in self.q_first_waypoint],
            "q_second_waypoint": [float(v) for v in self.q_second_waypoint],
            "q_second_approach": [[float(v) for v in q] for q in self.q_second_approach],
            "q_first_retreat": [float(v) for v in self.q_first_retreat],
            "first_retreat": float(self.first_retreat),
            "second_moment_arm": float(self.second_moment_arm),
            "waypoint_position_error": float(self.waypoint_position_error),
            "waypoint_orientation_error": float(self.waypoint_orientation_error),
            "candidates": [c.to_json_dict() for c in self.candidates],
        }
