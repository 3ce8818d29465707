"""The handover supervisor's configuration: durations, thresholds and the perception gate."""

import dataclasses

from handover_drake.errors import UserInputError
from handover_drake.perception.config import HandRegistrationConfig


def _wide_registration() -> HandRegistrationConfig:
    """The first hand's fit at the look: its shift is the whole calibration error
    near the hand (the icub profile's reaches 5-7 cm), so a wider start grid and limit, and
    a rigid motion, so that the calibration's rotation cancels too."""
    return HandRegistrationConfig(start_reach=3, max_shift=0.08, rotation=True)


@dataclasses.dataclass
class CorrectionConfig:
    """The closed-loop corrections of the second hand's approach (issue 22), each a switch.

    second_hand_look: the second arm stops at its approach's last via point (one
    final_duration from the waypoint, another to the object) for `look_settle` s,
    the camera cloud is registered on both hands (perception.two_hands) and the rest of the
    approach is moved by the second hand's offset relative to the first, unless the fits
    fail or the offset exceeds `max_correction` (m). first_registration and
    second_registration: the two fits' knobs (the second's shift is the kinematic error
    between the hands, about 1.4 cm RMS on the icub profile); the first's rotation (on by
    default) fits the calibration's rotation too, the second's is a translation only.

    tactile_second_grasp: the second hand's last approach segment (from the approach's last
    via point to the grasp pose) moves at `touch_speed` (m/s, the second hand's mean speed
    along it by the encoders' kinematics) and stops at the first fingertip reading above
    `contact_force` (N); the contacts then re-centre the rest of the approach and the grasp
    pose (corrections.recentre_offset along `touch_axes`, unit rows in the second hand's
    frame, bounded by `touch_max_correction`, m) before the hand closes. `touch_travel` (m)
    is the longest slow move the timing budgets for: a longer one goes faster to keep it.

    guarded_approach: the second hand's approach from the waypoint is watched in the same way
    at its usual pace: the open hand is planned clear of the object, so a fingertip reading
    above `contact_force` before the grasp is the hands' kinematic error putting the object
    in its path. The contacts then re-centre the rest of the approach as above, and its first
    step takes the touching fingertips a further `touch_clearance` (m) off the surface they
    met, fading to none at the grasp pose, so that the hand passes the object instead of
    dragging it along in the first hand.
    """

    second_hand_look: bool = False
    look_settle: float = 0.3
    max_correction: float = 0.04
    first_registration: HandRegistrationConfig = dataclasses.field(
        default_factory=_wide_registration)
    second_registration: HandRegistrationConfig = dataclasses.field(
        default_factory=lambda: HandRegistrationConfig(start_reach=2, max_shift=0.04))
    tactile_second_grasp: bool = False
    touch_speed: float = 0.02
    contact_force: float = 0.1
    """Twice the tactile sensor's contact threshold (0.05 N): five standard deviations of the
    icub profile's 0.02 N tactile noise, which alone crosses 0.05 N within a slow approach's
    few hundred readings (a fingertip reading contact with no contact point)."""
    touch_axes: tuple[tuple[float, float, float], ...] = (
        (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    """All three hand axes: only the contacts' normals are corrected along anyway."""
    touch_max_correction: float = 0.02
    touch_travel: float = 0.04
    guarded_approach: bool = True
    depth_margin: float = 0.01
    """The second hand's grasp pose goes up to this much (m) deeper along its approach than
    the plan, as far as the palm stays this much clear of the estimated object there
    (corrections.deeper_by): the open fingertips straddle the object, so no touch on the way
    in measures the object's depth along the approach, and the second arm's own kinematic
    error (about 1 cm at the hand under the icub profile) can leave the object that much
    farther than planned, where the pinch closes on its edge; one closed that much deeper
    holds (docs/decisions.md, "The second grasp closed deeper"). 0: off."""
    touch_clearance: float = 0.003
    """How far (m) the first step after a contact takes the touching fingertips beyond the
    surface they met: pose_selection.avoidance.margin's 3 mm, the clearance the open hand's
    path was planned with."""

    def validate(self) -> None:
        self.first_registration.validate("supervisor.corrections.first_registration")
        self.second_registration.validate("supervisor.corrections.second_registration")
        if self.second_registration.rotation:
            raise UserInputError("supervisor.corrections.second_registration.rotation = true: "
                                 "the second hand's offset is a translation; give false")
        if not 0.0 <= self.touch_clearance < float("inf"):
            raise UserInputError(f"supervisor.corrections.touch_clearance = "
                                 f"{self.touch_clearance}: must be finite and >= 0; give 0 or "
                                 "more (m)")
        if not 0.0 <= self.depth_margin < float("inf"):
            raise UserInputError(f"supervisor.corrections.depth_margin = {self.depth_margin}: "
                                 "must be finite and >= 0; give 0 (off) or more (m)")
        for name in ("touch_speed", "touch_travel", "touch_max_correction"):
            if not getattr(self, name) > 0.0:
                raise UserInputError(f"supervisor.corrections.{name} = {getattr(self, name)}: "
                                     "must be > 0; give a positive number")

    def touch_duration(self, distance: float) -> float:
        """How long a slow move of `distance` m lasts (s): at touch_speed, at most
        touch_travel / touch_speed, and never under a hundredth of a second."""
        return max(0.01, min(distance, self.touch_travel) / self.touch_speed)


@dataclasses.dataclass
class SupervisorConfig:
    """Timing and thresholds of the supervisor (s, N)."""

    period: float = 0.02
    """The supervisor's update period: 50 Hz, with the grasp loops whose outputs it reads
    (docs/references.md, "Control rates"), so one tactile reading serves both."""
    first_grasp_timeout: float = 3.0
    gaze_duration: float = 0.5
    """The neck's move to look at the first hand, and the rest before the acquisition."""
    settle: float = 0.5
    """The first hand holds by touch this long before the robot looks."""
    approach_duration: float = 2.0
    """Home to the approach waypoint."""
    final_duration: float = 1.0
    """Waypoint to the final pose q_j*."""
    arrive_settle: float = 0.2
    second_grasp_timeout: float = 3.0
    stable_duration: float = 0.3
    """The second hand holds by touch this long before the first hand opens."""
    min_grip_fraction: float = 0.9
    """...and, at the end of it, grips with this fraction of its grip strength target."""
    min_hold_force: float = 0.1
    """Each fingertip presses at least this hard for a hand to hold (N): twice the tactile
    contact threshold, and below the lightest set-point a light object's pinch asks (0.25 N)."""
    release_duration: float = 1.0
    retreat_duration: float = 0.8
    """The open first hand backing off the object (RETRACT)."""
    check_duration: float = 2.0
    """Both arms home, the second carrying the object (CHECK)."""
    check_grace: float = 0.1
    """Touch may flicker this long during the check before the object counts as lost."""
    lost_grace: float = 0.3
    """From GAZE to the end of APPROACH the first hand's touch may lapse this long before the
    object counts as lost (s): longer than a flicker as the arms move, while an object that
    fell is 0.44 m down by then."""
    max_attempts: int = 3
    stale_samples: int = 5
    """A fingertip sensor that reads the same nonzero force this many steps in a row (0.1 s at
    50 Hz) is frozen: a contact force under a moving, noisy grasp never repeats to the bit."""
    max_tracking_error: float = 0.05
    """PERCEIVE looks only while every encoder reads within this of its command (rad, about
    3 deg): a reading farther off is a glitch, since the joints have settled by then and the
    servos track the reading."""
    corrections: CorrectionConfig = dataclasses.field(default_factory=CorrectionConfig)

    def longest_run(self) -> float:
        """The longest a handover can take to DONE or ABORTED by these timings [s]: the first
        grasp up to its timeout, then max_attempts - 1 attempts whose second grasp times out
        and backs off home, and a last one that holds only at its timeout and goes on to the
        check. The supervisor's update period adds a little to each stage."""
        look = 2.0 * self.gaze_duration  # the neck's move, then the rest before acquiring
        arrive = self.approach_duration + self.final_duration + self.arrive_settle
        if self.corrections.second_hand_look:  # the final segment stops at the look point
            arrive += self.final_duration + self.corrections.look_settle
        if self.corrections.tactile_second_grasp:  # the slow move, and the re-centring's
            arrive += 2.0 * self.corrections.touch_duration(self.corrections.touch_travel)
        elif self.corrections.guarded_approach:  # the slow rest after a contact
            arrive += self.corrections.touch_duration(self.corrections.touch_travel)
        back_home = self.final_duration + self.approach_duration
        hand_over = self.release_duration + self.retreat_duration + self.check_duration
        attempt = look + arrive + self.second_grasp_timeout
        return (self.first_grasp_timeout + (self.max_attempts - 1) * (attempt + back_home)
                + attempt + hand_over)



@dataclasses.dataclass
class PerceptionGate:
    """Thresholds that turn perception outputs into failures (Sec. 4, Table 4)."""

    max_mean_distance: float = 0.006
    """A localization whose points lie farther than this from the posed model on
    average (m) is rejected as unlikely (the original's fit residual, 2.7-6.9 mm:
    docs/references.md#fit-residual-of-the-original), unless the cloud's own noise allows
    more (noise_ratio)."""
    noise_ratio: float = 2.0
    """The limit is at least this many times the cloud's own noise scale (localization.gate
    .cloud_noise): the points of a right pose lie about 0.8 noise scales from the surface
    on average, so a noisier camera's view is not rejected for its noise alone; 0: the
    absolute limit only."""

    def validate(self) -> None:
        """Raise UserInputError unless the absolute limit is positive and the ratio finite and
        at least 0: an infinite ratio would accept every estimate without a word."""
        if not 0.0 < self.max_mean_distance < float("inf"):
            raise UserInputError(f"perception_gate.max_mean_distance = {self.max_mean_distance}"
                                 ": must be a positive finite distance; give it in m")
        if not 0.0 <= self.noise_ratio < float("inf"):
            raise UserInputError(f"perception_gate.noise_ratio = {self.noise_ratio}: must be "
                                 "finite and >= 0; give 0 for the absolute limit only")
