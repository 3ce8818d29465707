"""Pose selection end to end (Sec. 3.4) and its LeafSystem.

:class:`PoseSelectionEngine` runs, for an estimated in-hand object pose
X_H1O and the current arm postures:
1. the candidate frames X_H1Oj = X_H1O X_OOj (X_OOj = the candidate X_OH2);
2. finger avoidance on the final and approach poses (:mod:`.avoidance`);
3. Eq. 9 by Ipopt for every candidate that is not rejected (:mod:`.ik`);
4. the distance (Eq. 10) and manipulability (Eq. 11) rankings (:mod:`.ranking`);
5. the approach waypoint's joints for the best candidate (Sec. 3.5): Eq. 9
   for X_H1Oj_approach with the first arm held at q_first*, warm-started
   from q_j* (:meth:`.ik.TwoArmChain.solve_waypoint`), so that only the
   second arm moves between waypoint and final pose. If that solve fails
   the candidate becomes infeasible and the ranking is redone without it,
   as it is when the moves to the waypoint sweep the hand through the
   object or the first hand, or carry the object into the chest. For a
   candidate the IK reaches off its orientation (Eq. 9 minimises that error,
   it does not bound it), the open second hand's fingertips must also keep
   off the object on the joint-space approach from the waypoint to q_j*: a
   hand turned 24 deg off the bottle's candidate struck it with its thumb.
6. the first hand's retreat (ours): the first arm's joints that back H1
   off the object, straight back along its palm normal or back and
   sideways, the second arm held at q_j*, found by the pre-solve's Newton
   steps (:meth:`.ik.TwoArmChain.reach`), such that the open first hand's
   fingertips stay off the object on the way there and its boxes stay off
   the object's box while both arms then move home, the second carrying the
   object. After the release the open first hand leaves the object that way,
   instead of sweeping its fingers through it. A candidate without such a
   retreat is passed over for the next; when none has one, the best of them
   is selected and its first hand opens where it is.
Failures are values: a candidate is infeasible with a reason, and
`selected` is -1 when none is feasible.

Finger avoidance rejects a candidate when the second hand, open, meets the
first hand on the straight approach from the waypoint or at the final pose,
or, closed at its touching angles (precomputed per candidate from X_OH2
alone), meets it at the final pose; a candidate none of whose fingers can
reach the object is rejected too.

:class:`PoseSelector` wraps it with ports
- input  ``X_H1O``     (AbstractValue RigidTransform): object pose in the first hand;
- input  ``q_arms``    (vector 14): first arm then second arm, each shoulder to wrist;
- output ``selected``  (vector 1): index j* (-1 when none is feasible);
- output ``q_first``   (vector 7), ``q_second`` (vector 7): q_j* per arm, shoulder
  to wrist (the current arms when none is feasible);
- output ``X_H1H2``    (AbstractValue RigidTransform): the selected final pose of H2 in H1;
- output ``X_H1H2_approach`` (AbstractValue RigidTransform): its approach waypoint;
- output ``q_first_waypoint`` (vector 7), ``q_second_waypoint`` (vector 7): the
  joints at the waypoint (q_first_waypoint equals q_first);
- output ``q_first_retreat`` (vector 7): the first arm backed off the object
  after the release (q_first when no retreat was found);
- output ``selection`` (AbstractValue PoseSelection): the full ranking.
The selection is cached on the two inputs, so it is computed once per estimate.
"""

import dataclasses
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, Context, LeafSystem, ValueProducer

from handover_drake.objects import ObjectModel
from handover_drake.pose_selection.avoidance import (
    Boxes,
    approach_path,
    hand_boxes,
    hands_collide,
    hands_collide_each,
    join_boxes,
    object_box,
    stack_boxes,
)
from handover_drake.pose_selection.candidates import (
    CandidateSet,
    approach_pose,
    candidates_for,
)
from handover_drake.pose_selection.config import PoseSelectionConfig
from handover_drake.pose_selection.ik import IkConfig, IkSolution, TwoArmChain, orientation_error
from handover_drake.pose_selection.ranking import rank_candidates
from handover_drake.station.config import GRAVITY
from handover_drake.station.hands import FINGERS, HandDirections
from handover_drake.station.placement import (
    CONTACT_DEPTH,
    fingertip_centers,
    fingertip_points,
    pinch_axis,
    pinch_geometry,
    touching_angles,
)

