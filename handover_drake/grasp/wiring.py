"""The grasp systems of one hand wired to the station, and the giver's support.

:func:`add_hand_controller` puts a hand's TactileSensor (fingertip forces in
the palm frame) and GraspStabilizer (Fig. 2) in a builder next to the station
and connects them to that hand's ports; the stabilizer's "command" input is
left for the caller (a constant, or the handover supervisor).

:class:`WeightSupport` is the person who gives the robot the object: it holds
the object's weight at its centre of mass until the first hand has closed on
it (the approach of Sec. 3.1 has ended) and `hold` seconds more.
"""

import copy
import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, LeafSystem, State
from pydrake.systems.primitives import ConstantVectorSource, MatrixGain

from handover_drake.errors import UserInputError
from handover_drake.grasp.config import MAX_FIRST_GRIP
from handover_drake.grasp.controllers import FINGERS, GRAVITY, required_grip_strength
from handover_drake.grasp.gmm import GraspGMM
from handover_drake.grasp.stabilizer import GraspMode, GraspStabilizerConfig
from handover_drake.grasp.systems import GraspStabilizer, TactileSensor
from handover_drake.grasp.tactile import TactileConfig
from handover_drake.objects import ObjectModel
from handover_drake.scenario import Scenario
from handover_drake.station.builder import OPEN_PROXIMAL, Station
from handover_drake.station.hands import (
    HandConfig,
    finger_base,
    fingertip_body,
    joint_names,
    model_name,
    pinch_aperture,
    proximal_selector,
)
from handover_drake.station.icub import SIDES, prefix
from handover_drake.station.placement import (
    is_fingertip_pinch,
    pinch_geometry,
    start_pose,
    touching_angles,
)

APPROACH_GAP = 0.1
"""The first hand's proximal joints start this much [rad] more open than touching."""
GRIP_SAFETY = {"first": 2.0, "second": 3.0}
"""Automatic grip strength: this multiple of the static minimum m g / (2 mu), per hand role:
about 2x holds a grasp (docs/references.md#squeeze-that-held) without a squeeze that turns
the object, and the second hand, which carries the object alone, needs 3x (see
docs/decisions.md, "Grip strength from the weight's moment about the pinch axis")."""
MOMENT_SAFETY = {"first": 1.0, "second": 1.5}
"""This multiple, per hand role, of the grip that holds the weight's moment about the pinch axis
(required_grip_strength): a pinch far from the centre of mass drops the object below the
moment's grip, and the second hand needs a margin over it that the first hand's short lever
arms do not (see docs/decisions.md, "Grip strength from the weight's moment about the pinch
axis")."""
MIN_GRIP = 1.5
"""N: the automatic grip strength is at least this, because a light object's own weight asks
too little of a fingertip pinch to hold it against the disturbances of a handover (see
docs/decisions.md, "Grip floor 1.5 N")."""


def automatic_grip_strength(
    model: ObjectModel, role: str, moment_arm: float = 0.0, finger_spread: float = 1.0
) -> float:
    """The grip strength g [N] of a hand in `role` ("first", "second").

    GRIP_SAFETY[role] times the two-pad minimum m g / (2 mu); for a pinch
    whose weight has a moment arm `moment_arm` [m] about the pinch axis
    (fingers `finger_spread` [m] apart), at least MOMENT_SAFETY[role] times
    :func:`~handover_drake.grasp.controllers.required_grip_strength` with that
    moment; never below MIN_GRIP, and for the first hand never above MAX_FIRST_GRIP.
    """
    mass, friction = model.spec.mass, model.spec.friction
    g = GRIP_SAFETY[role] * required_grip_strength(mass, friction)
    if moment_arm > 0.0:
        g = max(g, MOMENT_SAFETY[role] * required_grip_strength(
            mass, friction, moment_arm, finger_spread))
    if role == "first":
        g = min(g, MAX_FIRST_GRIP)
    return max(MIN_GRIP, g)


def grip_shortfall(model: ObjectModel, max_grip: float = MAX_FIRST_GRIP) -> str:
    """Why no pinch can carry the object's weight, in one line ('' when one can): the least
    grip that holds it, m g / (2 mu) (required_grip_strength, no moment arm), above
    `max_grip` [N], by default MAX_FIRST_GRIP, the strongest grip the first hand's controller
    asks. The one mass rule of the named grasps and of the grasp synthesis."""
    mass, friction = model.spec.mass, model.spec.friction
    if required_grip_strength(mass, friction) <= max_grip:
        return ""
    most = 2.0 * friction * max_grip / GRAVITY
    return (f"mass {mass:g} kg with friction {friction:g} needs more grip than the hand's "
            f"{max_grip:g} N; give at most {most:.2f} kg (or more friction)")


