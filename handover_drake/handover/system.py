"""`HandoverSupervisor`: the supervisor of Sec. 3.5 as a Drake LeafSystem.

Every `config.period` seconds an unrestricted update advances the pure
:class:`~handover_drake.handover.supervisor.Supervisor` held in abstract
state. Its perceive service pulls the perception chain through the input
ports, once per attempt: the filtered cloud (camera render, acquisition,
filters), the localization estimate and the pose selection; nothing
upstream is evaluated in the other stages.

Input ports:
- ``<role>_mode`` (1): the grasp stabilizer's mode of the first / second hand
- ``<role>_in_contact`` (3), ``<role>_forces`` (3): that hand's tactile sensor
- ``<role>_force_setpoints`` (3): that hand's stabilizer set-points
- ``filtered_cloud`` (CloudResult), ``estimate`` (LocalizationEstimate),
  ``selection`` (PoseSelection)
- ``X_H1O_true`` (RigidTransform): the simulator's object pose in the first
  hand, recorded with each perception for scoring, never used to decide
- ``two_hand_fit`` (TwoHandFit): both hands registered in the camera cloud, pulled once at
  the approach waypoint when supervisor.corrections.second_hand_look is on
- ``second_contact_points`` (9): the second hand's sensed contact points in its palm frame,
  read at the first contact of the slow final approach when
  supervisor.corrections.tactile_second_grasp is on
- ``q_measured`` (20): the encoders' reading of the controlled joints, checked against the
  command before each perception

A perception attempt fails, and is retried, on a black frame (every colour of the filtered
cloud below BLACK_LEVEL), on an estimate whose pose does not fit the cloud it came from (the
gate's mean distance, recomputed), and on a RuntimeError of any stage (a failed solve).

Output ports:
- ``icub.desired_state`` (40): the arm motions, torso and neck held
- ``first_command``, ``second_command`` (1): GraspCommand for each hand
- ``second_grip_strength`` (1): the second hand's grip strength for the selected
  pose (N; 0 until a pose is selected: the stabilizer then keeps its config's)
- ``second_hold_alpha`` (1): 1 when the selected pose is a fingertip pinch, whose
  alpha_o the second hand holds (Plan.second_holds_alpha), else 0
- ``stage`` (1), ``state`` (SupervisorState)
"""

import dataclasses
import time
from collections.abc import Callable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector, Context, LeafSystem, State

from handover_drake.grasp.stabilizer import GraspMode
from handover_drake.handover.config import PerceptionGate
from handover_drake.handover.corrections import (
    deeper_by,
    off_surface,
    recentre_offset,
    shift_hand,
    shifted_plan,
)
from handover_drake.handover.supervisor import (
    PerceptionResult,
    Plan,
    Supervisor,
    SupervisorState,
    Touch,
    look_point,
)
from handover_drake.handover.trajectory import evaluate
from handover_drake.localization.gate import judge
from handover_drake.localization.model import MeshDistanceModel
from handover_drake.localization.system import LocalizationEstimate
from handover_drake.perception.registration import HandFit
from handover_drake.perception.results import CloudResult
from handover_drake.perception.two_hands import TwoHandFit
from handover_drake.pose_selection.results import PoseSelection
from handover_drake.station.camera import HeadCameraConfig, gaze_neck_angles
from handover_drake.station.icub import arm_joints, controlled_joints, hand_frame, prefix

ROLES = ("first", "second")
STABILIZED = (int(GraspMode.STABILIZE), int(GraspMode.HOLD))
BLACK_LEVEL = 8
"""A filtered cloud whose every colour channel is below this (of 255) came from a black frame:
a lit object always reflects more."""


def _first_line(error: Exception) -> str:
    lines = str(error).splitlines()
    return lines[0] if lines else type(error).__name__


def plan_from(selection: PoseSelection, q_home: np.ndarray, first: np.ndarray,
              second: np.ndarray, second_grip_strength: float = 0.0) -> Plan:
    """Controlled-joint targets of the approach and of the first hand's retreat; the second
    hand holds alpha_o when the selected candidate is a fingertip pinch."""
    q_waypoint, q_final = q_home.copy(), q_home.copy()
    q_waypoint[first] = q_final[first] = selection.q_first
    q_waypoint[second] = selection.q_second_waypoint
    q_final[second] = selection.q_second
    q_retreat = q_final.copy()
    q_retreat[first] = selection.q_first_retreat
    approach = []
    for q_second in selection.q_second_approach:
        q = q_waypoint.copy()
        q[second] = q_second
        approach.append(q)
    return Plan(q_waypoint=q_waypoint, q_final=q_final, q_retreat=q_retreat,
                second_grip_strength=second_grip_strength, approach=tuple(approach),
                second_holds_alpha=selection.candidates[selection.selected].fingertip)


