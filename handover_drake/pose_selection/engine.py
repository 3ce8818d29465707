"""The pose selection engine (Sec. 3.4): every candidate ranked for one in-hand object pose.

:meth:`PoseSelectionEngine.select` runs, for an estimated in-hand object pose X_H1O and the
current arm postures, these steps:
1. :meth:`~PoseSelectionEngine._frames`: the candidate frames X_H1Oj = X_H1O X_OOj
   (X_OOj = the candidate X_OH2) and their approach frames;
2. :meth:`~PoseSelectionEngine._avoid`: finger avoidance on the final and approach poses
   (:mod:`.avoidance`);
3. :meth:`~PoseSelectionEngine._evaluate`: Eq. 9 by Ipopt for every candidate that is not
   rejected (:mod:`.ik`, their Newton pre-solves stepped together, half of them in a
   :class:`.worker.SolverWorker` with workers 2), then the closed second hand at the IK
   pose and the weight's moment about its pinch (a set above ipopt_every_up_to: the
   screen and pre-solve of :class:`_LazyIk` instead, Ipopt on the best few);
4. :meth:`~PoseSelectionEngine._choose`: the distance (Eq. 10) and manipulability (Eq. 11)
   ranking, with config.hold_ranking also the pinch's hold (the centre of mass's distance
   from the second hand's pinch axis, :mod:`.ranking`), then for the best candidate the
   approach waypoint (Sec. 3.5: Eq. 9 for X_H1Oj_approach with the first arm held at
   q_first*, warm-started from q_j*, :meth:`.ik.TwoArmChain.solve_waypoint`, so that only
   the second arm moves between waypoint and final pose) and the first hand's retreat. A
   best candidate whose waypoint fails, whose moves to the waypoint sweep the hand through
   the object or the first hand, carry the object into the chest or, for an IK pose off the
   candidate's orientation (Eq. 9 minimises that error, it does not bound it), strike the
   object with the open second hand's fingertips on the approach, becomes infeasible and the
   ranking is redone without it. Before any Ipopt solve of a best, the waypoint screen
   (:meth:`~PoseSelectionEngine._waypoint_screen`, the best and the next few together) runs
   the Newton pre-solve on its approach poses: a best whose second hand cannot even be
   placed at one of them is set aside, and Ipopt tries the set-aside ones only when no other
   candidate is left.
The first hand's retreat (ours) is the first arm's joints that back H1 off the object,
straight back along its palm normal or back and sideways, the second arm held at q_j*, found
by the pre-solve's Newton steps (:meth:`.ik.TwoArmChain.reach_many`), such that the open first
hand's fingertips stay off the object on the way there and its boxes stay off the object's
box while both arms then move home, the second carrying the object. After the release the
open first hand leaves the object that way instead of sweeping its fingers through it. A
candidate without such a retreat is passed over for the next; when none has one, the best of
them is selected and its first hand opens where it is.

Finger avoidance rejects a candidate when the second hand, open, meets the first hand on the
straight approach from the waypoint or at the final pose, or, closed at its touching angles
(precomputed per candidate from X_OH2 alone), meets it at the final pose; a candidate none of
whose fingers can reach the object is rejected too.

The engine takes any :class:`.candidates.CandidateSet` (by default the object's candidate
file), so candidates from another source enter through the same argument.
"""

import dataclasses
import time

import numpy as np
from pydrake.math import RigidTransform

from handover_drake.grasp.wiring import automatic_grip_strength
from handover_drake.objects import ObjectModel
from handover_drake.pose_selection.avoidance import (
    Boxes,
    approach_path,
    hand_boxes,
    hands_collide,
    join_boxes,
    object_box,
    stack_boxes,
)
from handover_drake.pose_selection.candidates import (
    CandidateSet,
    approach_pose,
    candidates_for,
    is_registered,
)
from handover_drake.pose_selection.config import PoseSelectionConfig
from handover_drake.pose_selection.holding import (
    contact_friction,
    holdable_moment,
    palm_levers,
    strongest_grip,
)
from handover_drake.pose_selection.ik import (
    CHAIN_DOF,
    IkSolution,
    TwoArmChain,
    orientation_error,
)
from handover_drake.pose_selection.ranking import Ranking, rank_candidates
from handover_drake.pose_selection.results import CandidateResult, PoseSelection
from handover_drake.pose_selection.synthesis import second_hand_candidates
from handover_drake.pose_selection.worker import SolverWorker
from handover_drake.station.config import GRAVITY
from handover_drake.station.hands import FINGERS, HandDirections
from handover_drake.station.mesh_queries import MeshQueries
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
# Candidates whose approach the waypoint screen pre-solves together once the best needs it:
# the next bests after a dropped one are then screened already.
WAYPOINT_SCREEN_BATCH = 8


