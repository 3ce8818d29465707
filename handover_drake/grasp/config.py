"""The grasp stage's configuration: plain dataclasses of the stabilizer and the tactile sensor.

SI units; gathered by :class:`handover_drake.scenario.Scenario`.
"""

import dataclasses
import math

from handover_drake.errors import UserInputError

MAX_FIRST_GRIP = 15.0
"""N: the first hand's automatic grip strength is at most this, because a harder squeeze
presses the object onto the palm until the palm's push slides it out of the pinch (see
docs/decisions.md, "The first hand's grip is capped at 15 N")."""


@dataclasses.dataclass
class ApproachConfig:
    """Closing the fingers until contact (Sec. 3.1, last paragraph).

    speed: closing speed of every proximal joint [rad/s] (20 deg/s as the
      original).
    force_threshold: a finger stops when its fingertip force exceeds this [N]
      (the original's 40 tactile units are a light touch; 0.3 N is below the
      0.5 N that held the lightest object).
    close_limit: the proximal targets never go past this angle [rad] (the
      prototype's joint limit 1.6 rad).
    position_gain: stiffness of the position loop that tracks the targets
      [N m/rad]; with b = 0.01 N m s/rad and I = 5e-5 kg m^2 it is critically
      damped with time constant b / Kp = 20 ms; a finger pressing with it
      reaches the threshold 0.3 N within 0.016 rad (45 ms) of further travel.
    damping_compensation: velocity feed-forward [N m s/rad], the joint damping
      (grasp.wiring sets it from the hand's), so that a free finger moves at the
      target speed without lag.
    """

    speed: float = math.radians(20.0)
    force_threshold: float = 0.3
    close_limit: float = 1.6
    position_gain: float = 0.5
    damping_compensation: float = 0.01



@dataclasses.dataclass
class ForcePIConfig:
    """Low-level force loop, one per finger (Sec. 3.1, Fig. 2).

    effort = lever_arm f_ref + Kp e + Ki integral(e) + centring_stiffness (q_grasp - q)
             + K_hold (q_hold - q),
    e = f_ref - f, K_hold = controllers.holding_matrix(config), saturated at the effort limit.

    lever_arm: feed-forward from force to effort [m], the proximal link (26 mm).
    proportional_gain: [N m / N]; Kp / lever_arm = 0.25 is the static loop
      gain of a blocked finger, small enough that the sampled loop cannot ring.
    integral_gain: [N m / (N s)]; lever_arm / Ki = 0.1 s is the time constant
      with which the integral removes a force error.
    centring_stiffness: spring about the proximal angles q_grasp at which all three
      fingertips first touch in stabilization [N m/rad]; without it independent force loops
      on opposing fingers let the object drift along the grasp axis
      (docs/references.md#centring-spring). A finger that does not touch holds nothing in
      place, so the spring waits for all three.
    holding_stiffness: spring against the object's motion in the hand [N m/rad], in every
      mode of the proximal angles but the squeeze (the object's drift along the grasp axis,
      its tilt: controllers.holding_matrix), about the angles q_hold at which alpha_o first
      comes within holding_tolerance of its target; it holds the object still while the arm
      moves, and leaves the grip to the force loops (a stiff spring in the squeeze holds the
      fingers at their first-touch angles while the grip builds). 0: none; 8 with the
      centring's 2 makes 10 N m/rad against the object's motion, which holds the grasp
      bench's objects within 3 mm and 3 deg (docs/decisions.md, "A holding spring").
    holding_tolerance: [rad of alpha_o]; the holding spring waits for alpha_o to reach its
      target, since a spring holding the object away from the target winds the alpha_o loop
      into its limits and lightens a finger until it lets go; a target never reached leaves
      only the centring.
    """

    lever_arm: float = 0.026
    proportional_gain: float = 0.0065
    integral_gain: float = 0.26
    centring_stiffness: float = 2.0
    holding_stiffness: float = 8.0
    holding_tolerance: float = 0.03



@dataclasses.dataclass
class ObjectPositionPIDConfig:
    """High-level controller: PID on alpha_o moving the force set-points (Sec. 3.1, Fig. 2-3).

    u = Kp e + Ki integral(e) - Kd d(alpha)/dt, e = alpha_target - alpha
    (derivative on the measurement, so target changes do not kick), then
    f_ref = force_setpoints(g, u).

    grip_strength: target g of Eq. (1) [N] (what held in the prototype:
      docs/references.md#squeeze-that-held).
    min_force: u is saturated so that no set-point falls below this [N], which
      keeps every fingertip in contact.
    proportional_gain: [N/rad]; with the object about 4 cm from O, 0.05 rad is
      2 mm of slip and asks 2 N of imbalance, which with the holding spring keeps a heavy
      object's drift along the grasp axis within 3 mm (a quarter of it did not).
    integral_gain: [N/(rad s)], removes what offset of gravity along the grasp axis
      the proportional gain leaves, with time constant Kp / Ki = 8 s; a faster integral
      winds into its limits when the GMM's target cannot be reached and lightens a finger
      until it lets go (docs/decisions.md, "A holding spring").
    derivative_gain: [N s/rad], damps the object's motion along the axis.
    """

    grip_strength: float = 3.0
    min_force: float = 0.2
    proportional_gain: float = 40.0
    integral_gain: float = 5.0
    derivative_gain: float = 0.2


