"""Pure numpy cores of the grasp stabilizer (Vezzani et al. 2017, Sec. 3.1, Fig. 2).

Fingers are ordered (thumb, index, middle) everywhere. Units are SI: forces in
N, proximal efforts in N m, angles in rad, times in s. A positive proximal
effort closes its finger (presses the fingertip into the object).

Each controller is a class holding only its configuration; its state is an
explicit immutable value passed in and returned by ``update`` so that a
LeafSystem can keep it in its Context.

Default gains are chosen for the simulated hand of the station (effort limit
2 N m, proximal link about 26 mm, joint damping b 0.01 N m s/rad and
reflected inertia I about 5e-5 kg m^2): the joints are damping-dominated
(I / b = 5 ms), so a stiffness K applied every T is well damped only while
K T / b <= 0.5. The stabilizer steps every 20 ms (the iCub's rate), so its
springs (the position loop's, the centring's and the holding's) are applied at the plant's
2 ms step h (GraspStabilizer's "finger_effort"). There the inertia counts: with the
spring explicit and the damping implicit, a free joint's step has eigenvalues of modulus
sqrt(I / (I + h b)) = 0.85 up to K of about 60 N m/rad (the modulus reaches 1 where
h^2 K / (I + h b) = 2 (1 + I / (I + h b)), K = 60), so the centring and holding springs'
10 N m/rad are well inside; the force and alpha_o loops are sampled every 20 ms. Gains are
stated as time constants where possible. The real iCub's gains (Kp 4.8, Ki 10.6 every 20 ms)
map tactile units to PWM on geared motors and do not transfer.
"""

import dataclasses
import math

import numpy as np

from handover_drake.grasp.config import ApproachConfig, ForcePIConfig, ObjectPositionPIDConfig
from handover_drake.station.config import GRAVITY

FINGERS = ("thumb", "index", "middle")


def grip_strength(forces: np.ndarray) -> float:
    """Eq. (1): g = 2/3 f_thumb + 1/3 (f_index + f_middle)."""
    f = np.asarray(forces, dtype=float)
    return float(2.0 / 3.0 * f[0] + 1.0 / 3.0 * (f[1] + f[2]))


def required_grip_strength(
    mass: float, friction: float, moment_arm: float = 0.0, finger_spread: float = 1.0,
    gravity: float = GRAVITY,
) -> float:
    """The least grip strength g [N] at which a pinch holds the object's weight and moment.

    Thumb opposite index and middle, the fingers `finger_spread` [m] apart,
    the centre of mass `moment_arm` [m] off the pinch axis (thumb to the
    fingers' midpoint). The weight m g asks about m g / 4 of tangential
    force at each finger; its moment m g d about the axis, which point
    contacts resist only by a couple of the two fingers, asks m g d / s more.
    With each finger pressing g / 2 and friction mu:
    g = (2 / mu) (m g / 4 + m g d / s) = m g / (2 mu) (1 + 4 d / s),
    the two-pad static minimum m g / (2 mu) when d = 0.
    """
    if finger_spread <= 0.0:
        raise ValueError(f"finger_spread must be positive, got {finger_spread}")
    static = mass * gravity / (2.0 * friction)
    return static * (1.0 + 4.0 * moment_arm / finger_spread)


def force_setpoints(g: float, u: float) -> np.ndarray:
    """Force set-points (thumb, index, middle) for grip strength `g` and object-position action `u`.

    thumb = g - u/3 and index = middle = (g + 2u/3)/2, which satisfies Eq. (1)
    for every u: 2/3 (g - u/3) + 1/3 (g + 2u/3) = g. A positive u makes index
    and middle push harder than the thumb, moving the object towards the thumb.
    """
    finger = 0.5 * (g + 2.0 * u / 3.0)
    return np.array([g - u / 3.0, finger, finger])


def triangle_edges(contacts: np.ndarray) -> np.ndarray:
    """The set L of Fig. 2: edge lengths |thumb-index|, |index-middle|, |middle-thumb|.

    `contacts` is 3x3, one contact point per row in finger order.
    """
    p = np.asarray(contacts, dtype=float).reshape(3, 3)
    return np.linalg.norm(p - np.roll(p, -1, axis=0), axis=1)


