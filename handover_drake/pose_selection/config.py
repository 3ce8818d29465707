"""The pose selection's configuration: the engine, the two-arm IK and the hand avoidance."""

import dataclasses

from handover_drake.errors import UserInputError
from handover_drake.station.config import HandConfig

CANDIDATE_SOURCES = ("", "paper", "synth")


@dataclasses.dataclass
class AvoidanceConfig:
    """Box inflation (m), second-hand finger angles (rad), and approach sampling.

    The second hand's defaults are its open posture in the station
    (proximal -0.3 rad, distal 0.3 rad); approach_steps poses are checked
    from the waypoint to the final pose, both included.
    """

    margin: float = 0.003
    second_proximal: float = -0.3
    second_distal: float = 0.3
    approach_steps: int = 13
    joint_path_steps: int = 12
    """Poses checked on the joint-space move from the current arms to the waypoint (the
    supervisor's straight line in joint space): the open second hand must clear the
    object's bounding box and the first hand."""
    retreat_graze: float = 0.003
    """Depth (m) the open first hand's fingertip spheres may pass into the object on the
    retreat's path: the fingers open from contact a few mm off the surface, so a retreat
    that only brushes the object must pass, while one sweeping a fingertip deep into it
    knocks it out of the second hand (see docs/decisions.md, "The retreat's own path may
    graze by 3 mm")."""


@dataclasses.dataclass
class IkConfig:
    """Settings of the Eq. 9 solve (SI units).

    epsilon: bound on the position error ||p_OjH2|| (m); the paper's range is
    1e-5 to 1e-4. Ipopt settings from the original
    (docs/references.md#ipopt-settings-of-the-original): acceptable_tol
    1e-4, max_iter 400, limited-memory Hessian, adaptive mu; tol 1e-6 instead
    of 1e-8, nlp_scaling_method "none" and mu_oracle "loqo" for speed (the
    original's: tol 1e-8, "gradient-based", "quality-function"), and
    bound_push = bound_frac = 1e-4 (the home posture starts near its bounds);
    limited_memory_initialization "scalar2" (or Ipopt's
    limited_memory_update_type sr1) found local minima with half the summed
    Eq. 9 cost over the 256 candidates of the 20 object/hand/grasp cases, at
    about 1.4x the time; the default "scalar1" is the fast one;
    constr_viol_tol is tightened so that the bound on the position is met.
    warm_start: "home" starts every candidate from the current arm posture,
    "previous" chains each solve from the last converged one.
    torso: torso pitch, roll, yaw held fixed (rad). cable_limits adds iKin's
    shoulder cable constraints to the URDF joint limits.
    """

    epsilon: float = 1e-4
    tol: float = 1e-6
    acceptable_tol: float = 1e-4
    constr_viol_tol: float = 1e-7
    max_iter: int = 400
    waypoint_max_iter: int = 160
    """Ipopt iterations for the approach waypoint from q_j* and for confirming a pre-solved
    pose: a reachable waypoint converges in a few tens and a hard one in up to about 160,
    while an unreachable one would otherwise spend all of max_iter."""
    nlp_scaling_method: str = "none"
    mu_oracle: str = "loqo"
    bound_push: float = 1e-4
    limited_memory_initialization: str = "scalar1"
    spral_scaling: str = "none"
    max_soc: int = 0
    """Ipopt's linear solver in Drake is SPRAL; on this 23 x 23 system its scaling costs more
    than it saves, and so do second-order corrections: without them the 56 lateral-grasp
    candidates of the four objects take about half the time, with the same solutions."""
    warm_start: str = "home"
    presolve: bool = True
    """Damped Newton steps first; Ipopt confirms from their exact reach (module docstring)."""
    presolve_iterations: int = 30
    presolve_damping: float = 1e-2
    """Levenberg damping lambda of the Newton step dq = J^T (J J^T + lambda^2 I)^-1 e."""
    torso: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    cable_limits: bool = True


@dataclasses.dataclass
class PoseSelectionConfig:
    """Knobs of the pose selection.

    solve_rejected: also solve Eq. 9 for candidates the avoidance rejected
    (they stay infeasible; only their q and errors become informative).
    first_distal: distal angle of the first hand's fingers (rad), the
    scenario's distal_angle default; their proximal angles are those that
    touch the object at the estimated pose.
    workers: 2 solves every other candidate's Eq. 9 in a second process with
    its own chain (Drake's kinematic constraints are not thread-safe and
    Solve holds the GIL); same results (to rounding), about half the Ipopt wall time on
    two free cores; the engine waits (about 1 s) for the worker to build its
    chain. Only with ik.warm_start "home". 1 (default): all in this process.
    """

    ik: IkConfig = dataclasses.field(default_factory=IkConfig)
    avoidance: AvoidanceConfig = dataclasses.field(default_factory=AvoidanceConfig)
    hand: HandConfig = dataclasses.field(default_factory=HandConfig)
    solve_rejected: bool = False
    first_distal: float = 0.3
    workers: int = 1
    first_retreat: float = 0.06
    """How far the open first hand backs off along its palm normal after the release (m)."""
    approach_path_steps: int = 4
    """The approach waypoint is solved in this many steps back along the straight approach
    from the final pose, each warm-started at the last, and the second arm moves through
    them, so that its joint-space path stays near the straight line the finger avoidance
    checks. Each step costs a waypoint solve; 1: the waypoint alone."""

    ipopt_every_up_to: int = 32
    """Candidate sets up to this size get Eq. 9 by Ipopt for every candidate the avoidance
    keeps (the paper's evaluation; its sets have 8-24); a larger set, such as a synthesized
    one, is screened, pre-solved by Newton steps and confirmed by Ipopt only for the best
    few (engine._LazyIk), which keeps its selection within a few tenths of a second."""
    hold_ranking: bool = False
    """Rank the candidates by their pinch's hold too (the centre of mass's distance from the
    second hand's pinch axis, nearer first: :mod:`.ranking`, step 3) besides Eq. 10 and 11;
    False (default): the paper's two rankings alone."""
    candidates: str = ""
    """The second hand's candidates: "paper" (the annotated set of models/candidates, Table 2;
    for a user's object the generic positions), "synth" (synthesized from the mesh,
    pose_selection.synthesis; the selection screens the first hand at the estimated pose),
    or "" (paper for a registered object, synth for an object YAML file)."""

    def validate(self) -> None:
        """Raise UserInputError naming the first field out of its range."""
        if self.candidates not in CANDIDATE_SOURCES:
            raise UserInputError(
                f"pose_selection.candidates '{self.candidates}' is not valid; choose one of "
                f"paper, synth (or leave it empty: paper for a registered object, synth for an "
                f"object YAML file)")
        if self.approach_path_steps < 1:
            raise UserInputError(
                f"pose_selection.approach_path_steps must be at least 1, got "
                f"{self.approach_path_steps}; the default is 4")
        if self.avoidance.retreat_graze < 0.0:
            raise UserInputError(
                f"pose_selection.avoidance.retreat_graze must not be negative, got "
                f"{self.avoidance.retreat_graze}; the default is 0.003 (m)")
