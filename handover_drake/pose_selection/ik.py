"""The two-arm kinematic chain and its inverse kinematics (Sec. 3.4, Eq. 9 and 11).

The paper models both arms as one 14-DOF chain: from the first hand H1 back
through the first arm (wrist to shoulder, traversed in reverse), across the
fixed shoulder-to-shoulder transform of the torso, and out along the second
arm to the second hand H2. Here that chain is a MultibodyPlant of the
station's iCub pruned to the root, torso and arms
(:func:`handover_drake.station.icub.arms_chain_urdf`, the same joints and
link frames), whose torso joints are replaced by welds at fixed angles, so
that its 14 positions are exactly the two arms. Drake's kinematics of the relative pose
X_H1H2 then *is* the reversed-plus-direct chain of Fig. 8: no DH reversal is
needed, because frame-to-frame kinematics on a tree is independent of the
base.

Chain coordinates q (14) are ordered along the chain: the first arm wrist to
shoulder (reversed iKin order), then the second arm shoulder to wrist.

Eq. 9 for candidate j, with the candidate frame Oj fixed to H1 through the
estimated object pose (X_H1Oj = X_H1O X_OOj):

    q_j* = argmin_q ||I - R_OjH2(q)||_F^2
           s.t. ||p_OjH2(q)|| <= epsilon,  q_l <= q <= q_u  (+ iKin cable limits)

The cost is Drake's OrientationCost with weight 4, because
||I - R||_F^2 = 6 - 2 tr(R) = 4 (1 - cos theta). The position bound is a box
of half-width epsilon / sqrt(3) on p_OjH2 expressed in Oj (so the norm is at
most epsilon), and it is checked again by forward kinematics after the
solve. Ipopt gets no Hessian from Drake: it runs limited-memory BFGS.

Speed: the program is built once per chain. The candidate frame Oj is a
FixedOffsetFrame on H1 whose pose is a context parameter, so a new
candidate only changes X_H1Oj in the context (and, for the waypoint solve,
the joint bounds); the constraint, the cost and their bindings are reused.
Ipopt runs with tol 1e-6 (the position bound is an inequality checked by
forward kinematics, so the looser dual tolerance does not loosen Eq. 9),
no NLP scaling, the LOQO mu oracle and bound_push 1e-4, measured fastest here
(scripts/bench_pose_selection.py) at equal or lower total orientation error.

Pre-solve (ours, ``IkConfig.presolve``): before Ipopt, damped Newton steps
on the 6-D pose error (the Jacobian of :meth:`TwoArmChain.jacobian`, joints
clipped to their limits) try to reach X_H1Oj exactly. When they do (position
within epsilon / 10, Eq. 9 cost below 1e-10, joint and cable limits met),
that q is a global minimum of Eq. 9 (the cost is never negative), and Ipopt
starts there with a tiny barrier parameter and bound push, so it only
confirms the optimum, in a few iterations instead of about twenty. When they
do not (the candidate's orientation is out of reach, or they stall), Ipopt
solves from q_start as without the pre-solve; the same happens when the
confirming solve fails. The per-iteration cost of Ipopt here is its linear
algebra (SPRAL, the only linear solver of Drake's Ipopt, on a 23 x 23 system),
not the kinematics, so fewer iterations is what makes it faster.

The pre-solve of many targets (:meth:`TwoArmChain.reach_many`) steps them together
through the chain's kinematics in numpy (:mod:`.kinematics`, equal to Drake's to
rounding), so that a candidate set of hundreds costs a few numpy calls per Newton step;
a few targets step through Drake's kinematics, which is faster per call.

Waypoint (Sec. 3.5): :meth:`TwoArmChain.solve_waypoint` solves Eq. 9 for
the approach frame with the first arm's joints fixed (its bounds collapse
to q_first*), from the pre-solve's exact reach or else warm-started from
q_j*, so only the second arm moves between the waypoint and the final pose.
"""

import copy
import dataclasses
import logging

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import OrientationCost, PositionConstraint
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, JacobianWrtVariable
from pydrake.solvers import IpoptSolver, MathematicalProgram, SolverOptions

from handover_drake.pose_selection.avoidance import Boxes
from handover_drake.pose_selection.config import IkConfig
from handover_drake.pose_selection.kinematics import ChainKinematics, rotation_vectors
from handover_drake.station.icub import (
    SIDES,
    TORSO_JOINTS,
    arm_joints,
    arms_chain_urdf,
    hand_frame,
    link_box,
)