TOUCH_SAMPLES = 461  # proximal angles searched, as placement.touching_angles
TOUCH_STRIDE = 10
# Below this Eq. 9 cost (about 0.3 deg) and within epsilon the IK pose is the candidate
# pose, whose closed-hand check was done once at construction.
SAME_POSE_ORIENTATION_ERROR = 1e-4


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
            "candidates": [
                {
                    "index": c.index,
                    "name": c.name,
                    "feasible": bool(c.feasible),
                    "reason": c.reason,
                    "solved": bool(c.solved),
                    "position_error": c.position_error,
                    "orientation_error": c.orientation_error,
                    "distance": c.distance,
                    "manipulability": c.manipulability,
                    "score": c.score,
                    "moment_arm": c.moment_arm,
                    "finger_spread": c.finger_spread,
                    "fingertip": bool(c.fingertip),
                    "q": [float(v) for v in c.q],
                }
                for c in self.candidates
            ],
        }


class PoseSelectionEngine:
    """Candidates, chain and avoidance boxes of one object and first hand, reused per call."""

    def __init__(
        self,
        model: ObjectModel,
        first_hand: str = "left",
        config: PoseSelectionConfig | None = None,
        candidates: CandidateSet | None = None,
    ):
        self.config = config or PoseSelectionConfig()
        self.config.validate()
        self.model = model
        self.chain = TwoArmChain(first_hand, self.config.ik)
        self.first_hand, self.second_hand = first_hand, self.chain.second_hand
        self.candidates = candidates or candidates_for(model, self.second_hand)
        self._fallback = np.array([c.fallback for c in self.candidates.candidates], bool)
        X_OOj = self.candidates.poses()
        X_OOj_approach = np.array([
            approach_pose(
                RigidTransform(X), self.second_hand, self.candidates.config, c.fingertip
            ).GetAsMatrix4()
            for X, c in zip(X_OOj, self.candidates.candidates, strict=True)
        ])
        self._X_OOj, self._X_OOj_approach = X_OOj, X_OOj_approach
        avoid = self.config.avoidance
        self._boxes_H2 = hand_boxes(
            self.config.hand, self.second_hand, np.full(3, avoid.second_proximal),
            np.full(3, avoid.second_distal), avoid.margin,
        )
        self._boxes_H1_open = hand_boxes(  # the first hand after the release, as open
            self.config.hand, self.first_hand, np.full(3, avoid.second_proximal),
            np.full(3, avoid.second_distal), avoid.margin,
        )
        self._open_tips_H2, self._open_tips_H1 = (np.concatenate([
            fingertip_centers(self.config.hand, side, finger,
                              np.array([avoid.second_proximal]), avoid.second_distal)
            for finger in FINGERS
        ]) for side in (self.second_hand, self.first_hand))
        self._pool = (
            _SolverWorker(first_hand, self.config.ik) if self.config.workers > 1 else None
        )
        # The second hand closed on the object: touching angles depend on X_OH2 only.
        self._scene = None
        self.second_proximal = np.full((len(X_OOj), 3), np.nan)
        self.moment_arm = np.full(len(X_OOj), np.nan)
        self.finger_spread = np.full(len(X_OOj), np.nan)
        self._boxes_H2_closed: list = []
        for j, X in enumerate(X_OOj):
            proximal = self._second_touching_angles(RigidTransform(X))
            if proximal is None:
                self._boxes_H2_closed.append(None)
                continue
            self.second_proximal[j] = proximal
            self.moment_arm[j], self.finger_spread[j] = pinch_geometry(
                self.config.hand, self.second_hand, proximal, avoid.second_distal,
                RigidTransform(X).inverse().multiply(model.center_of_mass),
            )
            if not self.candidates.candidates[j].fingertip:
                self.moment_arm[j] = 0.0  # the palm, behind the object, takes its moment
            self._boxes_H2_closed.append(hand_boxes(
                self.config.hand, self.second_hand, self.second_proximal[j],
                np.full(3, avoid.second_distal), avoid.margin,
            ))

    def first_hand_boxes(self, X_H1O: RigidTransform, proximal: np.ndarray | None = None):
        """Boxes of the first hand, its fingers at `proximal` or touching the object at X_H1O."""
        distal = np.full(3, self.config.first_distal)
        if proximal is None:
            try:
                proximal = touching_angles(
                    self.model, self.config.hand, self.first_hand, X_H1O, self.config.first_distal
                )
            except ValueError:  # a finger cannot reach: envelope it straight up
                proximal = np.zeros(3)
        return hand_boxes(
            self.config.hand, self.first_hand, proximal, distal, self.config.avoidance.margin
        )

    def select(
        self,
        X_H1O: RigidTransform,
        q_first: np.ndarray,
        q_second: np.ndarray,
        first_proximal: np.ndarray | None = None,
    ) -> PoseSelection:
        """Rank all candidates for the object at X_H1O, arms at q_first, q_second (iKin order)."""
        start = time.perf_counter()
        X_H1O_m = X_H1O.GetAsMatrix4()
        X_H1Oj = X_H1O_m @ self._X_OOj
        X_H1Oj_approach = X_H1O_m @ self._X_OOj_approach
        distance = np.linalg.norm(X_H1Oj[:, :3, 3], axis=1)  # Eq. 10
        path = approach_path(X_H1Oj, X_H1Oj_approach, self.config.avoidance.approach_steps)
        boxes_H1 = self.first_hand_boxes(X_H1O, first_proximal)
        collide = hands_collide(boxes_H1, self._boxes_H2, path).any(axis=1)
        reaches = np.array([b is not None for b in self._boxes_H2_closed])
        check = np.flatnonzero(reaches & ~collide)
        if len(check):
            closed = stack_boxes([self._boxes_H2_closed[j] for j in check])
            collide[check] = hands_collide_each(boxes_H1, closed, X_H1Oj[check])
        q_home = self.chain.chain_from_arms(q_first, q_second)
        q_start = q_home
        to_solve = (~collide & reaches) | self.config.solve_rejected
        solutions = {}
        if self._pool is not None and self.config.ik.warm_start == "home":
            indices = np.flatnonzero(to_solve)
            remote = [int(j) for j in indices[1::2]]
            self._pool.send(X_H1Oj[remote], q_home)
            try:
                for j in indices[0::2]:
                    solutions[int(j)] = self.chain.solve(RigidTransform(X_H1Oj[j]), q_home)
            finally:
                solutions.update(zip(remote, self._pool.receive(), strict=True))
        results = []
        weight_arm = np.full(len(self.candidates.candidates), np.nan)  # m, feasible ones
        for j, candidate in enumerate(self.candidates.candidates):
            X_target = RigidTransform(X_H1Oj[j])
            solved = bool(to_solve[j])
            if solved:
                ik = solutions[j] if j in solutions else self.chain.solve(X_target, q_start)
                q, feasible, reason = ik.q, ik.converged, ik.reason
                position_error, rotation_error = ik.position_error, ik.orientation_error
                if feasible and self.config.ik.warm_start == "previous":
                    q_start = ik.q
                if (feasible and not collide[j] and reaches[j]
                        and rotation_error > SAME_POSE_ORIENTATION_ERROR):
                    reason = self._closed_hand_check(X_H1O, boxes_H1, q)
                    feasible = not reason
            else:
                q, feasible, reason = q_home, False, ""
                X_OjH2 = X_target.inverse() @ self.chain.X_H1H2(q)
                position_error = float(np.linalg.norm(X_OjH2.translation()))
                rotation_error = orientation_error(X_OjH2.rotation().matrix())
            if collide[j] or not reaches[j]:
                feasible = False
                why = (
                    "hands collide on approach or at the final pose" if collide[j]
                    else "a finger of the second hand cannot reach the object"
                )
                reason = "; ".join(r for r in (why, reason) if r)
            if feasible:
                weight_arm[j] = self.gravity_moment_arm(j, [q, q_home])
                moment = self.model.spec.mass * GRAVITY * weight_arm[j]
                limit = self.candidates.config.max_weight_moment
                if moment > limit:
                    feasible = False
                    reason = (f"the weight's moment about the second hand's pinch axis, "
                              f"{moment:.3f} N m, exceeds the candidates' max_weight_moment "
                              f"{limit:.3f} N m")
            results.append(CandidateResult(
                index=j, name=candidate.name, feasible=feasible, reason=reason, solved=solved,
                position_error=position_error, orientation_error=rotation_error,
                distance=float(distance[j]), manipulability=self.chain.manipulability(q),
                score=-1.0, q=q, X_H1Oj=X_target,
                X_H1Oj_approach=RigidTransform(X_H1Oj_approach[j]),
                moment_arm=float(self.moment_arm[j]),
                finger_spread=float(self.finger_spread[j]),
                fingertip=candidate.fingertip,
            ))
        manipulability = [r.manipulability for r in results]
        bounds = self.model.mesh.bounds
        obstacles = join_boxes(
            boxes_H1, object_box(bounds[0], bounds[1], X_H1O_m, self.config.avoidance.margin)
        )
        no_retreat = None  # the best candidate that passed every check but the retreat
        while True:  # rank, then the waypoint of the best; re-rank if it is unreachable
            ranking = rank_candidates(distance, manipulability, self._rankable(results))
            selected, q_best, q_waypoint, waypoint = ranking.selected, q_home, q_home, None
            approach = np.zeros((0, len(q_home)))
            q_retreat, retreat = q_home, 0.0
            if selected < 0:
                if no_retreat is None:
                    break
                # None has a retreat: the best of those without one, its first hand opening
                # where it is.
                best, waypoint, approach = no_retreat
                selected, best.feasible, best.reason = best.index, True, ""
                ranking = rank_candidates(distance, manipulability, self._rankable(results))
                q_best, q_waypoint, q_retreat = best.q, waypoint.q, best.q
                break
            best = results[selected]
            waypoint, approach = self._solve_approach(best)
            if not waypoint.converged:
                best.reason = f"approach waypoint: {waypoint.reason}"
            elif self._sweeps(obstacles, self._boxes_H2, q_home, waypoint.q):
                best.reason = ("the joint-space move to the waypoint sweeps the second hand "
                               "through the object or the first hand")
            elif self._object_meets_chest(X_H1O, q_home, waypoint.q, best.q):
                best.reason = ("the object meets the chest on the joint-space moves to the "
                               "handover or back home")
            elif (best.orientation_error > SAME_POSE_ORIENTATION_ERROR
                  and self._open_tips_strike(X_H1O, [waypoint.q, *approach, best.q])):
                best.reason = ("the open second hand's fingertips meet the object on the "
                               "approach from the waypoint")
            else:
                q_retreat, retreat = self._first_retreat(X_H1O, best.q, q_home)
                if retreat > 0.0:
                    q_best, q_waypoint = best.q, waypoint.q
                    break
                if no_retreat is None:
                    no_retreat = (best, waypoint, approach)
                best.reason = ("the open first hand finds no retreat off the object that keeps "
                               "its fingertips clear of it")
            best.feasible = False
        for r, score in zip(results, ranking.score, strict=True):
            r.score = float(score)
        order = ranking.order
        q_first_best, q_second_best = self.chain.arms_from_chain(q_best)
        q_first_waypoint, q_second_waypoint = self.chain.arms_from_chain(q_waypoint)
        q_second_approach = np.array(
            [self.chain.arms_from_chain(q)[1] for q in approach]).reshape(-1, 7)
        arm = 0.0
        if selected >= 0 and self.moment_arm[selected] > 0.0:
            arm = float(weight_arm[selected])
        return PoseSelection(
            selected=selected, order=[int(j) for j in order],
            seconds=time.perf_counter() - start, candidates=results,
            q_first=q_first_best, q_second=q_second_best,
            q_first_waypoint=q_first_waypoint, q_second_waypoint=q_second_waypoint,
            q_second_approach=q_second_approach if selected >= 0 else np.zeros((0, 7)),
            waypoint_position_error=waypoint.position_error if selected >= 0 else float("nan"),
            waypoint_orientation_error=(
                waypoint.orientation_error if selected >= 0 else float("nan")
            ),
            q_first_retreat=self.chain.arms_from_chain(q_retreat)[0], first_retreat=retreat,
            second_moment_arm=arm,
        )

    def _solve_approach(self, best: CandidateResult) -> tuple[IkSolution, np.ndarray]:
        """The waypoint of `best`, solved approach_path_steps steps back along the straight
        approach from best.q, each from the last (the arm's joints change continuously), and
        the chain configurations between waypoint and final pose, from the waypoint on."""
        steps = self.config.approach_path_steps
        poses = approach_path(best.X_H1Oj.GetAsMatrix4()[None],
                              best.X_H1Oj_approach.GetAsMatrix4()[None], steps + 1)[0]
        q, path = best.q, []
        for X in poses[-2::-1]:  # from next to the final pose back to the waypoint
            solution = self.chain.solve_waypoint(RigidTransform(X), q)
            if not solution.converged:
                return solution, np.zeros((0, len(q)))
            q = solution.q
            path.append(q)
        return solution, np.array(path[-2::-1]).reshape(-1, len(q))

    def _first_retreat(
        self, X_H1O: RigidTransform, q: np.ndarray, q_home: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """Chain coordinates with H1 backed off the object (the second arm at q's), and how far.

        Tried in order: straight back along -n by first_retreat times 1, 1.5 and 2, then
        back and sideways (-n +- f, -n +- t, normalised) by 1.5 and 2 times it. A retreat
        counts when the arm reaches it and the open first hand's fingertips pass at most
        avoidance.retreat_graze into the object on the way there (:meth:`_retreat_strikes`);
        the first from which the joint-space move of both arms to q_home keeps the open
        first hand's boxes off the object's (carried by the second hand) wins, else the
        first that counts. When none keeping H1's orientation counts, the same moves are
        tried for H1's origin alone, the hand free to turn (the little cup at its nominal
        pose: two first-arm joints on their limits); 0 when none counts at all.
        """
        d = HandDirections.of(self.first_hand)
        X_H1H2 = self.chain.X_H1H2(q)
        free = np.arange(len(q)) < 7
        X_H2O = X_H1H2.inverse() @ X_H1O
        bounds = self.model.mesh.bounds
        obstacle = object_box(
            bounds[0], bounds[1], X_H2O.GetAsMatrix4(), self.config.avoidance.margin)
        X_OH2 = X_H2O.inverse()
        q_end = q_home  # after the retreat both arms go home together (the check)
        tries = [(-d.n, k) for k in (1.0, 1.5, 2.0)] + [
            ((-d.n + side) / np.sqrt(2.0), k)
            for side in (d.f, -d.f, d.t, -d.t) for k in (1.5, 2.0)
        ]
        first_counting = (q, 0.0)
        for position_only in (False, True):
            for direction, factor in tries:
                distance = factor * self.config.first_retreat
                # H1' = H1 moved by distance * direction, so X_H1'H2 = Translation(-...) X_H1H2.
                target = RigidTransform(-distance * direction) @ X_H1H2
                q_retreat = self.chain.reach(target, q, free=free, position_only=position_only)
                if q_retreat is None or self._retreat_strikes(X_OH2, q, q_retreat):
                    continue
                if not self._sweeps(obstacle, self._boxes_H1_open, q_retreat, q_end,
                                    inverse=True):
                    return q_retreat, distance
                if first_counting[1] == 0.0:
                    first_counting = (q_retreat, distance)
            if first_counting[1] > 0.0:
                return first_counting
        return first_counting

    def _rankable(self, results: list[CandidateResult]) -> np.ndarray:
        """The feasible candidates the ranking chooses among: the fallback positions' ones
        (:attr:`.candidates.Position.fallback`) only when no other is feasible."""
        feasible = np.array([r.feasible for r in results])
        preferred = feasible & ~self._fallback
        return preferred if preferred.any() else feasible

    def _open_tips_strike(self, X_H1O: RigidTransform, path: list[np.ndarray]) -> bool:
        """Whether the open second hand's fingertip spheres meet the object at any of
        avoidance.approach_steps poses spaced evenly along the joint-space polyline `path`
        (chain configurations, waypoint first). Touching, not within avoidance.margin: the
        bottle's exact candidates held from below pass its open index fingertip 1 mm from
        it, and succeed."""
        steps = self.config.avoidance.approach_steps
        s = np.linspace(0.0, len(path) - 1, steps)
        k = np.minimum(s.astype(int), len(path) - 2)
        path = np.asarray(path)
        X_OH1 = X_H1O.inverse()
        return self._tips_strike(self._open_tips_H2, [
            X_OH1 @ self.chain.X_H1H2(q)
            for q in path[k] + (s - k)[:, None] * (path[k + 1] - path[k])
        ])

    def _retreat_strikes(self, X_OH2: RigidTransform, q: np.ndarray, q_retreat: np.ndarray) -> bool:
        """Whether the open first hand's fingertip spheres pass more than
        avoidance.retreat_graze into the object, held still by the second hand (X_OH2), on
        the joint-space line from q to q_retreat (the RETRACT move;
        avoidance.joint_path_steps poses, the start excluded). A retreat turning the hand
        swept the open thumb 11 mm into the little cup and knocked it out of the second
        hand's pinch."""
        avoid = self.config.avoidance
        return self._tips_strike(self._open_tips_H1, [
            X_OH2 @ self.chain.X_H1H2(q + s * (q_retreat - q)).inverse()
            for s in np.linspace(0.0, 1.0, avoid.joint_path_steps + 1)[1:]
        ], graze=avoid.retreat_graze)

    def _tips_strike(self, tips_H: np.ndarray, X_OH: list[RigidTransform],
                     graze: float = 0.0) -> bool:
        """Whether fingertip spheres centred at tips_H (in a hand frame H) pass more than
        `graze` (m) into the object at any of the hand's poses X_OH."""
        tips_O = np.array([tips_H @ X.rotation().matrix().T + X.translation() for X in X_OH])
        clearance = self._distance(tips_O) - self.config.hand.fingertip_radius
        return bool((clearance < -graze).any())

    def _sweeps(
        self, obstacles: Boxes, moving: Boxes, q_start: np.ndarray, q_end: np.ndarray,
        inverse: bool = False,
    ) -> bool:
        """Whether the boxes `moving` meet `obstacles` on the joint-space line from q_start to
        q_end (the end itself excluded). moving: the second hand's boxes, obstacles in H1; or
        with `inverse`, the first hand's, obstacles in H2."""
        steps = self.config.avoidance.joint_path_steps
        path = np.array([
            self.chain.X_H1H2(q_start + s * (q_end - q_start)).GetAsMatrix4()
            for s in np.linspace(0.0, 1.0, steps, endpoint=False)
        ])
        if inverse:
            path = np.linalg.inv(path)
        return bool(hands_collide(obstacles, moving, path).any())

    def _object_meets_chest(
        self, X_H1O: RigidTransform, q_home: np.ndarray, q_waypoint: np.ndarray,
        q_final: np.ndarray,
    ) -> bool:
        """Whether the object's box meets the chest's on the supervisor's joint-space lines:
        home to the waypoint and on to q_final in the first hand, then (the check) back home
        in the second hand. The pose selection's avoidance checks only the hands."""
        steps = self.config.avoidance.joint_path_steps
        X_H2O = (self.chain.X_H1H2(q_final).inverse() @ X_H1O).GetAsMatrix4()
        poses = [
            self.chain.X_WH(q_a + s * (q_b - q_a))[hand].GetAsMatrix4() @ X_HO
            for q_a, q_b, hand, X_HO in (
                (q_home, q_waypoint, 0, X_H1O.GetAsMatrix4()),
                (q_waypoint, q_final, 0, X_H1O.GetAsMatrix4()),
                (q_final, q_home, 1, X_H2O),
            )
            for s in np.linspace(0.0, 1.0, steps)
        ]
        bounds = self.model.mesh.bounds
        box_O = object_box(bounds[0], bounds[1], np.eye(4), self.config.avoidance.margin)
        return bool(hands_collide(self.chain.chest_box, box_O, np.array(poses)).any())

    def gravity_moment_arm(self, j: int, q_postures: list[np.ndarray]) -> float:
        """Largest moment arm [m] of the object's weight about candidate j's pinch axis over
        the chain postures `q_postures`: |((c - p_thumb) x g_hat) . axis| in the world, with
        the object held by the second hand as it is at X_H1Oj."""
        X_H2O = RigidTransform(self._X_OOj[j]).inverse()
        tips_H2 = fingertip_points(self.config.hand, self.second_hand, self.second_proximal[j],
                                   self.config.avoidance.second_distal)
        down = np.array([0.0, 0.0, -1.0])
        arms = []
        for q in q_postures:
            _, X_WH2 = self.chain.X_WH(q)
            tips = X_WH2.multiply(tips_H2.T).T
            com = (X_WH2 @ X_H2O).multiply(self.model.center_of_mass)
            arms.append(abs(np.cross(com - tips[0], down) @ pinch_axis(tips)))
        return float(max(arms))

    def _second_touching_angles(self, X_OH2: RigidTransform) -> np.ndarray | None:
        """placement.touching_angles of the second hand on a scene built once (None: no reach)."""
        import open3d as o3d

        if self._scene is None:
            self._scene = o3d.t.geometry.RaycastingScene()
            self._scene.add_triangles(
                o3d.core.Tensor(self.model.mesh.vertices, dtype=o3d.core.float32),
                o3d.core.Tensor(self.model.mesh.faces, dtype=o3d.core.uint32),
            )
            hand = self.config.hand
            angles = np.linspace(hand.joint_lower, hand.joint_upper, TOUCH_SAMPLES)
            self._touch_angles = angles
            self._touch_centers_H = np.concatenate([
                fingertip_centers(
                    hand, self.second_hand, finger, angles, self.config.avoidance.second_distal
                ) for finger in FINGERS
            ])
        # Coarse pass on every TOUCH_STRIDE-th angle, then the fine angles before the
        # first coarse reach (the first fine reach of a finger is in that bracket unless
        # an earlier reach interval is shorter than the stride, 50 mrad: a graze).
        R, p = X_OH2.rotation().matrix(), X_OH2.translation()
        radius = self.config.hand.fingertip_radius - CONTACT_DEPTH
        centers = self._touch_centers_H.reshape(3, TOUCH_SAMPLES, 3)
        coarse = np.arange(0, TOUCH_SAMPLES, TOUCH_STRIDE)
        reach = self._distance(centers[:, coarse] @ R.T + p) <= radius
        if not reach.any(axis=1).all():  # a grazing reach may hide between coarse angles
            full = self._distance(centers @ R.T + p) <= radius
            if not full.any(axis=1).all():
                return None
            return self._touch_angles[np.argmax(full, axis=1)]
        first = coarse[np.argmax(reach, axis=1)]
        start = np.maximum(first - TOUCH_STRIDE + 1, 0)
        fine = start[:, None] + np.arange(TOUCH_STRIDE)[None]  # (3, stride), ends at first
        fine = np.minimum(fine, first[:, None])
        points = np.take_along_axis(centers, fine[..., None], axis=1)
        reach_fine = self._distance(points @ R.T + p) <= radius
        return self._touch_angles[np.take_along_axis(
            fine, np.argmax(reach_fine, axis=1)[:, None], axis=1)[:, 0]]

    def _distance(self, points_O: np.ndarray) -> np.ndarray:
        import open3d as o3d

        shape = points_O.shape[:-1]
        query = o3d.core.Tensor(points_O.reshape(-1, 3), dtype=o3d.core.float32)
        return self._scene.compute_signed_distance(query).numpy().reshape(shape)

    def _closed_hand_check(self, X_H1O: RigidTransform, boxes_H1, q: np.ndarray) -> str:
        """Why the second hand, closed at the IK pose q, fails ('' when it grasps).

        q_j* meets the position of X_H1Oj within epsilon but only minimises the
        orientation error, so the fingers are checked again where the hand is.
        """
        X_H1H2 = self.chain.X_H1H2(q)
        avoid = self.config.avoidance
        proximal = self._second_touching_angles(X_H1O.inverse() @ X_H1H2)
        if proximal is None:
            return "a finger of the second hand cannot reach the object at the IK pose"
        boxes = hand_boxes(
            self.config.hand, self.second_hand, proximal, np.full(3, avoid.second_distal),
            avoid.margin,
        )
        if hands_collide(boxes_H1, boxes, X_H1H2.GetAsMatrix4()[None])[0]:
            return "the closed second hand meets the first hand at the IK pose"
        return ""


def _worker_main(connection, first_hand: str, ik: IkConfig) -> None:
    chain = TwoArmChain(first_hand, ik)
    connection.send("ready")
    while True:
        message = connection.recv()
        if message is None:
            return
        targets, q_start = message
        connection.send([chain.solve(RigidTransform(X), q_start) for X in targets])


class _SolverWorker:
    """A second process with its own TwoArmChain, solving half of the candidates."""

    def __init__(self, first_hand: str, ik: IkConfig):
        import multiprocessing
        import weakref

        context = multiprocessing.get_context("spawn")
        self._connection, child = context.Pipe()
        self._process = context.Process(
            target=_worker_main, args=(child, first_hand, ik), daemon=True
        )
        self._process.start()
        child.close()
        if self._connection.recv() != "ready":  # wait for its chain: steady select() timing
            raise RuntimeError("pose selection worker failed to start")
        weakref.finalize(self, _SolverWorker._stop, self._connection, self._process)

    @staticmethod
    def _stop(connection, process) -> None:
        try:
            connection.send(None)
        except (BrokenPipeError, OSError):
            pass
        process.join(timeout=5)

    def send(self, X_H1Oj: np.ndarray, q_start: np.ndarray) -> None:
        """Start Eq. 9 for these candidate frames (K, 4, 4) from q_start in the worker."""
        self._connection.send((np.asarray(X_H1Oj), np.asarray(q_start, float)))

    def receive(self) -> list:
        """The worker's IkSolution list for the last :meth:`send`."""
        return self._connection.recv()


class PoseSelector(LeafSystem):
    """LeafSystem around :class:`PoseSelectionEngine` (ports in the module docstring)."""

    def __init__(self, engine: PoseSelectionEngine):
        super().__init__()
        self._engine = engine
        self._X_H1O = self.DeclareAbstractInputPort("X_H1O", AbstractValue.Make(RigidTransform()))
        self._q_arms = self.DeclareVectorInputPort("q_arms", 14)
        empty = PoseSelection(-1, [], 0.0, [], np.zeros(7), np.zeros(7))
        self._cache = self.DeclareCacheEntry(
            description="selection",
            value_producer=ValueProducer(
                allocate=AbstractValue.Make(empty).Clone, calc=self._calc_selection
            ),
            prerequisites_of_calc={
                self.input_port_ticket(self._X_H1O.get_index()),
                self.input_port_ticket(self._q_arms.get_index()),
            },
        )
        self.DeclareVectorOutputPort("selected", 1, self._calc_selected)
        self.DeclareVectorOutputPort("q_first", 7, lambda c, o: o.SetFromVector(
            self._selection(c).q_first))
        self.DeclareVectorOutputPort("q_second", 7, lambda c, o: o.SetFromVector(
            self._selection(c).q_second))
        self.DeclareVectorOutputPort("q_first_waypoint", 7, lambda c, o: o.SetFromVector(
            self._selection(c).q_first_waypoint))
        self.DeclareVectorOutputPort("q_second_waypoint", 7, lambda c, o: o.SetFromVector(
            self._selection(c).q_second_waypoint))
        self.DeclareVectorOutputPort("q_first_retreat", 7, lambda c, o: o.SetFromVector(
            self._selection(c).q_first_retreat))
        self.DeclareAbstractOutputPort(
            "X_H1H2", lambda: AbstractValue.Make(RigidTransform()),
            lambda c, o: o.set_value(self._selected_pose(c, approach=False)),
        )
        self.DeclareAbstractOutputPort(
            "X_H1H2_approach", lambda: AbstractValue.Make(RigidTransform()),
            lambda c, o: o.set_value(self._selected_pose(c, approach=True)),
        )
        self.DeclareAbstractOutputPort(
            "selection", lambda: AbstractValue.Make(empty),
            lambda c, o: o.set_value(self._selection(c)),
        )

    def _calc_selection(self, context: Context, value: AbstractValue) -> None:
        q = self._q_arms.Eval(context)
        value.set_value(self._engine.select(self._X_H1O.Eval(context), q[:7], q[7:]))

    def _selection(self, context: Context) -> PoseSelection:
        return self._cache.Eval(context)

    def _calc_selected(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, self._selection(context).selected)

    def _selected_pose(self, context: Context, approach: bool) -> RigidTransform:
        selection = self._selection(context)
        if selection.selected < 0:
            return RigidTransform()
        best = selection.candidates[selection.selected]
        return best.X_H1Oj_approach if approach else best.X_H1Oj