def check_holdable(model: ObjectModel, hand: HandConfig) -> None:
    """Raise UserInputError unless the hands can pinch and carry the object in a named grasp.

    The named in-hand grasps (station.placement) and the generic candidates pinch the object
    across x_O (the hand's f), so its width there must be at most the pinch aperture; and its
    weight must pass :func:`grip_shortfall`. (`--grasp auto` checks the narrowest graspable
    width instead: pose_selection.synthesis.check_graspable.)
    """
    source = model.yaml_path
    shortfall = grip_shortfall(model)
    if shortfall:
        raise UserInputError(f"{source}: {shortfall}")
    width = float(model.dimensions[0])
    aperture = pinch_aperture(hand)
    if width > aperture:
        raise UserInputError(
            f"{source}: the object is {width:.3f} m wide along its x axis, the hand pinches at "
            f"most {aperture:.3f} m; turn the mesh so a side narrower than that is along x, "
            f"or use --grasp auto"
        )


def stabilizer_config(scenario: Scenario, model: ObjectModel, side: str) -> GraspStabilizerConfig:
    """scenario.grasp_controller for the hand `side`: its geometry (points A, B of Fig. 3 in the
    palm frame), its effort limit and joint damping, the on/off switch and the grip strength
    filled in.

    The automatic grip strength of the first hand counts the moment of the weight about its
    pinch of the object at the scenario's grasp and initial pose; the second hand's is the
    weight-only value here (the handover supervisor sets it per selected pose)."""
    hand = scenario.hand
    config = copy.deepcopy(scenario.grasp_controller)
    config.stabilization = scenario.stabilization
    config.effort_limit = hand.effort_limit
    config.approach.damping_compensation = hand.joint_damping
    config.open_proximal = [OPEN_PROXIMAL] * 3
    config.open_non_proximal = [scenario.distal_angle] * 3
    config.thumb_base = finger_base(hand, side, "thumb").tolist()
    config.middle_base = finger_base(hand, side, "middle").tolist()
    if config.object_position.grip_strength <= 0.0:
        if side == scenario.first_hand:
            X_HO = start_pose(model, hand, side, scenario.grasp, scenario.initial_tilt,
                              scenario.in_hand_pose)
            arm, spread = pinch_geometry(
                hand, side, touching_angles(model, hand, side, X_HO, scenario.distal_angle),
                scenario.distal_angle, X_HO.multiply(model.center_of_mass),
            )
            grip = automatic_grip_strength(model, "first", arm, spread)
        else:
            grip = automatic_grip_strength(model, "second")
        config.object_position.grip_strength = grip
    return config


@dataclasses.dataclass(frozen=True)
class HandController:
    """One hand's grasp systems in a builder."""

    side: str
    tactile: TactileSensor
    stabilizer: GraspStabilizer
    config: GraspStabilizerConfig
    holds_alpha: bool = False
    """The stabilizer's hold_alpha input is wired to 1 (the first hand pinching with its
    fingertips alone)."""


def add_hand_controller(
    builder: DiagramBuilder,
    station_system: Diagram,
    station: Station,
    side: str,
    gmm: GraspGMM | None = None,
) -> HandController:
    """Tactile sensor and grasp stabilizer of hand `side`, driving its finger ports.

    The first hand holds alpha_o and its distal joints when it starts with a fingertip
    pinch (:func:`..station.placement.is_fingertip_pinch`): the GMM's targets are learnt
    from palm grasps, and its distal targets squeeze a pinched object out of the hand (see
    docs/decisions.md, "The first hand's fingertip pinch holds alpha_o"). The second hand's
    hold_alpha is the handover supervisor's to set."""
    plant, scenario = station.plant, station.scenario
    config = stabilizer_config(scenario, station.object_model, side)
    hand = station.hands[side]
    name = model_name(side)
    tips = [plant.GetBodyByName(fingertip_body(side, f), hand).index() for f in FINGERS]
    palm = plant.GetBodyByName(f"{prefix(side)}_palm", hand).index()
    noise = TactileConfig(noise_std=scenario.noise.tactile_std,
                          seed=2 * scenario.seed + SIDES.index(side))
    tactile = builder.AddSystem(TactileSensor(plant, tips, noise, reference_body=palm))
    tactile.set_name(f"{name}.tactile")
    builder.Connect(
        station_system.GetOutputPort("contact_results"), tactile.GetInputPort("contact_results")
    )
    builder.Connect(station_system.GetOutputPort("body_poses"), tactile.GetInputPort("body_poses"))
    stabilizer = builder.AddSystem(GraspStabilizer(config, gmm))
    stabilizer.set_name(f"{name}.stabilizer")
    for port in ("force_magnitudes", "contact_points", "in_contact"):
        builder.Connect(tactile.GetOutputPort(port), stabilizer.GetInputPort(port))
    proximal = builder.AddSystem(MatrixGain(proximal_selector(plant, hand, side)))
    proximal.set_name(f"{name}.proximal_positions")
    builder.Connect(station_system.GetOutputPort(f"{name}.state"), proximal.get_input_port())
    builder.Connect(proximal.get_output_port(), stabilizer.GetInputPort("proximal_positions"))
    builder.Connect(
        stabilizer.GetOutputPort("finger_effort"),
        station_system.GetInputPort(f"{name}.finger_effort"),
    )
    builder.Connect(
        stabilizer.GetOutputPort("distal_targets"),
        station_system.GetInputPort(f"{name}.distal_targets"),
    )
    model = station.object_model
    holds_alpha = side == scenario.first_hand and is_fingertip_pinch(
        model, scenario.hand, side, start_pose(model, scenario.hand, side, scenario.grasp,
                                               scenario.initial_tilt, scenario.in_hand_pose))
    if holds_alpha:
        hold = builder.AddSystem(ConstantVectorSource([1.0]))
        hold.set_name(f"{name}.hold_alpha")
        builder.Connect(hold.get_output_port(), stabilizer.GetInputPort("hold_alpha"))
    return HandController(side, tactile, stabilizer, config, holds_alpha)