CHAIN_DOF = 14
DRAKE_KINEMATICS_UP_TO = 4  # configurations: Drake's calls beat numpy's overhead up to here
MAX_NEWTON_STEP = 0.3  # rad: the pre-solve's largest joint step, to stay in Newton's basin
# The pre-solve gives up when its residual (rad + m / STALL_LENGTH) has not halved in
# STALL_WINDOW steps: Newton's steps converge quadratically once near a reachable pose.
STALL_WINDOW = 5
STALL_LENGTH = 0.1
# iKin iCubArm shoulder cable constraints (docs/references.md#icub-shoulder-cable-constraints,
# degrees, joints q0..q2 of one arm):
# 1.71 (q0 - q1) >= -347; -366.57 <= 1.71 (q0 - q1 - q2) <= 112.42; -66.6 <= q1 + q2 <= 213.3.
CABLE_ROWS = np.array([[1.71, -1.71, 0.0], [1.71, -1.71, -1.71], [0.0, 1.0, 1.0]])
CABLE_LOWER_DEG = np.array([-347.0, -366.57, -66.6])
CABLE_UPPER_DEG = np.array([np.inf, 112.42, 213.3])


class _IterationLimitFilter(logging.Filter):
    """Drops Drake's warning that Ipopt stopped at its iteration limit: every solve's status
    is checked and reported (IkSolution.reason), and a waypoint that cannot be reached
    stops there by design (IkConfig.waypoint_max_iter), so the warning is only noise."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith(
            "IPOPT terminated after exceeding the maximum iteration limit")


_ITERATION_LIMIT_FILTER = _IterationLimitFilter()


@dataclasses.dataclass
class IkSolution:
    """One candidate's Eq. 9 result: q in chain order, errors by forward kinematics."""

    q: np.ndarray
    converged: bool
    solver_status: str
    position_error: float
    orientation_error: float
    """||I - R_OjH2||_F^2 at q (the Eq. 9 cost)."""
    reason: str = ""


def _weld_joint(plant: MultibodyPlant, name: str, angle: float) -> None:
    joint = plant.GetJointByName(name)
    axis = joint.revolute_axis()
    parent, child = joint.frame_on_parent(), joint.frame_on_child()
    plant.RemoveJoint(joint)
    plant.WeldFrames(parent, child, RigidTransform(RotationMatrix(AngleAxis(angle, axis))))


def orientation_error(R_OjH2: np.ndarray) -> float:
    """||I - R||_F^2 of Eq. 9."""
    return float(np.sum((np.eye(3) - R_OjH2) ** 2))


