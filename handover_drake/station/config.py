"""The station's configuration: plain dataclasses and choices, no Drake systems.

Loaded as part of :class:`handover_drake.scenario.Scenario`; SI units throughout.
"""

import dataclasses
import math

from handover_drake.errors import UserInputError

SIDES = ("left", "right")
GRAVITY = 9.81
"""The station's gravity (m/s^2), Drake's default gravity field."""



@dataclasses.dataclass
class IcubConfig:
    """PD gains of the position-controlled joints (on Drake's implicit PD actuators)."""

    arm_kp: float = 200.0
    arm_kd: float = 8.0
    torso_kp: float = 600.0
    torso_kd: float = 30.0
    neck_kp: float = 50.0
    neck_kd: float = 2.0
    effort_limit: float = 60.0


INITIAL_POSES = {"a": 0.0, "b": 25.0, "c": -25.0, "d": 0.0, "e": 25.0, "f": -25.0}
"""Table 5's initial poses (a)-(f) of Fig. 17: the in-hand grasp tilted by this many degrees
about the pinch axis f ((a)-(c) were the sugar box's, (d)-(f) the chocolate box's; here any
letter applies to any object)."""


@dataclasses.dataclass
class HandConfig:
    """Geometry and joint properties of one hand (SI units).

    The joint settings are those that keep fingertip grasps stable in Drake
    (docs/references.md#finger-joint-settings): damping 0.01 N m s/rad, rotor inertia
    5e-5 kg m^2, limits -0.7..1.6 rad, effort limit 2 N m.
    """

    proximal_lengths: list[float] = dataclasses.field(
        default_factory=lambda: [0.026, 0.0259, 0.0285]
    )
    distal_lengths: list[float] = dataclasses.field(
        default_factory=lambda: [0.0388, 0.0388, 0.0408]
    )
    fingertip_radius: float = 0.007
    fingertip_hydroelastic_modulus: float = 1.0e6
    """Pa. Above 0, each fingertip is a compliant hydroelastic sphere: under the scenario's
    contact model hydroelastic_with_fallback it presses a patch, not a point, on the object's
    rigid hydroelastic hull, and the patch resists turning about its normal, as the iCub's
    silicone pads do, so that a pinch holds the object's torque about its normal (1e6 Pa:
    docs/references.md#hydroelastic-fingertip-modulus; see docs/decisions.md, "Hydroelastic
    fingertips"). 0: a point contact sphere."""
    fingertip_resolution_hint: float = 0.01
    """The hydroelastic fingertip's mesh resolution (m), coarser than the 7 mm sphere so that
    the patches cost no more wall time than point contact (see docs/decisions.md,
    "Hydroelastic fingertips")."""
    finger_radius: float = 0.007
    palm_half_extents: list[float] = dataclasses.field(
        default_factory=lambda: [0.045, 0.03, 0.012]
    )
    thumb_base_f: float = -0.04
    finger_base_f: float = 0.04
    finger_spacing_t: float = 0.03
    link_mass: float = 0.01
    joint_damping: float = 0.01
    rotor_inertia: float = 5e-5
    joint_lower: float = -0.7
    joint_upper: float = 1.6
    effort_limit: float = 2.0
    distal_kp: float = 5.0
    distal_kd: float = 0.05


@dataclasses.dataclass
class HeadCameraConfig:
    """Intrinsics and mounting of the head camera (SI units)."""

    width: int = 320
    height: int = 240
    focal_length: float = 257.0
    """In pixels, for both axes."""
    p_head_camera: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.11, 0.07])
    """Camera origin in the head link frame (m): up 11 cm, forward 7 cm."""
    near: float = 0.05
    far: float = 1.5
    fps: float = 10.0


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

    def validate(self) -> None:
        """Raise UserInputError unless every level is >= 0 and each variation below 1."""
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if value < 0:
                raise UserInputError(f"noise.{field.name} must be >= 0, got {value}")
        for name in ("friction_variation", "mass_variation"):
            value = getattr(self, name)
            if value >= 1:
                raise UserInputError(f"noise.{name} must be below 1, got {value}")
        if self.depth_warp_per_z2 > 0 and not self.depth_warp_length > 0:
            raise UserInputError("noise.depth_warp_length must be positive with depth_warp_per_z2")


