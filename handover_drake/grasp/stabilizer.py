"""The grasp stabilizer's state machine as a pure core (paper Sec. 3.1, Fig. 2).

open -> approach (close at constant speed until every fingertip touches) ->
stabilize (force PI per finger under the alpha_o PID, targets from the GMM),
or -> hold (the paper's baseline: the original's closing until contact or stall, then
holding the reached angles, grasp.baseline) when stabilization is off; a release command
returns to open from any mode.
"""

import dataclasses
import enum
import math

import numpy as np

from handover_drake.grasp.baseline import BaselineClosing, BaselineState
from handover_drake.grasp.config import GraspStabilizerConfig
from handover_drake.grasp.controllers import (
    Approach,
    ApproachState,
    ForcePI,
    ForcePIState,
    ObjectPositionPID,
    ObjectPositionState,
    force_setpoints,
    object_position_alpha,
    position_effort,
    triangle_edges,
)
from handover_drake.grasp.gmm import GraspGMM


class GraspMode(enum.IntEnum):
    OPEN = 0
    APPROACH = 1
    STABILIZE = 2
    HOLD = 3


class GraspCommand(enum.IntEnum):
    """Values of the stabilizer's "command" input (>= 0.5 means grasp)."""

    RELEASE = 0
    GRASP = 1


@dataclasses.dataclass(frozen=True)
class StabilizerState:
    """Mode, the controllers' states and the last outputs.

    q_grasp: the centring spring's rest angles [rad], the proximal angles at the first period
    of stabilization with all three fingertips touching (nan before: it follows the fingers);
    q_hold: the holding spring's [rad], at the first such period with alpha_o within the
    tolerance of its target (nan before: no holding spring; GraspStateMachine._rest);
    alpha, alpha_target: last measured and target alpha_o [rad] (nan before);
    f_ref: force set-points [N]; effort: proximal efforts [N m];
    non_proximal: non-proximal joint targets [rad];
    stiffness: the 3x3 stiffness of the springs inside `effort` [N m/rad] (the position
    loop's, or the centring's and holding's) and q_sample: the proximal angles it was
    computed at [rad], so that the effort at angles q between updates is
    effort + stiffness (q_sample - q).
    The value is immutable (never changed in place), so copies share it.
    """

    mode: GraspMode
    approach: ApproachState | BaselineState
    force: ForcePIState
    position: ObjectPositionState
    q_grasp: np.ndarray
    alpha: float
    alpha_target: float
    f_ref: np.ndarray
    effort: np.ndarray
    non_proximal: np.ndarray
    stiffness: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((3, 3)))
    q_sample: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    q_hold: np.ndarray = dataclasses.field(default_factory=lambda: np.full(3, math.nan))

    def __deepcopy__(self, memo: dict) -> "StabilizerState":
        return self

    @property
    def holding(self) -> bool:
        """Whether the holding spring acts (q_hold is set)."""
        return not np.isnan(self.q_hold).any()

    def effort_at(self, q: np.ndarray, effort_limit: float) -> np.ndarray:
        """Proximal efforts [N m] at proximal angles `q` [rad]: the last update's, with its
        spring followed continuously, saturated at `effort_limit`."""
        tau = self.effort + self.stiffness @ (self.q_sample - np.asarray(q, dtype=float))
        return np.clip(tau, -effort_limit, effort_limit)


