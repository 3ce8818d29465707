"""The scenario: every knob of a simulated handover, loaded from YAML.

A `Scenario` is a dataclass read with Drake's `yaml_load_typed`, so a YAML file names only
what differs from the defaults; default scenarios live in models/scenarios/*.scenario.yaml.
It gathers the stages' config modules only (station, grasp, perception, localization, pose
selection, handover), none of their systems, so that every stage may import it. Bad keys,
objects and values get a one-line :class:`UserInputError` naming the field and the choices.
"""

import dataclasses
import math
from pathlib import Path

from pydrake.multibody.plant import MultibodyPlantConfig

from handover_drake.errors import UserInputError, load_yaml_file
from handover_drake.grasp.config import GraspStabilizerConfig, ObjectPositionPIDConfig
from handover_drake.handover.config import PerceptionGate, SupervisorConfig
from handover_drake.localization.config import MupfConfig
from handover_drake.objects import MODELS_DIR, load_object, registered_objects
from handover_drake.perception.config import PerceptionConfig
from handover_drake.pose_selection.config import PoseSelectionConfig
from handover_drake.station.config import (
    INITIAL_POSES,
    SIDES,
    FaultConfig,
    HandConfig,
    HeadCameraConfig,
    IcubConfig,
    NoiseConfig,
)

SCENARIOS_DIR = MODELS_DIR / "scenarios"
GRASPS = ("lateral", "top", "bottom", "auto")
CONTACT_MODELS = ("point", "hydroelastic_with_fallback")
CONTACT_APPROXIMATIONS = ("sap", "lagged", "similar")
PLANT_FIELDS = tuple(field.name for field in MultibodyPlantConfig.__fields__)
"""Drake's plant settings, set under `plant:` (top-level keys in older scenario files)."""


def _plant_config() -> MultibodyPlantConfig:
    """A 2 ms discrete plant with SAP on hydroelastic-with-fallback contact: the step that
    holds fingertip grasps (docs/references.md#time-step-and-contact-solver). Its contact
    results are computed when read, not sampled at every step: sampling computed the reaction
    forces of every joint at each step although nothing reads them (docs/decisions.md, "The
    station's real-time factor with an object held")."""
    return MultibodyPlantConfig(
        time_step=0.002,
        contact_model="hydroelastic_with_fallback",
        discrete_contact_approximation="sap",
        use_sampled_output_ports=False,
    )