FAULT_KINDS = (
    "tactile_dropout", "tactile_freeze", "camera_empty", "camera_black", "encoder_glitch",
    "push", "localization_offset", "solve_failure",
)
"""The faults a scenario can inject (issue 23): one fingertip sensor drops out (reads NaN, no
contact) or freezes (repeats its reading at the fault's start); the camera's frames arrive
empty (no depth) or black (colour all zero); one joint's encoder reading jumps by `size`; a
push of `size` N on the object; the localization's estimate moved by `size` m; the pose
selection's solve fails (raises)."""
FAULT_ROLES = ("first", "second")
SIZED_FAULTS = {"encoder_glitch": "rad", "push": "N", "localization_offset": "m"}
"""The kinds whose size is a magnitude, with its unit; the others are on or off."""


@dataclasses.dataclass
class FaultConfig:
    """One injected fault: its kind (FAULT_KINDS), when it starts and how long it lasts on
    simulated time, and its size where the kind has one (SIZED_FAULTS)."""

    kind: str = "push"
    time: float = 0.0
    """Simulated time the fault starts (s)."""
    duration: float = 0.1
    """How long it lasts (s): inputs evaluated in [time, time + duration) are faulted."""
    size: float = 0.0
    """encoder_glitch: the reading's jump (rad); push: the force (N); localization_offset:
    the estimate's translation error (m); 0 for the other kinds."""
    hand: str = "first"
    """tactile_*: whose fingertip sensor, the first or the second hand's."""
    finger: int = 0
    """tactile_*: which fingertip, 0 thumb, 1 index, 2 middle."""
    joint: str = ""
    """encoder_glitch: the controlled joint (station.icub.controlled_joints) whose reading
    jumps; empty: the first hand's elbow."""
    direction: list[float] = dataclasses.field(default_factory=lambda: [1.0, 0.0, 0.0])
    """push: the force's direction in the world; localization_offset: the error's direction
    in the first hand's frame H1 (normalized; need not be unit)."""

    @property
    def end(self) -> float:
        return self.time + self.duration

    def active(self, t: float) -> bool:
        """Whether an input evaluated at time t (s) is faulted."""
        return self.time <= t < self.end

    def validate(self, index: int = 0) -> None:
        """Raise UserInputError naming faults[index]'s bad field and the fix."""
        name = f"faults[{index}]"
        if self.kind not in FAULT_KINDS:
            raise UserInputError(
                f"{name}.kind '{self.kind}' is not valid; choose one of {', '.join(FAULT_KINDS)}")
        if not (0 <= self.time < math.inf and 0 < self.duration < math.inf):
            raise UserInputError(f"{name}: time must be >= 0 and duration > 0, both finite (s), "
                                 f"got {self.time} and {self.duration}")
        if self.kind in SIZED_FAULTS and not 0 < self.size < math.inf:
            raise UserInputError(f"{name}.size must be positive and finite for {self.kind} "
                                 f"({SIZED_FAULTS[self.kind]}), got {self.size}")
        if self.kind not in SIZED_FAULTS and self.size != 0:
            raise UserInputError(f"{name}.size must be 0 for {self.kind}, which has no size")
        if self.hand not in FAULT_ROLES:
            raise UserInputError(f"{name}.hand '{self.hand}' is not valid; choose first or second")
        if self.finger not in (0, 1, 2):
            raise UserInputError(f"{name}.finger must be 0, 1 or 2, got {self.finger}")
        norm = sum(d * d for d in self.direction)
        if len(self.direction) != 3 or not 0 < norm < math.inf:
            raise UserInputError(f"{name}.direction must be three finite numbers, not all zero, "
                                 f"got {self.direction}")

    def unit_direction(self) -> list[float]:
        norm = sum(d * d for d in self.direction) ** 0.5
        return [d / norm for d in self.direction]