class WeightSupport(LeafSystem):
    """A force cancelling the object's weight at its centre of mass, until released.

    Input "mode" (1): the first hand's GraspMode. The support lets go `hold`
    seconds after that mode first leaves OPEN and APPROACH. Output
    "spatial_forces": the list for the plant's applied_spatial_force input.
    """

    def __init__(self, plant: MultibodyPlant, body_index: int, p_BoBcm_B: np.ndarray,
                 hold: float, period: float = 0.01):
        super().__init__()
        body = plant.get_body(BodyIndex(body_index))
        self._force = ExternallyAppliedSpatialForce()
        self._force.body_index = body.index()
        self._force.p_BoBq_B = np.asarray(p_BoBcm_B, dtype=float)
        weight = body.default_mass() * plant.gravity_field().gravity_vector()
        self._force.F_Bq_W = SpatialForce(np.zeros(3), -weight)
        self._hold = hold
        self.DeclareVectorInputPort("mode", 1)
        self._release = self.DeclareDiscreteState([np.inf])
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
        )

    def release_time(self, context: Context) -> float:
        return float(context.get_discrete_state(self._release).GetAtIndex(0))

    def _update(self, context: Context, state: State) -> None:
        mode = int(round(self.get_input_port().Eval(context)[0]))
        closed = mode not in (int(GraspMode.OPEN), int(GraspMode.APPROACH))
        if closed and self.release_time(context) == np.inf:
            state.get_mutable_discrete_state(self._release).SetAtIndex(
                0, context.get_time() + self._hold
            )

    def _calc(self, context: Context, output: AbstractValue) -> None:
        supporting = context.get_time() < self.release_time(context)
        output.set_value([self._force] if supporting else [])


def set_grasp_start(station: Station, context: Context, jitter: float) -> None:
    """First hand APPROACH_GAP short of touching the object, second hand open, distal joints at
    the scenario's angle; the object shifted by a uniform draw in [-jitter, jitter] [m] along
    each hand axis, seeded by scenario.seed."""
    plant, scenario = station.plant, station.scenario
    if jitter > 0.0:
        body = plant.get_body(BodyIndex(station.object_body_index))
        X_WO = plant.GetFreeBodyPose(context, body)
        X_WH = plant.GetBodyByName(f"{prefix(scenario.first_hand)}_palm").EvalPoseInWorld(context)
        shift = np.random.default_rng(scenario.seed).uniform(-jitter, jitter, 3)
        plant.SetFreeBodyPose(context, body, RigidTransform(
            X_WO.rotation(), X_WO.translation() + X_WH.rotation() @ shift))
    X_HO = station.X_H1O_start
    touching = touching_angles(station.object_model, scenario.hand, scenario.first_hand, X_HO,
                               scenario.distal_angle)
    for side in station.hands:
        proximal = (touching - APPROACH_GAP if side == scenario.first_hand
                    else np.full(3, OPEN_PROXIMAL))
        for name, angle in zip(joint_names(side, "proximal"), proximal, strict=True):
            plant.GetJointByName(name).set_angle(context, float(angle))
        for name in joint_names(side, "distal"):
            plant.GetJointByName(name).set_angle(context, scenario.distal_angle)