@dataclasses.dataclass(frozen=True)
class _Frames:
    """The candidate frames in H1 for one X_H1O: X_H1Oj, X_H1Oj_approach (K, 4, 4), and
    each final frame's distance from H1's origin (m, Eq. 10)."""

    X_H1Oj: np.ndarray
    X_H1Oj_approach: np.ndarray
    distance: np.ndarray


@dataclasses.dataclass(frozen=True)
class _Choice:
    """The outcome of the ranking loop: the ranking, the selected index (-1: none), the chain
    configurations at the final pose, the waypoint and on the approach between them, and the
    first hand's retreat (chain configuration, m)."""

    ranking: Ranking
    selected: int
    q_best: np.ndarray
    q_waypoint: np.ndarray
    waypoint: IkSolution | None
    approach: np.ndarray
    q_retreat: np.ndarray
    retreat: float


def candidate_source(config: PoseSelectionConfig, model: ObjectModel) -> str:
    """config.candidates, its default resolved: paper for a registered object, synth for a
    user's object YAML file."""
    return config.candidates or ("paper" if is_registered(model) else "synth")


class PoseSelectionEngine:
    """Candidates, chain and avoidance boxes of one object and first hand, reused per call.

    `candidates` may be any CandidateSet for the second hand; None takes config.candidates'
    source: the object's file (paper) or the synthesized set (synth,
    :func:`.synthesis.second_hand_candidates`: every grasp synthesized, because each
    :meth:`select` screens the first hand where the estimate puts the object, and a
    symmetric object's estimate may be any of its images, or the object may have moved).
    """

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
        if candidates is None and candidate_source(self.config, model) == "synth":
            candidates = second_hand_candidates(model, first_hand, self.config.hand,
                                                self.config.avoidance)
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
            SolverWorker(first_hand, self.config.ik) if self.config.workers > 1 else None
        )
        # The second hand closed on the object: touching angles depend on X_OH2 only.
        self._queries: MeshQueries | None = None
        self.second_proximal = np.full((len(X_OOj), 3), np.nan)
        self.moment_arm = np.full(len(X_OOj), np.nan)
        self.com_distance = np.full(len(X_OOj), np.nan)
        self.finger_spread = np.full(len(X_OOj), np.nan)
        self._boxes_H2_closed: list = []
        self._tips_H2 = np.full((len(X_OOj), 3, 3), np.nan)
        for j, X in enumerate(X_OOj):
            proximal = self._second_touching_angles(RigidTransform(X))
            if proximal is None:
                self._boxes_H2_closed.append(None)
                continue
            self.second_proximal[j] = proximal
            self._tips_H2[j] = fingertip_points(self.config.hand, self.second_hand, proximal,
                                                avoid.second_distal)
            self.moment_arm[j], self.finger_spread[j] = pinch_geometry(
                self.config.hand, self.second_hand, proximal, avoid.second_distal,
                RigidTransform(X).inverse().multiply(model.center_of_mass),
            )
            self.com_distance[j] = self.moment_arm[j]
            if not self.candidates.candidates[j].fingertip:
                self.moment_arm[j] = 0.0  # the palm, behind the object, takes its moment
            self._boxes_H2_closed.append(hand_boxes(
                self.config.hand, self.second_hand, self.second_proximal[j],
                np.full(3, avoid.second_distal), avoid.margin,
            ))
        self.moment_limit = self._holdable_moments()

    def _holdable_moments(self) -> np.ndarray:
        """Each candidate's weight-moment limit [N m]: :func:`.holding.holdable_moment` at the
        grip the handover asks of the second hand for it (automatic_grip_strength, at most
        :func:`.holding.strongest_grip`), with the palm's lever for a palm grasp
        (:func:`.holding.palm_levers`); nan where no finger reaches. (N,)."""
        spec, hand = self.model.spec, self.config.hand
        hull = self.model.mesh.convex_hull
        palm = ~np.array([c.fingertip for c in self.candidates.candidates], bool)
        levers = np.zeros(len(palm))
        if palm.any():
            levers[palm] = palm_levers(hull.vertices, hull.faces, self._X_OOj[palm], hand,
                                       self.second_hand)
        friction, most = contact_friction(spec.friction), strongest_grip(hand)
        limits = np.full(len(palm), np.nan)
        for j in np.flatnonzero(np.isfinite(self.finger_spread)):
            grip = min(automatic_grip_strength(
                self.model, "second", self.moment_arm[j], self.finger_spread[j]), most)
            limits[j] = holdable_moment(spec.mass, friction, grip, self.finger_spread[j],
                                        levers[j], hand)
        return limits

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
        """Rank all candidates for the object at X_H1O, arms at q_first, q_second (iKin order);
        the first hand's fingers at `first_proximal` (rad) or touching the object."""
        start = time.perf_counter()
        frames = self._frames(X_H1O)
        boxes_H1 = self.first_hand_boxes(X_H1O, first_proximal)
        collide, reaches = self._avoid(frames, boxes_H1)
        q_home = self.chain.chain_from_arms(q_first, q_second)
        if len(self.candidates.candidates) > self.config.ipopt_every_up_to:
            lazy = _LazyIk(self, X_H1O, frames, boxes_H1, collide, reaches, q_home)
            choice = self._choose(X_H1O, boxes_H1, lazy.results, frames.distance, q_home, lazy)
            return self._selection(choice, lazy.results, lazy.weight_arm,
                                   time.perf_counter() - start)
        to_solve = (~collide & reaches) | self.config.solve_rejected
        solutions = self._solve_from_home(frames.X_H1Oj, to_solve, q_home)
        results, weight_arm = self._evaluate(
            X_H1O, frames, boxes_H1, collide, reaches, to_solve, solutions, q_home)
        choice = self._choose(X_H1O, boxes_H1, results, frames.distance, q_home)
        return self._selection(choice, results, weight_arm, time.perf_counter() - start)

    def first_hand_clear(self, X_H1O: RigidTransform,
                         first_proximal: np.ndarray | None = None) -> np.ndarray:
        """Which candidates pass step 2 for the object at X_H1O, the first hand's fingers at
        `first_proximal` (rad) or touching it: the second hand keeps off the first (open on
        the approach and at the final pose, closed at the final pose) and each of its
        fingers reaches the object. (N,) bool."""
        collide, reaches = self._avoid(self._frames(X_H1O),
                                       self.first_hand_boxes(X_H1O, first_proximal))
        return ~collide & reaches

    def home_moments(self, q_home: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The weight's moment (N m) about each candidate's pinch axis with the second arm at
        q_home carrying the object (:meth:`home_moment_arms`), and whether it exceeds the
        candidate's :attr:`moment_limit` (False where no finger reaches): (N,), (N,) bool.
        The moment at home does not depend on the first hand's grasp."""
        moment = self.model.spec.mass * GRAVITY * self.home_moment_arms(q_home)
        return moment, moment > self.moment_limit

    def home_moment_arms(self, q_home: np.ndarray) -> np.ndarray:
        """The weight's moment arm (m) about each candidate's pinch axis with the second arm at
        q_home carrying the object (the home term of :meth:`gravity_moment_arm`, vectorized
        over the candidates; nan where no finger reaches): (N,)."""
        _, X_WH2 = self.chain.X_WH(q_home)
        R, p = X_WH2.rotation().matrix(), X_WH2.translation()
        tips_W = self._tips_H2 @ R.T + p  # (N, 3, 3)
        X_H2O = np.linalg.inv(self._X_OOj)
        com_W = (X_H2O[:, :3, :3] @ self.model.center_of_mass + X_H2O[:, :3, 3]) @ R.T + p
        axis = 0.5 * (tips_W[:, 1] + tips_W[:, 2]) - tips_W[:, 0]
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        down = np.array([0.0, 0.0, -1.0])
        return np.abs(np.einsum("ni,ni->n", np.cross(com_W - tips_W[:, 0], down), axis))

    def _frames(self, X_H1O: RigidTransform) -> _Frames:
        """Step 1: every candidate's final and approach frames in H1."""
        X_H1O_m = X_H1O.GetAsMatrix4()
        X_H1Oj = X_H1O_m @ self._X_OOj
        return _Frames(X_H1Oj, X_H1O_m @ self._X_OOj_approach,
                       np.linalg.norm(X_H1Oj[:, :3, 3], axis=1))

    def _avoid(self, frames: _Frames, boxes_H1: Boxes) -> tuple[np.ndarray, np.ndarray]:
        """Step 2: which candidates' second hand meets the first hand (open on the approach
        or at the final pose, closed at the final pose), and which reach the object."""
        path = approach_path(
            frames.X_H1Oj, frames.X_H1Oj_approach, self.config.avoidance.approach_steps)
        collide = hands_collide(boxes_H1, self._boxes_H2, path).any(axis=1)
        reaches = np.array([b is not None for b in self._boxes_H2_closed])
        check = np.flatnonzero(reaches & ~collide)
        if len(check):
            closed = stack_boxes([self._boxes_H2_closed[j] for j in check])
            collide[check] = hands_collide(boxes_H1, closed, frames.X_H1Oj[check])
        return collide, reaches

    def _solve_from_home(
        self, X_H1Oj: np.ndarray, to_solve: np.ndarray, q_home: np.ndarray
    ) -> dict[int, IkSolution]:
        """Eq. 9 from q_home for the candidates to solve, with ik.warm_start "home" (else
        none here: :meth:`_evaluate` solves them in turn): every other one in the worker when
        there is one, the rest here, their pre-solves stepped together
        (:meth:`.ik.TwoArmChain.solve_many`)."""
        solutions: dict[int, IkSolution] = {}
        if self.config.ik.warm_start != "home":
            return solutions
        indices = np.flatnonzero(to_solve)
        local, remote = indices, []
        if self._pool is not None:
            local, remote = indices[0::2], [int(j) for j in indices[1::2]]
        if remote:
            self._pool.send(X_H1Oj[remote], q_home)
        try:
            if len(local):
                solutions.update(zip(local.tolist(), self.chain.solve_many(X_H1Oj[local], q_home),
                                     strict=True))
        finally:
            if remote:
                solutions.update(zip(remote, self._pool.receive(), strict=True))
        return solutions

    def _evaluate(
        self, X_H1O: RigidTransform, frames: _Frames, boxes_H1: Boxes, collide: np.ndarray,
        reaches: np.ndarray, to_solve: np.ndarray, solutions: dict[int, IkSolution],
        q_home: np.ndarray,
    ) -> tuple[list[CandidateResult], np.ndarray]:
        """Step 3: each candidate's Eq. 9 solution, feasibility and reason, in candidate order
        (solved here unless in `solutions`, warm-started as ik.warm_start says), and the
        weight's moment arm of the feasible ones (m, nan for the others)."""
        results = []
        weight_arm = np.full(len(self.candidates.candidates), np.nan)
        q_start = q_home
        for j, candidate in enumerate(self.candidates.candidates):
            X_target = RigidTransform(frames.X_H1Oj[j])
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
                too_heavy = self._moment_reason(j, weight_arm[j])
                if too_heavy:
                    feasible, reason = False, too_heavy
            results.append(CandidateResult(
                index=j, name=candidate.name, feasible=feasible, reason=reason, solved=solved,
                position_error=position_error, orientation_error=rotation_error,
                distance=float(frames.distance[j]), manipulability=self.chain.manipulability(q),
                score=-1.0, q=q, X_H1Oj=X_target,
                X_H1Oj_approach=RigidTransform(frames.X_H1Oj_approach[j]),
                moment_arm=float(self.moment_arm[j]),
                finger_spread=float(self.finger_spread[j]),
                fingertip=candidate.fingertip,
            ))
        return results, weight_arm

    def _moment_reason(self, j: int, weight_arm: float) -> str:
        """Why the weight's moment (N m) at this arm (m) about candidate j's pinch axis is more
        than its grip holds (:attr:`moment_limit`); '' when it is not."""
        moment = self.model.spec.mass * GRAVITY * weight_arm
        limit = self.moment_limit[j]
        if moment <= limit:
            return ""
        return (f"the weight's moment about the second hand's pinch axis, {moment:.3f} N m, "
                f"exceeds the {limit:.3f} N m its grip holds")

    def _choose(
        self, X_H1O: RigidTransform, boxes_H1: Boxes, results: list[CandidateResult],
        distance: np.ndarray, q_home: np.ndarray, lazy: "_LazyIk | None" = None,
    ) -> _Choice:
        """Step 4: rank, then give the best its waypoint and retreat; a best candidate that
        fails :meth:`_approach_problem` becomes infeasible and the ranking is redone. With
        `lazy`, the best is first confirmed by Ipopt (re-ranked when that changes it), and
        when none is left the candidates the pre-solve did not reach are solved and ranked."""
        manipulability = [r.manipulability for r in results]
        bounds = self.model.mesh.bounds
        obstacles = join_boxes(boxes_H1, object_box(
            bounds[0], bounds[1], X_H1O.GetAsMatrix4(), self.config.avoidance.margin))
        no_retreat = None  # the best candidate that passed every check but the retreat
        # The waypoint screen's verdicts by candidate, and the bests it set aside, whose
        # waypoints Ipopt solves only when no other candidate is left.
        screened: dict[int, bool] = {}
        set_aside: list[CandidateResult] = []
        while True:
            ranking = self._rank(distance, manipulability, results)
            if ranking.selected < 0 and set_aside:  # Ipopt solves each of their steps
                for r in set_aside:
                    r.feasible, r.reason = True, ""
                    screened[r.index] = True
                set_aside = []
                continue
            if ranking.selected < 0 and lazy is not None and lazy.solve_deferred():
                manipulability = [r.manipulability for r in results]
                continue
            if ranking.selected >= 0 and ranking.selected not in screened:
                # The best and the next unscreened ones in the ranking, screened together.
                bests = [results[j] for j in ranking.order
                         if ranking.score[j] >= 0 and j not in screened][:WAYPOINT_SCREEN_BATCH]
                screened.update(zip([b.index for b in bests], self._waypoint_screen(bests),
                                    strict=True))
            if ranking.selected >= 0 and not screened[ranking.selected]:
                best = results[ranking.selected]
                best.feasible, best.reason = False, (
                    "approach waypoint: not reached by the Newton pre-solve; Ipopt solves "
                    "it only when no other candidate is left")
                set_aside.append(best)
                continue
            if ranking.selected >= 0 and lazy is not None and not lazy.confirm(
                    ranking.selected):
                manipulability = [r.manipulability for r in results]
                continue
            if ranking.selected < 0:
                if no_retreat is None:
                    return _Choice(ranking, -1, q_home, q_home, None,
                                   np.zeros((0, len(q_home))), q_home, 0.0)
                # None has a retreat: the best of those without one, its first hand opening
                # where it is.
                best, waypoint, approach = no_retreat
                best.feasible, best.reason = True, ""
                ranking = self._rank(distance, manipulability, results)
                return _Choice(ranking, best.index, best.q, waypoint.q, waypoint, approach,
                               best.q, 0.0)
            best = results[ranking.selected]
            waypoint, approach = self._solve_approach(best)
            problem = self._approach_problem(X_H1O, obstacles, best, waypoint, approach, q_home)
            if problem:
                best.reason = problem
            else:
                q_retreat, retreat = self._first_retreat(X_H1O, best.q, q_home)
                if retreat > 0.0:
                    return _Choice(ranking, ranking.selected, best.q, waypoint.q, waypoint,
                                   approach, q_retreat, retreat)
                if no_retreat is None:
                    no_retreat = (best, waypoint, approach)
                best.reason = ("the open first hand finds no retreat off the object that keeps "
                               "its fingertips clear of it")
            best.feasible = False

    def _approach_problem(
        self, X_H1O: RigidTransform, obstacles: Boxes, best: CandidateResult,
        waypoint: IkSolution, approach: np.ndarray, q_home: np.ndarray,
    ) -> str:
        """Why the moves to `best` fail ('' when they do not): the waypoint unsolved, the
        second hand swept through the object or the first hand (`obstacles`, in H1), the
        object carried into the chest, or the open second hand's fingertips meeting the
        object on the approach of an IK pose off the candidate's orientation."""
        if not waypoint.converged:
            return f"approach waypoint: {waypoint.reason}"
        if self._sweeps(obstacles, self._boxes_H2, q_home, waypoint.q):
            return ("the joint-space move to the waypoint sweeps the second hand "
                    "through the object or the first hand")
        if self._object_meets_chest(X_H1O, q_home, waypoint.q, best.q):
            return ("the object meets the chest on the joint-space moves to the "
                    "handover or back home")
        if (best.orientation_error > SAME_POSE_ORIENTATION_ERROR
                and self._open_tips_strike(X_H1O, [waypoint.q, *approach, best.q])):
            return ("the open second hand's fingertips meet the object on the "
                    "approach from the waypoint")
        return ""

    def _selection(
        self, choice: _Choice, results: list[CandidateResult], weight_arm: np.ndarray,
        seconds: float,
    ) -> PoseSelection:
        """The PoseSelection of a choice: scores on the results, arms in iKin order."""
        for r, score in zip(results, choice.ranking.score, strict=True):
            r.score = float(score)
        selected = choice.selected
        q_first_best, q_second_best = self.chain.arms_from_chain(choice.q_best)
        q_first_waypoint, q_second_waypoint = self.chain.arms_from_chain(choice.q_waypoint)
        q_second_approach = np.array(
            [self.chain.arms_from_chain(q)[1] for q in choice.approach]).reshape(-1, 7)
        arm = 0.0
        if selected >= 0 and self.moment_arm[selected] > 0.0:
            arm = float(weight_arm[selected])
        waypoint = choice.waypoint
        return PoseSelection(
            selected=selected, order=[int(j) for j in choice.ranking.order],
            seconds=seconds, candidates=results,
            q_first=q_first_best, q_second=q_second_best,
            q_first_waypoint=q_first_waypoint, q_second_waypoint=q_second_waypoint,
            q_second_approach=q_second_approach if selected >= 0 else np.zeros((0, 7)),
            waypoint_position_error=waypoint.position_error if selected >= 0 else float("nan"),
            waypoint_orientation_error=(
                waypoint.orientation_error if selected >= 0 else float("nan")
            ),
            q_first_retreat=self.chain.arms_from_chain(choice.q_retreat)[0],
            first_retreat=choice.retreat,
            second_moment_arm=arm,
        )

    def _approach_poses(self, best: CandidateResult) -> np.ndarray:
        """The approach_path_steps poses X_H1H2 of `best`'s straight approach back from the
        final pose (next to it first) to the waypoint (last): (steps, 4, 4)."""
        steps = self.config.approach_path_steps
        return approach_path(best.X_H1Oj.GetAsMatrix4()[None],
                             best.X_H1Oj_approach.GetAsMatrix4()[None], steps + 1)[0, -2::-1]

    def _waypoint_screen(self, bests: list[CandidateResult]) -> np.ndarray:
        """The waypoint screen: whether the Newton pre-solve places each candidate's second
        hand at every one of its approach poses (:meth:`_approach_poses`, H2's position
        alone: Eq. 9's constraint, its cost left to Ipopt), each from the last and from its
        q, the first arm held, all `bests` stepped together. Ipopt could meet the constraint
        where Newton's steps on the position alone cannot only by chance, so a candidate
        that fails here is dropped for a few Newton steps instead of up to
        waypoint_max_iter Ipopt iterations."""
        free = np.arange(CHAIN_DOF) >= 7
        poses = np.array([self._approach_poses(b) for b in bests])  # (K, steps, 4, 4)
        q = np.array([b.q for b in bests])
        placed = np.ones(len(bests), bool)
        for k in range(poses.shape[1]):
            idx = np.flatnonzero(placed)
            q_k, reached = self.chain.reach_many(poses[idx, k], q[idx], free, "H2")
            q[idx] = q_k
            placed[idx[~reached]] = False
        return placed

    def _solve_approach(self, best: CandidateResult) -> tuple[IkSolution, np.ndarray]:
        """The waypoint of `best`, solved approach_path_steps steps back along the straight
        approach from best.q, each from the last (the arm's joints change continuously), and
        the chain configurations between waypoint and final pose, from the waypoint on."""
        q, path = best.q, []
        for X in self._approach_poses(best):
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
        tried for H1's origin alone, the hand free to turn (an arm with joints on their
        limits may back off only so); 0 when none counts at all.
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
        distances = [factor * self.config.first_retreat for _, factor in tries]
        # H1' = H1 moved by distance * direction, so X_H1'H2 = Translation(-...) X_H1H2.
        targets = np.array([
            (RigidTransform(-distance * direction) @ X_H1H2).GetAsMatrix4()
            for (direction, _), distance in zip(tries, distances, strict=True)
        ])
        for position_of in ("", "H1"):
            # The first try alone (it usually counts), then the others' pre-solves together.
            for batch in (slice(0, 1), slice(1, None)):
                q_tries, reached = self.chain.reach_many(targets[batch], q, free, position_of)
                for q_retreat, ok, distance in zip(q_tries, reached, distances[batch],
                                                   strict=True):
                    if not ok or self._retreat_strikes(X_OH2, q, q_retreat):
                        continue
                    if not self._sweeps(obstacle, self._boxes_H1_open, q_retreat, q_end,
                                        inverse=True):
                        return q_retreat, distance
                    if first_counting[1] == 0.0:
                        first_counting = (q_retreat, distance)
            if first_counting[1] > 0.0:
                return first_counting
        return first_counting

    def _rank(self, distance: np.ndarray, manipulability: list[float],
              results: list[CandidateResult]) -> Ranking:
        """The ranking of the rankable candidates (:meth:`_rankable`): Eq. 10 and 11, and with
        config.hold_ranking the hold rank on :attr:`com_distance` (:mod:`.ranking`)."""
        hold = self.com_distance if self.config.hold_ranking else None
        return rank_candidates(distance, manipulability, self._rankable(results), hold)

    def _rankable(self, results: list[CandidateResult]) -> np.ndarray:
        """The feasible candidates the ranking chooses among: the fallback positions' ones
        (:attr:`.candidates.Position.fallback`) only when no other is feasible."""
        feasible = np.array([r.feasible for r in results])
        preferred = feasible & ~self._fallback
        return preferred if preferred.any() else feasible

    def _open_tips_strike(self, X_H1O: RigidTransform, path: list[np.ndarray]) -> bool:
        """Whether the open second hand's fingertip spheres meet the object at any of
        avoidance.approach_steps poses spaced evenly along the joint-space polyline `path`
        (chain configurations, waypoint first). Touching, not within avoidance.margin: a
        good approach may pass an open fingertip within a millimetre of the object."""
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
        avoidance.joint_path_steps poses, the start excluded): a fingertip sweeping deeper
        can knock the object out of the second hand's pinch."""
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
        if self._queries is None:
            self._queries = MeshQueries(self.model.mesh.vertices, self.model.mesh.faces)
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
        return self._queries.signed_distance(points_O)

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