class GraspStateMachine:
    """Steps a StabilizerState once per period from the command and the tactile reading."""

    def __init__(self, config: GraspStabilizerConfig, gmm: GraspGMM | None = None):
        n = len(config.open_non_proximal)
        if gmm is not None and gmm.n_outputs != 1 + n:
            raise ValueError(f"gmm: predicts {gmm.n_outputs - 1} non-proximal joints; the "
                             f"config has {n} (open_non_proximal); refit or fix the config")
        self.config = config
        self.gmm = gmm
        self.approach = (
            Approach(config.approach, config.effort_limit) if config.stabilization
            else BaselineClosing(config.baseline, config.approach, config.effort_limit,
                                 config.period))
        self.force = ForcePI(config.force, config.effort_limit)
        self.position = ObjectPositionPID(config.object_position)
        self.open_non_proximal = np.asarray(config.open_non_proximal, dtype=float)
        self._position_stiffness = config.approach.position_gain * np.eye(3)

    def initial_state(self) -> StabilizerState:
        return StabilizerState(
            mode=GraspMode.OPEN,
            approach=self.approach.start(np.asarray(self.config.open_proximal, dtype=float)),
            force=self.force.start(),
            position=self.position.start(),
            q_grasp=np.zeros(3),
            alpha=math.nan,
            alpha_target=math.nan,
            f_ref=np.zeros(3),
            effort=np.zeros(3),
            non_proximal=self.open_non_proximal.copy(),
        )

    def step(
        self,
        s: StabilizerState,
        grasp: bool,
        q: np.ndarray,
        forces: np.ndarray,
        points: np.ndarray,
        in_contact: np.ndarray,
        grip_strength: float | None = None,
        hold_alpha: bool = False,
    ) -> StabilizerState:
        """One period from proximal angles `q`, fingertip force magnitudes, contact points (3x3)
        and contact flags; `grip_strength` [N] overrides the config's g (None: the config's).
        `hold_alpha`: alpha_o's target stays at its first value even with a GMM, as without
        one (the GMM's demonstrations are palm grasps, unlike a fingertip pinch)."""
        q = np.asarray(q, dtype=float)
        s = self._step(s, grasp, q, forces, points, in_contact, grip_strength, hold_alpha)
        stiffness = (self.force.stiffness(holding=s.holding)
                     if s.mode == GraspMode.STABILIZE else self._position_stiffness)
        return dataclasses.replace(s, stiffness=stiffness, q_sample=q)

    def _step(self, s, grasp, q, forces, points, in_contact, grip_strength,
              hold_alpha) -> StabilizerState:
        c, dt = self.config, self.config.period
        g = c.object_position.grip_strength if grip_strength is None else grip_strength
        if not grasp:
            tau = position_effort(q, np.asarray(c.open_proximal, dtype=float), np.zeros(3),
                                  c.approach, c.effort_limit)
            return dataclasses.replace(s, mode=GraspMode.OPEN, effort=tau, f_ref=np.zeros(3),
                                       non_proximal=self.open_non_proximal.copy())
        if s.mode == GraspMode.OPEN:
            s = dataclasses.replace(s, mode=GraspMode.APPROACH, approach=self.approach.start(q))
        if s.mode == GraspMode.APPROACH:
            approach, tau = self.approach.update(s.approach, q, forces, dt)
            s = dataclasses.replace(s, approach=approach, effort=tau)
            if not self.approach.done(approach):
                return s
            if not c.stabilization:
                s = dataclasses.replace(s, mode=GraspMode.HOLD)
            else:
                s = dataclasses.replace(
                    s, mode=GraspMode.STABILIZE, force=self.force.start(),
                    position=self.position.start(), q_grasp=np.full(3, math.nan),
                    q_hold=np.full(3, math.nan), alpha_target=math.nan,
                    f_ref=force_setpoints(g, 0.0))
        if s.mode == GraspMode.HOLD:
            return dataclasses.replace(s, effort=self.approach.hold(s.approach, q))
        return self._stabilize(s, q, forces, np.asarray(points).reshape(3, 3), in_contact, g,
                               hold_alpha)

    def _rest(self, s: StabilizerState, q: np.ndarray) -> StabilizerState:
        """The springs' rest angles after a period with all fingertips touching: the centring's
        set to `q` at the first such period, the holding's at the first with alpha_o within the
        tolerance of its target."""
        if np.isnan(s.q_grasp).any():
            s = dataclasses.replace(s, q_grasp=q.copy())
        if (not s.holding
                and abs(s.alpha - s.alpha_target) <= self.config.force.holding_tolerance):
            s = dataclasses.replace(s, q_hold=q.copy())
        return s

    def _stabilize(self, s, q, forces, points, in_contact, g, hold_alpha) -> StabilizerState:
        """High level (only while all three fingertips touch) then low level."""
        c, dt = self.config, self.config.period
        if np.all(in_contact):
            alpha = object_position_alpha(*points, c.thumb_base, c.middle_base)
            alpha_target, non_proximal = s.alpha_target, s.non_proximal
            if self.gmm is not None and not hold_alpha:
                alpha_target, predicted = self.gmm.predict(triangle_edges(points))
                step = c.approach.speed * dt
                non_proximal = s.non_proximal + np.clip(
                    np.asarray(predicted) - s.non_proximal, -step, step)
            elif math.isnan(alpha_target):
                alpha_target = alpha
            position, f_ref, _ = self.position.update(s.position, alpha_target, alpha, dt, g)
            s = self._rest(dataclasses.replace(
                s, alpha=alpha, alpha_target=alpha_target, position=position, f_ref=f_ref,
                non_proximal=np.asarray(non_proximal)), q)
        q_grasp = q if np.isnan(s.q_grasp).any() else s.q_grasp
        q_hold = s.q_hold if s.holding else None
        force, tau = self.force.update(s.force, s.f_ref, forces, q, q_grasp, dt, q_hold)
        return dataclasses.replace(s, force=force, effort=tau)