@dataclasses.dataclass
class BaselineConfig:
    """The original's approach rules (SI units; the windows in seconds, counted in periods).

    median_window: the fingertip force is the median of its last readings over this [s].
    calibration_time: after the median fills, the fingers stay still this long [s] while the
      untouched median's mean and maximum are measured.
    threshold_scale, threshold_max_factor: a finger is in contact once its median exceeds
      max(mean + threshold_scale (max - mean), threshold_max_factor max).
    stall_window, stall_angle, stall_delay: a finger has stalled when it moved less than
      stall_angle [rad] over the last stall_window [s], checked from stall_delay [s] after
      the start of closing.
    """

    median_window: float = 0.06
    calibration_time: float = 0.2
    threshold_scale: float = 1.5
    threshold_max_factor: float = 1.2
    stall_window: float = 0.5
    stall_angle: float = math.radians(1.5)
    stall_delay: float = 0.7


@dataclasses.dataclass
class GraspStabilizerConfig:
    """Everything the stabilizer of one hand needs (SI units).

    period: control period [s]: 20 ms, the iCub's per-finger force loop
      (docs/references.md, "Control rates"). The springs of the position loops and
      of the centring (stiffness times the proximal angle) act at the plant's step
      through GraspStabilizer's "finger_effort" output, since a stiffness sampled
      every T is well damped only while K T / b <= 0.5 (see controllers).
    stabilization: False gives the paper's baseline: close as the original does
      (`baseline`), then hold the reached angles.
    effort_limit: saturation of the proximal efforts [N m].
    open_proximal: proximal angles of the open hand [rad] (thumb, index, middle).
    open_non_proximal: non-proximal joint targets [rad] outside stabilization;
      its length is the number of non-proximal joints. In stabilization the targets move
      towards the GMM's at most at approach.speed, the fingers' closing speed: a step of
      the distal joints pulls the fingertips off the object faster than the force loops
      can follow.
    thumb_base, middle_base: the points A and B of Fig. 3 [m], in the frame of
      the contact points (the hand frame when the TactileSensor has one).
    """

    period: float = 0.02
    stabilization: bool = True
    effort_limit: float = 2.0
    open_proximal: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    open_non_proximal: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    thumb_base: list[float] = dataclasses.field(default_factory=lambda: [0.0, -0.02, 0.0])
    middle_base: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.02, 0.0])
    approach: ApproachConfig = dataclasses.field(default_factory=ApproachConfig)
    baseline: BaselineConfig = dataclasses.field(default_factory=BaselineConfig)
    force: ForcePIConfig = dataclasses.field(default_factory=ForcePIConfig)
    object_position: ObjectPositionPIDConfig = dataclasses.field(
        default_factory=ObjectPositionPIDConfig)

    def validate(self, prefix: str = "grasp_controller") -> None:
        """Raise UserInputError naming the first field a stabilizer cannot run with: rates,
        limits and speeds positive, gains, springs and the grip strength (0: automatic) zero
        or more, all finite, and three proximal angles and three-vector bases."""
        positive = {
            "period": self.period, "effort_limit": self.effort_limit,
            "approach.speed": self.approach.speed,
            "approach.force_threshold": self.approach.force_threshold,
            "approach.position_gain": self.approach.position_gain,
        }
        at_least_zero = {
            "approach.damping_compensation": self.approach.damping_compensation,
            "object_position.grip_strength": self.object_position.grip_strength,
            "force.lever_arm": self.force.lever_arm,
            "force.proportional_gain": self.force.proportional_gain,
            "force.integral_gain": self.force.integral_gain,
            "force.centring_stiffness": self.force.centring_stiffness,
            "force.holding_stiffness": self.force.holding_stiffness,
            "force.holding_tolerance": self.force.holding_tolerance,
            "object_position.min_force": self.object_position.min_force,
            "object_position.proportional_gain": self.object_position.proportional_gain,
            "object_position.integral_gain": self.object_position.integral_gain,
            "object_position.derivative_gain": self.object_position.derivative_gain,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0.0):
                raise UserInputError(f"{prefix}.{name} = {value}: must be positive and finite")
        for name, value in at_least_zero.items():
            if not (math.isfinite(value) and value >= 0.0):
                raise UserInputError(f"{prefix}.{name} = {value}: must be >= 0 and finite")
        for name in ("open_proximal", "thumb_base", "middle_base"):
            value = getattr(self, name)
            if len(value) != 3 or not all(math.isfinite(v) for v in value):
                raise UserInputError(f"{prefix}.{name} = {value}: needs 3 finite numbers")


MODES = ("exact", "taxels")



@dataclasses.dataclass
class TactileConfig:
    """Fingertip sensor options (SI units).

    mode: "exact" or "taxels".
    radius: fingertip sphere radius [m] (the prototype's 7 mm).
    center: sphere centre in the fingertip body frame [m].
    pad_axis: direction of the pad centre in the fingertip body frame; the
      taxels cover the hemisphere about it.
    kernel_width: angular width of a taxel's receptive field [rad].
    contact_threshold: a fingertip is in contact when its force exceeds this [N].
    noise_std: standard deviation of the Gaussian noise [N].
    quantization: reading step [N]; 0 for none.
    dropout: probability that a fingertip's reading is lost (all zero) in a sample.
    seed: seed of the noise and dropout draws.
    sample_period: the draws change once per sample period [s]: 20 ms, the rate at which
      the grasp loops read the sensor (docs/references.md, "Control rates").
    """

    mode: str = "exact"
    radius: float = 0.007
    center: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    pad_axis: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 1.0])
    kernel_width: float = 0.5
    contact_threshold: float = 0.05
    noise_std: float = 0.0
    quantization: float = 0.0
    dropout: float = 0.0
    seed: int = 0
    sample_period: float = 0.02

    @property
    def noisy(self) -> bool:
        return self.noise_std > 0.0 or self.dropout > 0.0