class _LazyIk:
    """The selection of a large candidate set (more than ipopt_every_up_to candidates):
    1. the screen, vectorized over all candidates, before any IK: the hands' boxes
       (:meth:`PoseSelectionEngine._avoid`), a finger that cannot reach, and the weight's
       moment with the second arm home (:meth:`PoseSelectionEngine.home_moment_arms`);
    2. the Newton pre-solve of every candidate left, stepped together
       (:meth:`.ik.TwoArmChain.reach_many`): an exact reach is a global minimum of Eq. 9, so
       it is ranked with its manipulability at once;
    3. Ipopt only for the best few: the ranking's best passes the waypoint screen
       (:meth:`PoseSelectionEngine._waypoint_screen`) and is confirmed (:meth:`confirm`)
       before its waypoint is solved, and the candidates the pre-solve did not reach are
       solved (:meth:`solve_deferred`) only when no pre-solved one is left.
    """

    def __init__(self, engine: PoseSelectionEngine, X_H1O: RigidTransform, frames: _Frames,
                 boxes_H1: Boxes, collide: np.ndarray, reaches: np.ndarray,
                 q_home: np.ndarray):
        self.engine, self.X_H1O, self.frames, self.boxes_H1 = engine, X_H1O, frames, boxes_H1
        self.q_home = q_home
        n = len(engine.candidates.candidates)
        self.weight_arm = np.full(n, np.nan)
        moment, heavy = engine.home_moments(q_home)
        heavy &= reaches
        self.confirmed = np.zeros(n, bool)
        # The Newton pre-solve of every candidate the screen keeps, stepped together.
        kept = np.flatnonzero(~collide & reaches & ~heavy)
        q = np.tile(q_home, (n, 1))
        q_reach, reached = engine.chain.reach_many(frames.X_H1Oj[kept], q_home)
        q[kept[reached]] = q_reach[reached]
        self.deferred: list[int] = kept[~reached].tolist()
        deferred = np.zeros(n, bool)
        deferred[self.deferred] = True
        position_error, rotation_error, manipulability = engine.chain.pose_errors(
            frames.X_H1Oj, q)
        self.results: list[CandidateResult] = []
        for j, candidate in enumerate(engine.candidates.candidates):
            reason = ""
            if collide[j]:
                reason = "hands collide on approach or at the final pose"
            elif not reaches[j]:
                reason = "a finger of the second hand cannot reach the object"
            elif heavy[j]:
                reason = engine._moment_reason(j, moment[j] / (engine.model.spec.mass * GRAVITY))
            elif deferred[j]:
                reason = ("not reached by the Newton pre-solve; Ipopt solves it only when "
                          "no pre-solved candidate is left")
            self.results.append(CandidateResult(
                index=j, name=candidate.name, feasible=not reason, reason=reason, solved=False,
                position_error=float(position_error[j]),
                orientation_error=float(rotation_error[j]),
                distance=float(frames.distance[j]),
                manipulability=float(manipulability[j]) if not reason else 0.0,
                score=-1.0, q=q[j].copy(), X_H1Oj=RigidTransform(frames.X_H1Oj[j]),
                X_H1Oj_approach=RigidTransform(frames.X_H1Oj_approach[j]),
                moment_arm=float(engine.moment_arm[j]),
                finger_spread=float(engine.finger_spread[j]), fingertip=candidate.fingertip,
            ))

    def _solve(self, j: int, q_start: np.ndarray) -> None:
        """Eq. 9 by Ipopt for candidate j from q_start, then the closed second hand at an IK
        pose off the candidate's orientation and the weight's moment, as the full
        evaluation judges every candidate."""
        engine, r = self.engine, self.results[j]
        ik = engine.chain.solve(r.X_H1Oj, q_start)
        r.q, r.solved, r.feasible, r.reason = ik.q, True, ik.converged, ik.reason
        r.position_error, r.orientation_error = ik.position_error, ik.orientation_error
        r.manipulability = engine.chain.manipulability(ik.q)
        if r.feasible and ik.orientation_error > SAME_POSE_ORIENTATION_ERROR:
            r.reason = engine._closed_hand_check(self.X_H1O, self.boxes_H1, ik.q)
            r.feasible = not r.reason
        if r.feasible:
            self.weight_arm[j] = engine.gravity_moment_arm(j, [ik.q, self.q_home])
            r.reason = engine._moment_reason(j, self.weight_arm[j])
            r.feasible = not r.reason
        self.confirmed[j] = True

    def confirm(self, j: int) -> bool:
        """Ipopt on the pre-solved best candidate j (once); whether it stays feasible with the
        same manipulability, so that the ranking stands."""
        if self.confirmed[j]:
            return True
        before = self.results[j].manipulability
        self._solve(j, self.results[j].q)
        r = self.results[j]
        return r.feasible and abs(r.manipulability - before) <= 1e-9 * max(before, 1.0)

    def solve_deferred(self) -> bool:
        """Ipopt from home on the candidates the pre-solve did not reach; whether there were
        any (the ranking is then redone with them)."""
        deferred, self.deferred = self.deferred, []
        for j in deferred:
            self._solve(j, self.q_home)
        return bool(deferred)