@dataclasses.dataclass(frozen=True)
class _Services:
    """The supervisor's services bound to one context."""

    system: "HandoverSupervisor"
    context: Context

    def gaze(self, q_reference: np.ndarray) -> np.ndarray:
        return self.system.gaze(q_reference)

    def perceive(self, attempt: int) -> PerceptionResult:
        return self.system.perceive(self.context, attempt)

    def correct(self, plan: Plan) -> tuple[Plan, dict]:
        return self.system.correct(self.context, plan)

    def hand_travel(self, q_start: np.ndarray, q_end: np.ndarray) -> float:
        return self.system.hand_travel(q_start, q_end)

    def recentre(self, plan: Plan, q_now: np.ndarray, second: Touch
                 ) -> tuple[Plan, np.ndarray, dict]:
        return self.system.recentre(self.context, plan, q_now, second)


class HandoverSupervisor(LeafSystem):
    """The state machine on simulation time; see the module docstring for ports."""

    def __init__(
        self,
        supervisor: Supervisor,
        gate: PerceptionGate,
        plant: MultibodyPlant,
        camera: HeadCameraConfig,
        gaze_offset_H1: np.ndarray,
        first_hand: str,
        second_hand: str,
        second_grip: Callable[[float, float], float] | None = None,
        distances: MeshDistanceModel | None = None,
        second_palm_H2: np.ndarray | None = None,
    ):
        """`second_grip(moment_arm, finger_spread)` gives the second hand's grip strength (N)
        for the selected candidate's pinch geometry; None leaves the stabilizer's own.
        `distances`: the object's distance model, to check the estimate against the cloud
        (None: the localizer's own mean distance only). `second_palm_H2`: points (k, 3), m,
        on the second palm's face in its hand frame, the palm's clearance for
        corrections.depth_margin (None: the grasp pose never goes deeper)."""
        super().__init__()
        self._second_palm = second_palm_H2
        self._distances = distances
        self._second_grip = second_grip
        self._supervisor = supervisor
        self._gate = gate
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._camera = camera
        self._gaze_offset = np.asarray(gaze_offset_H1, dtype=float)
        self._first_hand_frame = plant.GetFrameByName(hand_frame(first_hand))
        self._second_hand_frame = plant.GetFrameByName(hand_frame(second_hand))
        palm = plant.GetBodyByName(f"{prefix(second_hand)}_palm").body_frame()
        self._X_H2P = palm.CalcPose(self._plant_context, self._second_hand_frame).GetAsMatrix4()
        """The second palm's frame (the tactile contact points') in the hand frame: rigid."""
        joints = [plant.GetJointByName(name) for name in arm_joints(second_hand)]
        self._second_arm_positions = np.array([joint.position_start() for joint in joints])
        self._second_arm_limits = (
            np.array([joint.position_lower_limits()[0] for joint in joints]),
            np.array([joint.position_upper_limits()[0] for joint in joints]))
        for role in ROLES:
            self.DeclareVectorInputPort(f"{role}_mode", 1)
            self.DeclareVectorInputPort(f"{role}_in_contact", 3)
            self.DeclareVectorInputPort(f"{role}_forces", 3)
            self.DeclareVectorInputPort(f"{role}_force_setpoints", 3)
        self.DeclareAbstractInputPort("X_H1O_true", AbstractValue.Make(RigidTransform()))
        self.DeclareVectorInputPort("second_contact_points", 9)
        self.DeclareVectorInputPort("q_measured", len(supervisor.q_home))
        self.DeclareAbstractInputPort("filtered_cloud", AbstractValue.Make(CloudResult()))
        self.DeclareAbstractInputPort("estimate", AbstractValue.Make(LocalizationEstimate()))
        unfitted = HandFit(np.zeros(3), 0, False, "not fitted")
        self.DeclareAbstractInputPort(
            "two_hand_fit", AbstractValue.Make(TwoHandFit(unfitted, unfitted)))
        self.DeclareAbstractInputPort(
            "selection",
            AbstractValue.Make(PoseSelection(-1, [], 0.0, [], np.zeros(7), np.zeros(7))),
        )
        self._state = self.DeclareAbstractState(AbstractValue.Make(supervisor.initial()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(supervisor.config.period, 0.0,
                                                   self._update)
        n = len(supervisor.q_home)
        # Every output is the state's (and the clock's): no direct feedthrough from the
        # sensors, whose readings reach it only through the periodic update.
        held = {self.all_state_ticket(), self.time_ticket()}
        self.DeclareVectorOutputPort("icub.desired_state", 2 * n, self._calc_desired,
                                     prerequisites_of_calc=held)
        self.DeclareVectorOutputPort(
            "first_command", 1, lambda c, o: o.SetAtIndex(0, float(self.state(c).first_command)),
            prerequisites_of_calc=held)
        self.DeclareVectorOutputPort(
            "second_command", 1,
            lambda c, o: o.SetAtIndex(0, float(self.state(c).second_command)),
            prerequisites_of_calc=held)
        self.DeclareVectorOutputPort("second_grip_strength", 1, self._calc_second_grip,
                                     prerequisites_of_calc=held)
        self.DeclareVectorOutputPort("second_hold_alpha", 1, self._calc_second_hold_alpha,
                                     prerequisites_of_calc=held)
        self.DeclareVectorOutputPort(
            "stage", 1, lambda c, o: o.SetAtIndex(0, float(self.state(c).stage)),
            prerequisites_of_calc=held)
        self.DeclareAbstractOutputPort(
            "state", lambda: AbstractValue.Make(supervisor.initial()),
            lambda c, o: o.set_value(self.state(c)), prerequisites_of_calc=held)

    def state(self, context: Context) -> SupervisorState:
        return context.get_abstract_state(self._state).get_value()

    def _touch(self, context: Context, role: str) -> Touch:
        mode = int(round(self.GetInputPort(f"{role}_mode").Eval(context)[0]))
        contact = self.GetInputPort(f"{role}_in_contact").Eval(context) > 0.5
        forces = self.GetInputPort(f"{role}_forces").Eval(context)
        setpoints = self.GetInputPort(f"{role}_force_setpoints").Eval(context)
        return Touch(
            stabilized=mode in STABILIZED,
            in_contact=tuple(bool(c) for c in contact),
            forces=tuple(float(f) for f in forces),
            setpoints=tuple(float(f) for f in setpoints),
        )

    def _plan(self, context: Context) -> Plan | None:
        perception = self.state(context).perception
        return perception.plan if perception is not None else None

    def _calc_second_grip(self, context: Context, output: BasicVector) -> None:
        plan = self._plan(context)
        output.SetAtIndex(0, plan.second_grip_strength if plan is not None else 0.0)

    def _calc_second_hold_alpha(self, context: Context, output: BasicVector) -> None:
        plan = self._plan(context)
        output.SetAtIndex(0, float(plan is not None and plan.second_holds_alpha))

    def gaze(self, q_reference: np.ndarray) -> np.ndarray:
        """Neck pitch and yaw that look at the object in the first hand at `q_reference`."""
        plant, context = self._plant, self._plant_context
        self._set_posture(q_reference)
        X_WH1 = self._first_hand_frame.CalcPoseInWorld(context)
        gaze_neck_angles(plant, context, X_WH1 @ self._gaze_offset, self._camera)
        return np.array(
            [plant.GetJointByName(name).get_angle(context) for name in controlled_joints()]
        )

    def perceive(self, context: Context, attempt: int) -> PerceptionResult:
        """Pull acquisition -> filter -> localization -> selection; time each stage.

        The record keeps the filtered cloud, the first hand's pose at the gaze that
        preceded it (for display) and the simulator's X_H1O ("X_H1O_true", for scoring
        only).
        """
        seconds = {}
        start = time.perf_counter()
        try:
            cloud = self.GetInputPort("filtered_cloud").Eval(context)
        except RuntimeError as error:
            return PerceptionResult(ok=False, reason=f"perception failed: {_first_line(error)}")
        seconds["perception"] = time.perf_counter() - start
        record = {
            "attempt": attempt,
            "seconds": seconds,
            "cloud": cloud,
            "X_WH1": self._first_hand_frame.CalcPoseInWorld(self._plant_context),
            "X_H1O_true": self.GetInputPort("X_H1O_true").Eval(context),
        }
        if not cloud.ok:
            return PerceptionResult(ok=False, reason=cloud.reason, record=record)
        if len(cloud) and int(np.max(cloud.colors)) < BLACK_LEVEL:
            return PerceptionResult(ok=False, reason="camera frame black", record=record)
        start = time.perf_counter()
        try:
            estimate = self.GetInputPort("estimate").Eval(context)
        except RuntimeError as error:
            return PerceptionResult(ok=False, reason=f"localization failed: {_first_line(error)}",
                                    record=record)
        seconds["localization"] = time.perf_counter() - start
        record["estimate"] = estimate
        if not estimate.ok:
            return PerceptionResult(ok=False, reason=estimate.reason, record=record)
        verdict = judge(estimate.mean_distance, cloud.points, estimate.X_H1O.GetAsMatrix4(),
                        self._distances, self._gate.max_mean_distance, self._gate.noise_ratio,
                        cloud.indices, self._camera.width)
        record["fit_distance"] = verdict.fit_distance
        record["cloud_noise"] = verdict.noise
        if not verdict.ok:
            return PerceptionResult(ok=False, reason=verdict.reason, record=record)
        start = time.perf_counter()
        try:
            selection = self.GetInputPort("selection").Eval(context)
        except RuntimeError as error:
            return PerceptionResult(ok=False, reason=f"pose selection failed: "
                                    f"{_first_line(error)}", record=record)
        seconds["pose_selection"] = time.perf_counter() - start
        record["selection"] = selection
        if selection.selected < 0:
            return PerceptionResult(ok=False, reason="no feasible candidate", record=record)
        s = self._supervisor
        best = selection.candidates[selection.selected]
        grip = 0.0
        if self._second_grip is not None:
            grip = self._second_grip(selection.second_moment_arm, best.finger_spread)
        plan = plan_from(
            selection, self._reference_posture(context), s.first_arm, s.second_arm, grip
        )
        if s.config.corrections.depth_margin > 0.0:
            plan, record["deeper"] = self.deepened(plan, estimate.X_H1O)
        record["second_grip_strength"] = grip
        return PerceptionResult(ok=True, plan=plan, record=record)

    def _set_posture(self, q: np.ndarray) -> None:
        """The supervisor's model plant at controlled-joint angles q (the encoders' model)."""
        for name, angle in zip(controlled_joints(), q, strict=True):
            self._plant.GetJointByName(name).set_angle(self._plant_context, float(angle))

    def correct(self, context: Context, plan: Plan) -> tuple[Plan, dict]:
        """The approach from the waypoint moved by the look at both hands (two_hand_fit, in
        H1), expressed in the world through the model's first hand at the final posture; the
        plan unchanged when the fits fail or the offset exceeds corrections.max_correction.
        The record: the offset (m, H1), the first hand's shift and both fits' inliers."""
        limit = self._supervisor.config.corrections.max_correction
        start = time.perf_counter()
        fit = self.GetInputPort("two_hand_fit").Eval(context)
        offset = fit.offset
        record = {
            "ok": fit.ok, "reason": fit.reason, "offset": offset.tolist(),
            "first_shift": fit.first.shift.tolist(),
            "first_rotation_deg": float(np.degrees(
                RigidTransform(fit.X_first).rotation().ToAngleAxis().angle())),
            "inliers": [fit.first.inliers, fit.second.inliers],
            "q_look": np.asarray(look_point(plan), dtype=float).tolist(),
        }
        if fit.ok and np.linalg.norm(offset) > limit:
            record["ok"] = False
            record["reason"] = (f"offset {1000 * np.linalg.norm(offset):.0f} mm beyond "
                                f"corrections.max_correction = {1000 * limit:.0f} mm")
        applied = plan
        if record["ok"]:
            self._set_posture(plan.q_final)
            delta_W = self._first_hand_frame.CalcPoseInWorld(
                self._plant_context).rotation().matrix() @ offset
            q_base = np.array(plan.q_final, dtype=float)
            arm = self._supervisor.second_arm
            applied = shifted_plan(plan, arm, lambda q_arm: shift_hand(
                q_arm, delta_W, lambda q: self._second_hand_pose(q_base, arm, q),
                lambda q: self._second_hand_jacobian(q_base, arm, q),
                *self._second_arm_limits))
        record["seconds"] = time.perf_counter() - start
        return applied, record

    def hand_move(self, q_start: np.ndarray, q_end: np.ndarray) -> np.ndarray:
        """The second hand's displacement (m, in the world, the encoders' model) between two
        controlled-joint targets."""
        self._set_posture(q_start)
        p_start = self._second_hand_frame.CalcPoseInWorld(self._plant_context).translation()
        self._set_posture(q_end)
        p_end = self._second_hand_frame.CalcPoseInWorld(self._plant_context).translation()
        return p_end - p_start

    def hand_travel(self, q_start: np.ndarray, q_end: np.ndarray) -> float:
        """The second hand's straight-line move between two controlled-joint targets (m, the
        encoders' model)."""
        return float(np.linalg.norm(self.hand_move(q_start, q_end)))

    def deepened(self, plan: Plan, X_H1O: RigidTransform) -> tuple[Plan, float]:
        """The plan with the second hand's grasp pose (and the retreat posture's second arm)
        moved corrections.deeper_by further along the straight line from its pose at the
        approach's last via point (or the waypoint) to the grasp pose, its orientation kept;
        the room is the least distance of the palm's face to the estimated object (the
        estimate X_H1O carried by the encoders' model) at the grasp pose, a lower bound of
        its clearance along any direction (unsigned: the selection keeps the open hand
        outside the estimate). Returns the plan and how much deeper (m)."""
        margin = self._supervisor.config.corrections.depth_margin
        if self._second_palm is None or self._distances is None:
            return plan, 0.0
        X_H2O = self.planned_object(plan, X_H1O, plan.q_final)
        palm_O = (self._second_palm - X_H2O[:3, 3]) @ X_H2O[:3, :3]
        extra = deeper_by(float(np.min(self._distances.distances(palm_O))), margin)
        if extra <= 0.0:
            return plan, 0.0
        move = self.hand_move(look_point(plan), plan.q_final)
        direction = move / np.linalg.norm(move)
        q_base = np.array(plan.q_final, dtype=float)
        arm = self._supervisor.second_arm
        q_final = q_base.copy()
        q_final[arm] = shift_hand(q_base[arm], extra * direction,
                                  lambda q: self._second_hand_pose(q_base, arm, q),
                                  lambda q: self._second_hand_jacobian(q_base, arm, q),
                                  *self._second_arm_limits)
        q_retreat = None if plan.q_retreat is None else np.array(plan.q_retreat, dtype=float)
        if q_retreat is not None:
            q_retreat[arm] = q_final[arm]
        return dataclasses.replace(plan, q_final=q_final, q_retreat=q_retreat), extra

    def planned_object(self, plan: Plan, X_H1O: RigidTransform, q: np.ndarray) -> np.ndarray:
        """The object where the plan puts it, seen from the second hand at q (4x4 X_H2O, the
        encoders' model): the estimate X_H1O carried by the first hand at q_final."""
        self._set_posture(plan.q_final)
        X_WH1 = self._first_hand_frame.CalcPoseInWorld(self._plant_context).GetAsMatrix4()
        self._set_posture(q)
        X_WH2 = self._second_hand_frame.CalcPoseInWorld(self._plant_context).GetAsMatrix4()
        return np.linalg.inv(X_WH2) @ X_WH1 @ X_H1O.GetAsMatrix4()

    def recentre(self, context: Context, plan: Plan, q_now: np.ndarray, second: Touch
                 ) -> tuple[Plan, np.ndarray, dict]:
        """The grasp pose moved by the second hand's first contacts: the planned object (the
        estimate X_H1O carried by the model's hands at q_final, seen from the second hand
        at q_now) against the sensed contact points (corrections.recentre_offset), never
        the simulator's object; and q_from, q_now with the hand moved by that offset plus
        corrections.touch_clearance along the mean planned normal (off the surface) of the
        touching fingertips the offset believes (within touch_max_correction of the plan).
        The record: the offset and the step (m, second hand frame at the grasp pose), where
        the plan put the object in that frame before the move ("intended", m), each touching
        fingertip's distance outside the planned surface."""
        corrections = self._supervisor.config.corrections
        if self._distances is None:
            return plan, q_now, {"offset": [0.0, 0.0, 0.0],
                                 "reason": "no object distance model"}
        start = time.perf_counter()
        estimate = self.state(context).perception.record["estimate"]
        X_H2O = self.planned_object(plan, estimate.X_H1O, q_now)
        self._set_posture(plan.q_final)
        X_WH2_final = self._second_hand_frame.CalcPoseInWorld(
            self._plant_context).GetAsMatrix4()
        points_P = self.GetInputPort("second_contact_points").Eval(context).reshape(3, 3)
        points_H2 = points_P @ self._X_H2P[:3, :3].T + self._X_H2P[:3, 3]
        p_O = (points_H2 - X_H2O[:3, 3]) @ X_H2O[:3, :3]
        closest_O, normals_O = self._distances.closest_points_and_normals(p_O)
        planned_H2 = closest_O @ X_H2O[:3, :3].T + X_H2O[:3, 3]
        normals_H2 = normals_O @ X_H2O[:3, :3].T
        touching = second.contacts(corrections.contact_force)
        offset_H2 = recentre_offset(points_H2, planned_H2, normals_H2, touching,
                                    np.asarray(corrections.touch_axes),
                                    corrections.touch_max_correction)
        outside = np.einsum("ij,ij->i", normals_H2, points_H2 - planned_H2)
        believed = touching & (np.abs(np.nan_to_num(outside, nan=np.inf))
                               <= corrections.touch_max_correction)
        step_H2 = offset_H2 + corrections.touch_clearance * off_surface(normals_H2, believed)
        q_base = np.array(plan.q_final, dtype=float)
        arm = self._supervisor.second_arm

        def shift(q_arm: np.ndarray, offset: np.ndarray) -> np.ndarray:
            return shift_hand(q_arm, X_WH2_final[:3, :3] @ offset,
                              lambda q: self._second_hand_pose(q_base, arm, q),
                              lambda q: self._second_hand_jacobian(q_base, arm, q),
                              *self._second_arm_limits)

        applied = shifted_plan(plan, arm, lambda q_arm: shift(q_arm, offset_H2))
        q_from = np.array(q_now, dtype=float)
        q_from[arm] = shift(q_from[arm], step_H2)
        intended = self.planned_object(plan, estimate.X_H1O, plan.q_final)[:3, 3]
        record = {"offset": offset_H2.tolist(), "step": step_H2.tolist(),
                  "intended": intended.tolist(),
                  "outside_mm": [round(1000 * float(d), 2) if hit else None
                                 for d, hit in zip(outside, touching, strict=True)],
                  "seconds": time.perf_counter() - start}
        return applied, q_from, record

    def _second_hand_pose(self, q_base: np.ndarray, arm: np.ndarray, q_arm: np.ndarray
                          ) -> np.ndarray:
        q = q_base.copy()
        q[arm] = q_arm
        self._set_posture(q)
        return self._second_hand_frame.CalcPoseInWorld(self._plant_context).GetAsMatrix4()

    def _second_hand_jacobian(self, q_base: np.ndarray, arm: np.ndarray, q_arm: np.ndarray
                              ) -> np.ndarray:
        """The second hand's (6, 7) spatial Jacobian in the world wrt its arm's angles."""
        self._second_hand_pose(q_base, arm, q_arm)
        world = self._plant.world_frame()
        J = self._plant.CalcJacobianSpatialVelocity(
            self._plant_context, JacobianWrtVariable.kQDot, self._second_hand_frame,
            np.zeros(3), world, world)
        return J[:, self._second_arm_positions]

    def _reference_posture(self, context: Context) -> np.ndarray:
        state = self.state(context)
        return state.segments[-1].q_end if state.segments else self._supervisor.q_home

    def _update(self, context: Context, state: State) -> None:
        current = self.state(context)
        if current.finished:
            return
        updated = self._supervisor.step(
            current,
            context.get_time(),
            self._touch(context, "first"),
            self._touch(context, "second"),
            _Services(self, context),
            self.GetInputPort("q_measured").Eval(context),
        )
        state.get_mutable_abstract_state(int(self._state)).set_value(updated)

    def _calc_desired(self, context: Context, output: BasicVector) -> None:
        state = self.state(context)
        q, v = evaluate(state.segments, self._supervisor.q_home, context.get_time())
        output.SetFromVector(np.concatenate([q, v]))