class TwoArmChain:
    """The 14-DOF chain H1 -> first arm (reversed) -> second arm -> H2 on a kinematic plant."""

    def __init__(self, first_hand: str = "left", config: IkConfig | None = None):
        if first_hand not in SIDES:
            raise ValueError(f"first_hand must be one of {SIDES}, got {first_hand!r}")
        self.config = config or IkConfig()
        self.first_hand = first_hand
        self.second_hand = SIDES[1 - SIDES.index(first_hand)]
        plant = MultibodyPlant(time_step=0.0)
        Parser(plant).AddModels(str(arms_chain_urdf()))
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("root_link"))
        for name, angle in zip(TORSO_JOINTS, self.config.torso, strict=True):
            _weld_joint(plant, name, angle)
        # Oj, the candidate frame of the current solve, fixed to H1 (pose set per solve).
        self.frame_Oj = plant.AddFrame(FixedOffsetFrame(
            "pose_selection_target", plant.GetFrameByName(hand_frame(first_hand)),
            RigidTransform(),
        ))
        plant.Finalize()
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        names = [*reversed(arm_joints(first_hand)), *arm_joints(self.second_hand)]
        joints = [plant.GetJointByName(n) for n in names]
        self.joint_names = names
        self.plant_index = np.array([j.position_start() for j in joints])
        self.lower = np.array([j.position_lower_limits()[0] for j in joints])
        self.upper = np.array([j.position_upper_limits()[0] for j in joints])
        self.frame_H1 = plant.GetFrameByName(hand_frame(first_hand))
        self.frame_H2 = plant.GetFrameByName(hand_frame(self.second_hand))
        self.kinematics = ChainKinematics(
            plant, self.frame_H1, self.frame_H2,
            (arm_joints(first_hand), arm_joints(self.second_hand)))
        center, half = link_box("chest")
        X_WChest = plant.GetFrameByName("chest").CalcPoseInWorld(self.context)
        self.chest_box = Boxes(  # fixed: the torso is welded
            (X_WChest @ center)[None], X_WChest.rotation().matrix()[None], half[None])
        """The chest's collision box in the chain's world (the root link)."""
        self._solver = IpoptSolver()
        logging.getLogger("drake").addFilter(_ITERATION_LIMIT_FILTER)  # added once
        self._build_program()
        self._options = SolverOptions()
        for key, value in (
            ("hessian_approximation", "limited-memory"),
            ("mu_strategy", "adaptive"),
            ("mu_oracle", self.config.mu_oracle),
            ("nlp_scaling_method", self.config.nlp_scaling_method),
            ("bound_push", self.config.bound_push),
            ("bound_frac", self.config.bound_push),
            ("limited_memory_initialization", self.config.limited_memory_initialization),
            ("spral_scaling", self.config.spral_scaling),
            ("max_soc", self.config.max_soc),
            ("tol", self.config.tol),
            ("acceptable_tol", self.config.acceptable_tol),
            ("constr_viol_tol", self.config.constr_viol_tol),
            ("acceptable_constr_viol_tol", self.config.constr_viol_tol),
            ("max_iter", self.config.max_iter),
            ("print_level", 0),
            ("sb", "yes"),
        ):
            self._options.SetOption(IpoptSolver.id(), key, value)
        self._waypoint_options = copy.deepcopy(self._options)
        self._waypoint_options.SetOption(
            IpoptSolver.id(), "max_iter", self.config.waypoint_max_iter
        )
        # Confirming an optimum found by the pre-solve: start on it, not pushed into the
        # interior, with a barrier parameter that is already converged.
        self._confirm_options = copy.deepcopy(self._waypoint_options)
        for key, value in (
            ("mu_strategy", "monotone"),
            ("mu_init", 1e-9),
            ("bound_push", 1e-10),
            ("bound_frac", 1e-10),
            ("bound_mult_init_val", 1e-8),
        ):
            self._confirm_options.SetOption(IpoptSolver.id(), key, value)

    def chain_from_arms(self, q_first: np.ndarray, q_second: np.ndarray) -> np.ndarray:
        """Chain coordinates from the two arms' joints in iKin order (shoulder to wrist)."""
        return np.concatenate([np.asarray(q_first)[::-1], np.asarray(q_second)])

    def arms_from_chain(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q_first, q_second), each shoulder to wrist, from chain coordinates."""
        q = np.asarray(q)
        return q[:7][::-1].copy(), q[7:].copy()

    def _set(self, q: np.ndarray) -> None:
        q_plant = np.zeros(self.plant.num_positions())
        q_plant[self.plant_index] = q
        self.plant.SetPositions(self.context, q_plant)

    def X_H1H2(self, q: np.ndarray) -> RigidTransform:
        """Forward kinematics of the chain: the second hand in the first hand's frame."""
        self._set(q)
        return self.plant.CalcRelativeTransform(self.context, self.frame_H1, self.frame_H2)

    def X_WH(self, q: np.ndarray) -> tuple[RigidTransform, RigidTransform]:
        """(X_WH1, X_WH2) at chain coordinates q."""
        self._set(q)
        world = self.plant.world_frame()
        return (
            self.plant.CalcRelativeTransform(self.context, world, self.frame_H1),
            self.plant.CalcRelativeTransform(self.context, world, self.frame_H2),
        )

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J (6 x 14): spatial velocity of H2 (at its origin) in H1, expressed in H1."""
        self._set(q)
        return self._jacobian_at_set()

    def _jacobian_at_set(self) -> np.ndarray:
        J = self.plant.CalcJacobianSpatialVelocity(
            self.context, JacobianWrtVariable.kQDot, self.frame_H2, np.zeros(3),
            self.frame_H1, self.frame_H1,
        )
        return J[:, self.plant_index]

    def manipulability(self, q: np.ndarray) -> float:
        """Eq. 11: m = sqrt(det(J J^T)) of the two-arm chain."""
        J = self.jacobian(q)
        return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))

    def _build_program(self) -> None:
        """The Eq. 9 program on the target frame Oj, built once and reused by every solve."""
        prog = MathematicalProgram()
        q = prog.NewContinuousVariables(CHAIN_DOF, "q")
        nq = self.plant.num_positions()
        if nq != CHAIN_DOF:
            raise RuntimeError(f"the chain plant has {nq} positions, expected {CHAIN_DOF}")
        # The plant's positions are a permutation of the chain's: constraints act on q_plant.
        q_plant = np.empty(nq, dtype=object)
        q_plant[self.plant_index] = q
        self._bounds = prog.AddBoundingBoxConstraint(self.lower, self.upper, q)
        half = 0.99 * self.config.epsilon / np.sqrt(3.0)
        prog.AddConstraint(
            PositionConstraint(
                self.plant, self.frame_Oj, -np.full(3, half), np.full(3, half),
                self.frame_H2, np.zeros(3), self.context,
            ),
            q_plant,
        )
        prog.AddCost(
            OrientationCost(
                self.plant, self.frame_Oj, RotationMatrix(), self.frame_H2,
                RotationMatrix(), 4.0, self.context,
            ),
            q_plant,
        )
        self._cables = []
        if self.config.cable_limits:
            for arm in (q[:7][::-1], q[7:]):
                self._cables.append(prog.AddLinearConstraint(
                    CABLE_ROWS, np.deg2rad(CABLE_LOWER_DEG), np.deg2rad(CABLE_UPPER_DEG), arm[:3]
                ))
        self._prog, self._q = prog, q

    def solve(self, X_H1Oj: RigidTransform, q_start: np.ndarray) -> IkSolution:
        """Eq. 9 for one candidate frame Oj given in H1, from chain coordinates q_start.

        Ipopt starts from the pre-solve's exact reach when there is one (and
        that confirming solve converges), else from q_start.
        """
        q_reach = self.reach(X_H1Oj, q_start) if self.config.presolve else None
        return self._confirm_or_solve(
            X_H1Oj, q_start, q_reach, self.lower, self.upper, self._options)

    def solve_many(self, X_H1Oj: np.ndarray, q_start: np.ndarray) -> list[IkSolution]:
        """:meth:`solve` for K candidate frames (K, 4, 4) from one q_start, their pre-solves
        stepped together (:meth:`reach_many`), then Ipopt per candidate."""
        if self.config.presolve:
            q_reach, reached = self.reach_many(X_H1Oj, q_start)
        else:
            q_reach, reached = None, np.zeros(len(X_H1Oj), bool)
        return [
            self._confirm_or_solve(RigidTransform(X), q_start, q_reach[k] if reached[k] else None,
                                   self.lower, self.upper, self._options)
            for k, X in enumerate(X_H1Oj)
        ]

    def _confirm_or_solve(
        self, X_H1Oj: RigidTransform, q_start: np.ndarray, q_reach: np.ndarray | None,
        lower: np.ndarray, upper: np.ndarray, options: SolverOptions,
    ) -> IkSolution:
        """Ipopt confirming the exact reach q_reach when there is one and that converges,
        else Ipopt from q_start with `options`."""
        if q_reach is not None:
            solution = self._solve(X_H1Oj, q_reach, lower, upper, self._confirm_options)
            if solution.converged:
                return solution
        return self._solve(X_H1Oj, q_start, lower, upper, options)

    def pose_errors(self, X_H1Oj: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, ...]:
        """For candidate frames (K, 4, 4) and chain configurations q (K, 14): the position
        error ||p_OjH2|| (m), the Eq. 9 cost ||I - R_OjH2||_F^2 and the manipulability
        (Eq. 11), each (K,), by the batched kinematics."""
        X_H1H2, J = self.kinematics.relative(q)
        X_OjH2 = np.linalg.inv(X_H1Oj) @ X_H1H2
        cost = np.sum((np.eye(3) - X_OjH2[:, :3, :3]) ** 2, axis=(1, 2))
        manipulability = np.sqrt(np.maximum(np.linalg.det(J @ np.swapaxes(J, 1, 2)), 0.0))
        return np.linalg.norm(X_OjH2[:, :3, 3], axis=1), cost, manipulability

    def reach(
        self, X_H1Oj: RigidTransform, q_start: np.ndarray, free: np.ndarray | None = None,
        position_of: str = "",
    ) -> np.ndarray | None:
        """:meth:`reach_many` for one target: q (chain order) when reached exactly, else None."""
        q, reached = self.reach_many(
            X_H1Oj.GetAsMatrix4()[None], np.asarray(q_start, float)[None], free, position_of)
        return q[0] if reached[0] else None

    def reach_many(
        self, X_H1Oj: np.ndarray, q_start: np.ndarray, free: np.ndarray | None = None,
        position_of: str = "",
    ) -> tuple[np.ndarray, np.ndarray]:
        """Damped Newton steps from q_start (N, 14) onto X_H1H2 = X_H1Oj (N, 4, 4), each
        target on its own, moving only the `free` joints ((14,) or (N, 14)).

        Returns q (N, 14) and whether each was reached exactly (position within
        epsilon / 10, Eq. 9 cost below 1e-10) inside the joint and cable limits.
        `position_of` "H1": only where H1's origin lies in H2 is sought (X_H1Oj's inverse's
        translation), H1's orientation left free, for moves where the hand may turn; "H2":
        only where H2's origin lies in H1 (Eq. 9's constraint without its cost).
        Targets are stepped together, so that hundreds cost a few numpy calls per step.
        """
        n = len(X_H1Oj)
        free = np.broadcast_to(np.ones(CHAIN_DOF, bool) if free is None else free, (n, CHAIN_DOF))
        q = np.clip(np.broadcast_to(np.asarray(q_start, float), (n, CHAIN_DOF)),
                    self.lower, self.upper)
        R_target, p_target = X_H1Oj[:, :3, :3], X_H1Oj[:, :3, 3]
        p_H2H1_target = -np.einsum("nji,nj->ni", R_target, p_target)
        if position_of not in ("", "H1", "H2"):
            raise ValueError(f"position_of must be '', 'H1' or 'H2', got {position_of!r}")
        damping = self.config.presolve_damping ** 2 * np.eye(3 if position_of else 6)
        residuals = np.full((self.config.presolve_iterations + 1, n), np.nan)
        active, reached = np.ones(n, bool), np.zeros(n, bool)
        for iteration in range(self.config.presolve_iterations + 1):
            idx = np.flatnonzero(active)
            if not len(idx):
                break
            X, J = self._poses_and_jacobians(q[idx])
            R, p = X[:, :3, :3], X[:, :3, 3]
            turn = np.zeros(len(idx))
            if position_of == "H1":  # H1's origin in H2, whatever H1's orientation
                error = p_H2H1_target[idx] + np.einsum("nji,nj->ni", R, p)
            elif position_of == "H2":  # H2's origin in H1, whatever H2's orientation
                error = p_target[idx] - p
            else:  # spatial velocity order: angular, then translational (in H1)
                rotation = rotation_vectors(R_target[idx] @ np.swapaxes(R, 1, 2))
                error = np.concatenate([rotation, p_target[idx] - p], axis=1)
                turn = np.linalg.norm(rotation, axis=1)
            position = np.linalg.norm(error[:, -3:], axis=1)
            done = ((position <= 0.1 * self.config.epsilon)
                    & (4.0 * (1.0 - np.cos(turn)) <= 1e-10))
            if done.any():
                reached[idx[done]] = self.within_cables(q[idx[done]])
            residuals[iteration, idx] = turn + position / STALL_LENGTH
            go = ~done
            if iteration >= 2 * STALL_WINDOW:  # not converging: limits in the way, or a
                go &= ~(residuals[iteration, idx]  # singularity
                        > 0.5 * residuals[iteration - STALL_WINDOW, idx])
            active[idx[~go]] = False
            idx, J, error, R, p = idx[go], J[go], error[go], R[go], p[go]
            if position_of == "H1":  # d/dt (-R^T p) = -R^T (p x w + v), w and v in H1
                J = -np.swapaxes(R, 1, 2) @ (
                    np.swapaxes(np.cross(p[:, None], np.swapaxes(J[:, :3], 1, 2)), 1, 2)
                    + J[:, 3:])
            elif position_of == "H2":
                J = J[:, 3:]
            q[idx] += self._newton_steps(J, error, q[idx], free[idx], damping)
            q[idx] = np.clip(q[idx], self.lower, self.upper)
        return q, reached

    def _newton_steps(self, J: np.ndarray, error: np.ndarray, q: np.ndarray, free: np.ndarray,
                      damping: np.ndarray) -> np.ndarray:
        """The damped Newton steps dq = J^T (J J^T + lambda^2 I)^-1 e of the free joints
        (K, 14), each scaled to at most MAX_NEWTON_STEP; a joint on a limit that its step
        pushes out is held and the step recomputed (at most CHAIN_DOF times)."""
        moving, step = free.copy(), np.zeros_like(q)
        at_lower, at_upper = q <= self.lower, q >= self.upper
        sub = np.arange(len(q))  # the targets whose step is still to be found
        for _ in range(CHAIN_DOF):
            Jm = J[sub] * moving[sub][:, None, :]
            Jm_T = np.swapaxes(Jm, 1, 2)
            s = (Jm_T @ np.linalg.solve(Jm @ Jm_T + damping, error[sub][..., None]))[..., 0]
            step[sub] = s
            blocked = moving[sub] & ((at_lower[sub] & (s < 0.0)) | (at_upper[sub] & (s > 0.0)))
            stuck = blocked.any(axis=1)
            if not stuck.any():
                break
            sub, blocked = sub[stuck], blocked[stuck]
            moving[sub] &= ~blocked
        scale = np.minimum(1.0, MAX_NEWTON_STEP / np.maximum(np.abs(step).max(axis=1), 1e-12))
        return scale[:, None] * step

    def _poses_and_jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """X_H1H2 (K, 4, 4) and J (K, 6, 14) at q (K, 14): Drake's per configuration up to
        DRAKE_KINEMATICS_UP_TO of them (faster than numpy's call overhead), else batched."""
        if len(q) > DRAKE_KINEMATICS_UP_TO:
            return self.kinematics.relative(q)
        X, J = np.empty((len(q), 4, 4)), np.empty((len(q), 6, CHAIN_DOF))
        for k, q_k in enumerate(q):
            X[k] = self.X_H1H2(q_k).GetAsMatrix4()
            J[k] = self._jacobian_at_set()
        return X, J

    def within_cables(self, q: np.ndarray) -> np.ndarray:
        """Whether each chain configuration (K, 14) meets iKin's shoulder cable limits."""
        q = np.atleast_2d(q)
        ok = np.ones(len(q), bool)
        if not self.config.cable_limits:
            return ok
        for shoulder in (q[:, 6:3:-1], q[:, 7:10]):
            rows = shoulder @ CABLE_ROWS.T
            ok &= np.all((rows >= np.deg2rad(CABLE_LOWER_DEG))
                         & (rows <= np.deg2rad(CABLE_UPPER_DEG)), axis=1)
        return ok

    def solve_waypoint(
        self, X_H1Oj_approach: RigidTransform, q_final: np.ndarray
    ) -> IkSolution:
        """Eq. 9 for the approach frame with the first arm held at q_final's first arm.

        Only the second arm moves: from the pre-solve's exact reach of the
        approach frame when there is one (Ipopt confirms it), else Ipopt from
        q_final (chain order), capped at waypoint_max_iter. The returned q has
        its first seven coordinates equal to q_final's.
        """
        q_final = np.asarray(q_final, float)
        lower, upper = self.lower.copy(), self.upper.copy()
        lower[:7] = upper[:7] = q_final[:7]
        if self._cables:  # constant once the first arm is fixed
            self._cables[0].evaluator().set_bounds(np.full(3, -np.inf), np.full(3, np.inf))
        try:
            q_reach = self.reach(X_H1Oj_approach, q_final, free=lower < upper)
            return self._confirm_or_solve(
                X_H1Oj_approach, q_final, q_reach, lower, upper, self._waypoint_options)
        finally:
            if self._cables:
                self._cables[0].evaluator().set_bounds(
                    np.deg2rad(CABLE_LOWER_DEG), np.deg2rad(CABLE_UPPER_DEG)
                )

    def _solve(
        self, X_H1Oj: RigidTransform, q_start: np.ndarray, lower: np.ndarray, upper: np.ndarray,
        options: SolverOptions | None = None,
    ) -> IkSolution:
        self.frame_Oj.SetPoseInParentFrame(self.context, X_H1Oj)
        self._bounds.evaluator().set_bounds(lower, upper)
        q0 = np.clip(q_start, lower, upper)
        try:
            result = self._solver.Solve(self._prog, q0, options or self._options)
        finally:
            self._bounds.evaluator().set_bounds(self.lower, self.upper)
        # Ipopt relaxes the bounds by 1e-8: report q inside them (fixed joints exactly).
        q_sol = np.clip(result.GetSolution(self._q), lower, upper)
        status = result.get_solution_result().name
        X_OjH2 = X_H1Oj.inverse() @ self.X_H1H2(q_sol)
        position_error = float(np.linalg.norm(X_OjH2.translation()))
        solution = IkSolution(
            q=q_sol, converged=bool(result.is_success()), solver_status=status,
            position_error=position_error,
            orientation_error=orientation_error(X_OjH2.rotation().matrix()),
        )
        if not solution.converged:
            solution.reason = f"Ipopt did not converge ({status})"
        elif position_error > self.config.epsilon * (1.0 + 1e-6):
            solution.converged = False
            solution.reason = (
                f"position error {position_error:.2e} m above epsilon {self.config.epsilon:.0e}"
            )
        return solution
