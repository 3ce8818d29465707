"""The scenario: every knob of a simulated handover, loaded from YAML.

A `Scenario` is a dataclass read with Drake's `yaml_load_typed`, so a YAML
file names only what differs from the defaults. Default scenarios live in
models/scenarios/*.scenario.yaml. Unknown keys, objects and values get a
one-line :class:`UserInputError` listing the valid choices.
"""

import dataclasses
import math
from pathlib import Path

from pydrake.common.yaml import yaml_load_typed

from handover_drake.errors import UserInputError
from handover_drake.grasp.controllers import ObjectPositionPIDConfig
from handover_drake.grasp.stabilizer import GraspStabilizerConfig
from handover_drake.handover.supervisor import PerceptionGate, SupervisorConfig
from handover_drake.localization.mupf import MupfConfig
from handover_drake.objects import MODELS_DIR, load_object, registered_objects
from handover_drake.perception.config import PerceptionConfig
from handover_drake.pose_selection.system import PoseSelectionConfig
from handover_drake.station.camera import CameraConfig
from handover_drake.station.hands import HandConfig
from handover_drake.station.icub import SIDES, IcubConfig
from handover_drake.station.placement import INITIAL_POSES

SCENARIOS_DIR = MODELS_DIR / "scenarios"
GRASPS = ("lateral", "top", "bottom")
CONTACT_MODELS = ("point", "hydroelastic_with_fallback")
CONTACT_APPROXIMATIONS = ("sap", "lagged", "similar")


@dataclasses.dataclass
class NoiseConfig:
    """Sensor noise and model variation, all zero by default (a perfect simulator).

    The errors behind the paper's failures (Sec. 4, Tables 3-4: "errors in kinematics of the
    robot and noise in the point cloud", slippery surfaces). Everything but the depth and
    tactile noise is drawn once per trial from the scenario's seed
    (:func:`handover_drake.station.noise.draw_noise`); the experiments' realistic profile is
    handover_drake/experiments/realistic.scenario.yaml.
    """

    depth_std: float = 0.0
    """Standard deviation of the additive Gaussian noise on every depth pixel (m)."""
    depth_std_per_z2: float = 0.0
    """Stereo-like depth noise: each pixel's independent Gaussian error has standard deviation
    this times its depth squared (1/m), as a disparity error does (docs/references.md)."""
    depth_warp_per_z2: float = 0.0
    """Stereo-like low-frequency warp of the depth image: a smooth Gaussian field of standard
    deviation this times each pixel's depth squared (1/m)."""
    depth_warp_length: float = 0.0
    """Correlation length of that warp (px): its correlation between two pixels r apart is
    exp(-r^2 / (2 length^2)); must be positive when depth_warp_per_z2 is."""
    depth_hole_jump: float = 0.0
    """Holes at depth edges: pixels next to a neighbour whose true depth differs by more than
    this (m) have no depth (0: no holes)."""
    depth_hole_radius: float = 0.0
    """Pixels within this many pixels (Chebyshev distance) of such an edge have no depth too."""
    calibration_translation_std: float = 0.0
    """Camera-to-arm calibration error: standard deviation of each component of a fixed
    translation between the true camera frame and the one perception uses (m)."""
    calibration_rotation_std: float = 0.0
    """Camera-to-arm calibration error: standard deviation of each component of the
    rotation vector of that fixed error (rad)."""
    encoder_std: float = 0.0
    """Joint encoder error: standard deviation of a fixed offset on each controlled joint
    (torso, neck, arms; rad). The joint servos track the reading, so the joints stop `offset`
    short of every command while the reading the pipeline sees equals the command."""
    arm_joint_offset_std: float = 0.0
    """Kinematic error of each arm: standard deviation of a fixed offset on each of its seven
    joints (rad), added to encoder_std's and applied the same way."""
    tactile_std: float = 0.0
    """Standard deviation of the Gaussian noise on each fingertip force reading (N), both
    hands (grasp.tactile.TactileConfig.noise_std)."""
    friction_variation: float = 0.0
    """The object's friction coefficient is its YAML value times a uniform draw in
    [1 - v, 1 + v]."""
    mass_variation: float = 0.0
    """The object's mass (and inertia) is its YAML value times a uniform draw in
    [1 - v, 1 + v]; the controllers keep the nominal mass."""