def object_position_alpha(
    p_thumb: np.ndarray,
    p_index: np.ndarray,
    p_middle: np.ndarray,
    p_A: np.ndarray,
    p_B: np.ndarray,
) -> float:
    """Object position alpha_o of Fig. 3, in [0, pi].

    C_o is the centroid of the contact triangle, A and B the bases of thumb
    and middle finger, O the midpoint of A and B; alpha_o is the angle between
    O->C_o and O->B. All points in one frame. It grows as the object moves
    towards the thumb.
    """
    c = (np.asarray(p_thumb) + np.asarray(p_index) + np.asarray(p_middle)) / 3.0
    o = 0.5 * (np.asarray(p_A, dtype=float) + np.asarray(p_B, dtype=float))
    oc, ob = c - o, np.asarray(p_B, dtype=float) - o
    return float(math.atan2(np.linalg.norm(np.cross(oc, ob)), float(np.dot(oc, ob))))


@dataclasses.dataclass(frozen=True)
class ApproachState:
    """Proximal position targets [rad] and which fingers have stopped."""

    targets: np.ndarray
    stopped: np.ndarray


def position_effort(
    q: np.ndarray,
    q_target: np.ndarray,
    v_target: np.ndarray,
    config: ApproachConfig,
    effort_limit: float,
) -> np.ndarray:
    """Proximal efforts [N m] of the position loop: Kp (q_target - q) + b v_target, saturated."""
    tau = config.position_gain * (q_target - q) + config.damping_compensation * v_target
    return np.clip(tau, -effort_limit, effort_limit)


class Approach:
    """Closes the three proximal joints at constant speed; each stops on contact."""

    def __init__(self, config: ApproachConfig, effort_limit: float):
        self.config = config
        self.effort_limit = effort_limit

    def start(self, q: np.ndarray) -> ApproachState:
        """Targets start at the current proximal angles `q`; no finger has stopped."""
        return ApproachState(np.array(q, dtype=float), np.zeros(3, dtype=bool))

    def update(
        self, state: ApproachState, q: np.ndarray, forces: np.ndarray, dt: float
    ) -> tuple[ApproachState, np.ndarray]:
        """One period `dt`: stop the fingers whose force exceeds the threshold, advance the rest.

        A stopped finger keeps its last target, as a position-controlled hand
        does when its reference stops moving. Returns the new state and the
        proximal efforts.
        """
        c = self.config
        stopped = state.stopped | (np.asarray(forces) > c.force_threshold)
        moving = ~stopped & (state.targets < c.close_limit)
        targets = np.where(moving, np.minimum(state.targets + c.speed * dt, c.close_limit),
                           state.targets)
        v_target = np.where(moving, c.speed, 0.0)
        tau = position_effort(np.asarray(q), targets, v_target, c, self.effort_limit)
        return ApproachState(targets, stopped), tau

    def hold(self, state: ApproachState, q: np.ndarray) -> np.ndarray:
        """Efforts that keep the stopped targets (the paper's baseline without stabilization)."""
        return position_effort(np.asarray(q), state.targets, np.zeros(3), self.config,
                               self.effort_limit)

    @staticmethod
    def done(state: ApproachState) -> bool:
        """True once every fingertip has exceeded the threshold."""
        return bool(np.all(state.stopped))


SQUEEZE_MODE = np.array([2.0, 1.0, 1.0]) / math.sqrt(6.0)
"""The proximal angles' squeeze direction (thumb, index, middle), unit: the thumb presses with
the two fingers' summed force (Eq. 1's weights), so on equal pads it sinks twice as far. It is
orthogonal to the object's drift along the grasp axis (1, -1, -1) and to its tilt (0, 1, -1)."""


def holding_matrix(config: ForcePIConfig) -> np.ndarray:
    """The holding spring's 3x3 stiffness [N m/rad]: holding_stiffness in every mode orthogonal
    to SQUEEZE_MODE, none along it (symmetric, positive semi-definite)."""
    return config.holding_stiffness * (np.eye(3) - np.outer(SQUEEZE_MODE, SQUEEZE_MODE))