def _choice(field: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise UserInputError(f"{field} '{value}' is not valid; choose one of {', '.join(choices)}")


@dataclasses.dataclass
class Scenario:
    """One handover setup (see models/scenarios/default.scenario.yaml)."""

    object: str = "sugar_box"
    """A registered object name or the path of an object YAML file."""
    first_hand: str = "left"
    """The hand that holds the object first: left or right."""
    grasp: str = "lateral"
    """How the first hand holds the object: lateral, top or bottom (Table 3), or auto (the
    synthesized grasp that leaves the second hand the most grasps, placed at in_hand_pose;
    the CLI's default for an object YAML file)."""
    in_hand_pose: list[float] = dataclasses.field(default_factory=list)
    """X_H1O of grasp auto: xyz (m) then rpy (rad) of the object in the first hand; empty
    until the CLI fills it from the grasp synthesis
    (pose_selection.first_grasp.first_hand_grasp), or given here to fix the grasp."""
    initial_pose: str = "a"
    """Table 5's initial pose (a)-(f): the in-hand grasp tilted about the pinch axis
    (station.config.INITIAL_POSES)."""
    plant: MultibodyPlantConfig = dataclasses.field(default_factory=_plant_config)
    """Drake's plant settings. contact_model: point or hydroelastic_with_fallback (patches
    where a compliant hydroelastic fingertip, HandConfig.fingertip_hydroelastic_modulus,
    meets the rigid object; points elsewhere); discrete_contact_approximation: sap, lagged or
    similar; time_step > 0 (s)."""
    squeeze_effort: float = 0.0
    """Proximal effort of the simple finger closing used by `handover sim` (N m); 0 means
    from the object's mass m: 0.5 N m plus 3 N m/kg above 0.5 kg, fitted to the efforts that
    held the five objects (see docs/decisions.md, "The station demo's squeeze effort
    grows with the mass")."""
    distal_angle: float = 0.3
    """Initial distal joint angle of the fingers (rad)."""
    seed: int = 0
    """Seed of every per-trial draw (noise, grasp start jitter)."""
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
    camera: HeadCameraConfig = dataclasses.field(default_factory=HeadCameraConfig)
    perception: PerceptionConfig = dataclasses.field(default_factory=PerceptionConfig)
    """Point cloud acquisition and filtering (Sec. 3.2); cloud_filter.method: color|kinematic."""
    localization: MupfConfig = dataclasses.field(default_factory=MupfConfig)
    pose_selection: PoseSelectionConfig = dataclasses.field(default_factory=PoseSelectionConfig)
    supervisor: SupervisorConfig = dataclasses.field(default_factory=SupervisorConfig)
    perception_gate: PerceptionGate = dataclasses.field(default_factory=PerceptionGate)
    faults: list[FaultConfig] = dataclasses.field(default_factory=list)
    """Faults injected into the simulated pipeline (station.config.FAULT_KINDS); none by
    default."""

    @property
    def second_hand(self) -> str:
        return "right" if self.first_hand == "left" else "left"

    @property
    def initial_tilt(self) -> float:
        """The tilt of the initial pose about the pinch axis (rad)."""
        return math.radians(INITIAL_POSES[self.initial_pose])

    def validate(self) -> None:
        """Check every field, the stages' configs included; raise UserInputError naming it."""
        load_object(self.object)
        _choice("first_hand", self.first_hand, SIDES)
        _choice("grasp", self.grasp, GRASPS)
        _choice("initial_pose", self.initial_pose, tuple(INITIAL_POSES))
        if len(self.in_hand_pose) not in (0, 6) or not all(
                math.isfinite(v) for v in self.in_hand_pose):
            raise UserInputError(
                f"in_hand_pose needs 6 finite numbers (xyz m, rpy rad), got {self.in_hand_pose}")
        if self.grasp == "auto" and self.initial_tilt != 0.0:
            raise UserInputError(
                f"initial_pose '{self.initial_pose}' tilts a named grasp (lateral, top, bottom); "
                "grasp auto takes a tilt-free initial pose (a or d)")
        _choice("plant.contact_model", self.plant.contact_model, CONTACT_MODELS)
        _choice("plant.discrete_contact_approximation",
                self.plant.discrete_contact_approximation, CONTACT_APPROXIMATIONS)
        if not self.plant.time_step > 0:
            raise UserInputError(f"plant.time_step must be positive, got {self.plant.time_step}")
        if self.squeeze_effort < 0:
            raise UserInputError(f"squeeze_effort must be >= 0, got {self.squeeze_effort}")
        self.noise.validate()
        self.grasp_controller.validate()
        self.perception.validate()
        self.localization.validate()
        self.pose_selection.validate()
        for index, fault in enumerate(self.faults):
            fault.validate(index)
        self.supervisor.corrections.validate()
        self.perception_gate.validate()


def load_scenario(path: str | Path | None = None, **overrides: object) -> Scenario:
    """Load and validate a scenario file (default: models/scenarios/default.scenario.yaml).

    Keyword overrides replace top-level fields after loading, e.g.
    ``load_scenario(object="little_cup", first_hand="right")``; None leaves a field as loaded.
    """
    path = Path(path) if path is not None else SCENARIOS_DIR / "default.scenario.yaml"
    if not path.is_file():
        raise UserInputError(f"scenario file {path} does not exist")
    fields = ", ".join(f.name for f in dataclasses.fields(Scenario))
    try:
        scenario = load_yaml_file(Scenario, path, f" (valid top-level keys: {fields})")
    except UserInputError as error:
        moved = [name for name in PLANT_FIELDS if f"'{name}'" in str(error)]
        if not moved:
            raise
        raise UserInputError(f"{error}; put {', '.join(moved)} under plant:") from None
    for key, value in overrides.items():
        if key not in {f.name for f in dataclasses.fields(Scenario)}:
            raise UserInputError(f"unknown scenario field '{key}'")
        if value is not None:
            setattr(scenario, key, value)
    scenario.validate()
    return scenario


def object_choices() -> str:
    """The registered object names, for help texts."""
    return ", ".join(registered_objects())