@dataclasses.dataclass
class Scenario:
    """One handover setup (see models/scenarios/default.scenario.yaml)."""

    object: str = "sugar_box"
    """A registered object name or the path of an object YAML file."""
    first_hand: str = "left"
    """The hand that holds the object first: left or right."""
    grasp: str = "lateral"
    """How the first hand holds the object: lateral, top or bottom (Table 3)."""
    initial_pose: str = "a"
    """Table 5's initial pose (a)-(f): the in-hand grasp tilted about the pinch axis
    (station.placement.INITIAL_POSES)."""
    time_step: float = 0.002
    """Discrete MultibodyPlant step (s); 2 ms held fingertip grasps here (facts.md)."""
    contact_model: str = "hydroelastic_with_fallback"
    """Patches where a compliant hydroelastic geometry meets a rigid one (the fingertips on the
    object, HandConfig.fingertip_hydroelastic_modulus), points elsewhere; "point": points
    everywhere."""
    discrete_contact_approximation: str = "sap"
    squeeze_effort: float = 0.0
    """Proximal effort of the simple finger closing used by `handover sim` (N m);
    0 means from the object's mass m: 0.5 N m plus 3 N m/kg above 0.5 kg (tuned
    here: 0.5 N m held four of the five objects best, the 0.6 kg mustard bottle
    fell at 0.5 and held at 0.8)."""
    distal_angle: float = 0.3
    """Initial distal joint angle of the fingers (rad)."""
    seed: int = 0
    stabilization: bool = True
    """Tactile grasp stabilization (Sec. 3.1); False is the paper's baseline (Table 1): each
    finger closes until contact or stall, then holds the angle it reached (grasp.baseline).
    It sets grasp_controller.stabilization."""
    grasp_controller: GraspStabilizerConfig = dataclasses.field(
        default_factory=lambda: GraspStabilizerConfig(
            object_position=ObjectPositionPIDConfig(grip_strength=0.0)))
    """The first hand's grasp stabilizer (`handover hold`). Its hand geometry (thumb_base,
    middle_base, open angles, effort limit) is set from `hand`; grip_strength 0 means twice the
    static minimum from the object's weight and friction."""
    noise: NoiseConfig = dataclasses.field(default_factory=NoiseConfig)
    icub: IcubConfig = dataclasses.field(default_factory=IcubConfig)
    hand: HandConfig = dataclasses.field(default_factory=HandConfig)
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    perception: PerceptionConfig = dataclasses.field(default_factory=PerceptionConfig)
    localization: MupfConfig = dataclasses.field(default_factory=MupfConfig)
    pose_selection: PoseSelectionConfig = dataclasses.field(default_factory=PoseSelectionConfig)
    supervisor: SupervisorConfig = dataclasses.field(default_factory=SupervisorConfig)
    perception_gate: PerceptionGate = dataclasses.field(default_factory=PerceptionGate)
    """Point cloud acquisition and filtering (Sec. 3.2); cloud_filter.method: color|kinematic."""

    @property
    def second_hand(self) -> str:
        return "right" if self.first_hand == "left" else "left"

    @property
    def initial_tilt(self) -> float:
        """The tilt of the initial pose about the pinch axis (rad)."""
        return math.radians(INITIAL_POSES[self.initial_pose])


def _choice(field: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise UserInputError(f"{field} '{value}' is not valid; choose one of {', '.join(choices)}")


def validate(scenario: Scenario) -> Scenario:
    """Check every choice of a scenario; returns it unchanged or raises UserInputError."""
    load_object(scenario.object)
    _choice("first_hand", scenario.first_hand, SIDES)
    _choice("grasp", scenario.grasp, GRASPS)
    _choice("initial_pose", scenario.initial_pose, tuple(INITIAL_POSES))
    _choice("contact_model", scenario.contact_model, CONTACT_MODELS)
    _choice(
        "discrete_contact_approximation",
        scenario.discrete_contact_approximation,
        CONTACT_APPROXIMATIONS,
    )
    if scenario.squeeze_effort < 0:
        raise UserInputError(f"squeeze_effort must be >= 0, got {scenario.squeeze_effort}")
    if not scenario.time_step > 0:
        raise UserInputError(f"time_step must be positive, got {scenario.time_step}")
    for field in dataclasses.fields(NoiseConfig):
        value = getattr(scenario.noise, field.name)
        if value < 0:
            raise UserInputError(f"noise.{field.name} must be >= 0, got {value}")
    if scenario.noise.depth_warp_per_z2 > 0 and not scenario.noise.depth_warp_length > 0:
        raise UserInputError("noise.depth_warp_length must be positive with depth_warp_per_z2")
    for name in ("friction_variation", "mass_variation"):
        value = getattr(scenario.noise, name)
        if value >= 1:
            raise UserInputError(f"noise.{name} must be below 1, got {value}")
    scenario.perception.validate()
    return scenario


def load_scenario(path: str | Path | None = None, **overrides: object) -> Scenario:
    """Load a scenario file (default: models/scenarios/default.scenario.yaml).

    Keyword overrides replace top-level fields after loading, e.g.
    ``load_scenario(object="little_cup", first_hand="right")``.
    """
    path = Path(path) if path is not None else SCENARIOS_DIR / "default.scenario.yaml"
    if not path.is_file():
        raise UserInputError(f"scenario file {path} does not exist")
    try:
        scenario = yaml_load_typed(schema=Scenario, filename=str(path))
    except (RuntimeError, ValueError, TypeError, AssertionError) as error:
        message = str(error).splitlines()[0]
        fields = ", ".join(f.name for f in dataclasses.fields(Scenario))
        raise UserInputError(f"{path}: {message} (valid top-level keys: {fields})") from None
    for key, value in overrides.items():
        if key not in {f.name for f in dataclasses.fields(Scenario)}:
            raise UserInputError(f"unknown scenario field '{key}'")
        if value is not None:
            setattr(scenario, key, value)
    return validate(scenario)


def object_choices() -> str:
    """The registered object names, for help texts."""
    return ", ".join(registered_objects())