@dataclasses.dataclass(frozen=True)
class ForcePIState:
    """Integral of the force error of each finger [N s]."""

    integral: np.ndarray


class ForcePI:
    """Per-finger PI force controller on the proximal joints with anti-windup."""

    def __init__(self, config: ForcePIConfig, effort_limit: float):
        self.config = config
        self.effort_limit = effort_limit
        self._centring = config.centring_stiffness * np.eye(3)
        self._holding = self._centring + holding_matrix(config)
        self._holding_alone = self._holding - self._centring

    def stiffness(self, holding: bool) -> np.ndarray:
        """The 3x3 stiffness of the springs in the effort [N m/rad], with or without holding's."""
        return self._holding if holding else self._centring

    @staticmethod
    def start() -> ForcePIState:
        return ForcePIState(np.zeros(3))

    def update(
        self,
        state: ForcePIState,
        f_ref: np.ndarray,
        forces: np.ndarray,
        q: np.ndarray,
        q_grasp: np.ndarray,
        dt: float,
        q_hold: np.ndarray | None = None,
    ) -> tuple[ForcePIState, np.ndarray]:
        """One period: proximal efforts [N m] for set-points `f_ref` and measured `forces` [N],
        with the centring spring about `q_grasp` and the holding spring about `q_hold` (None:
        no holding spring) [rad].

        Anti-windup by conditional integration: a finger whose command is
        saturated does not integrate an error that pushes it further out.
        """
        c = self.config
        q = np.asarray(q, dtype=float)
        f_ref = np.asarray(f_ref, dtype=float)
        error = f_ref - np.asarray(forces, dtype=float)
        candidate = state.integral + error * dt
        raw = (
            c.lever_arm * f_ref
            + c.proportional_gain * error
            + c.integral_gain * candidate
            + self._centring @ (np.asarray(q_grasp, dtype=float) - q)
        )
        if q_hold is not None:
            raw = raw + self._holding_alone @ (np.asarray(q_hold, dtype=float) - q)
        tau = np.clip(raw, -self.effort_limit, self.effort_limit)
        winding = (raw != tau) & (np.sign(error) == np.sign(raw - tau))
        return ForcePIState(np.where(winding, state.integral, candidate)), tau


@dataclasses.dataclass(frozen=True)
class ObjectPositionState:
    """Integral of the alpha_o error [rad s] and the previous alpha_o [rad] (nan at start)."""

    integral: float
    previous_alpha: float


class ObjectPositionPID:
    """PID on alpha_o whose action u is distributed over the set-points keeping Eq. (1)."""

    def __init__(self, config: ObjectPositionPIDConfig):
        self.config = config

    @staticmethod
    def start() -> ObjectPositionState:
        return ObjectPositionState(0.0, math.nan)

    def action_limits(self, grip_strength: float | None = None) -> tuple[float, float]:
        """Range of u that keeps every set-point of force_setpoints(g, u) >= min_force
        (g: `grip_strength`, the config's when None)."""
        g = self.config.grip_strength if grip_strength is None else grip_strength
        f_min = self.config.min_force
        return 3.0 * f_min - 1.5 * g, 3.0 * (g - f_min)

    def update(
        self, state: ObjectPositionState, alpha_target: float, alpha: float, dt: float,
        grip_strength: float | None = None,
    ) -> tuple[ObjectPositionState, np.ndarray, float]:
        """One period: returns the new state, the force set-points [N] and the action u [N].

        `grip_strength` overrides the config's g for this period (None: the config's).
        """
        c = self.config
        g = c.grip_strength if grip_strength is None else grip_strength
        error = alpha_target - alpha
        rate = 0.0 if math.isnan(state.previous_alpha) else (alpha - state.previous_alpha) / dt
        candidate = state.integral + error * dt
        raw = c.proportional_gain * error + c.integral_gain * candidate - c.derivative_gain * rate
        low, high = self.action_limits(g)
        u = min(high, max(low, raw))
        winding = u != raw and (error > 0) == (raw > u)
        integral = state.integral if winding else candidate
        return ObjectPositionState(integral, alpha), force_setpoints(g, u), u
