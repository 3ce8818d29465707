"""The grasp without stabilization as the original closes the fingers (docs/references.md,
"How the original closes the fingers"), a pure per-finger state machine vectorized over the
three fingers (thumb, index, middle).

Each proximal joint waits while a median filter of its fingertip force fills and the
untouched reading's mean and maximum are measured, then closes in velocity mode (a reference
moving at `speed`, tracked by the finger's position loop within the effort limit) until its
contact rule or its stall rule fires, and from then on holds the angle it had reached (the
finger PD on that angle, no force loop).
"""

import dataclasses

import numpy as np

from handover_drake.grasp.config import ApproachConfig, BaselineConfig
from handover_drake.grasp.controllers import position_effort


@dataclasses.dataclass(frozen=True)
class BaselineState:
    """One hand's closing: the periods since the start, the force and angle histories (rows
    oldest first), the untouched median's running sum and maximum, the contact thresholds
    (nan until measured), the velocity-mode reference, and per finger whether it holds and
    the angle it holds [rad]."""

    periods: int
    forces: np.ndarray
    angles: np.ndarray
    tactile_sum: np.ndarray
    tactile_max: np.ndarray
    threshold: np.ndarray
    targets: np.ndarray
    stopped: np.ndarray
    q_hold: np.ndarray


def contact_threshold(mean: np.ndarray, maximum: np.ndarray, config: BaselineConfig
                      ) -> np.ndarray:
    """The contact rule's threshold per finger from the untouched median's mean and max."""
    return np.maximum(mean + config.threshold_scale * (maximum - mean),
                      config.threshold_max_factor * maximum)


class BaselineClosing:
    """Steps a BaselineState every `period` [s]; the same calls as grasp.controllers.Approach
    (start, update, hold, done), so the grasp state machine uses either."""

    def __init__(self, config: BaselineConfig, approach: ApproachConfig, effort_limit: float,
                 period: float):
        self.config = config
        self.approach = approach
        self.effort_limit = effort_limit
        self.n_median = max(1, round(config.median_window / period))
        self.n_calibration = max(1, round(config.calibration_time / period))
        self.n_stall = max(2, round(config.stall_window / period) + 1)
        self.n_delay = round(config.stall_delay / period)

    def start(self, q: np.ndarray) -> BaselineState:
        """Nothing measured yet; the reference at the current proximal angles `q`."""
        q = np.array(q, dtype=float)
        return BaselineState(
            periods=0, forces=np.zeros((0, 3)), angles=np.tile(q, (self.n_stall, 1)),
            tactile_sum=np.zeros(3), tactile_max=np.zeros(3), threshold=np.full(3, np.nan),
            targets=q.copy(), stopped=np.zeros(3, dtype=bool), q_hold=q.copy())

    def update(self, s: BaselineState, q: np.ndarray, forces: np.ndarray, dt: float
               ) -> tuple[BaselineState, np.ndarray]:
        """One period `dt` [s] from proximal angles `q` [rad] and fingertip forces [N]: the
        new state and the proximal efforts [N m]."""
        c, q = self.config, np.asarray(q, dtype=float)
        forces = np.vstack([s.forces, np.asarray(forces, dtype=float)])[-self.n_median:]
        periods = s.periods + 1
        still = self.n_median + self.n_calibration
        if periods < still:
            # Still at the start angles: the median fills, then the untouched median is measured.
            total, peak = s.tactile_sum, s.tactile_max
            if periods >= self.n_median:
                median = np.median(forces, axis=0)
                total, peak = total + median, np.maximum(peak, median)
            state = dataclasses.replace(s, periods=periods, forces=forces, tactile_sum=total,
                                        tactile_max=peak)
            return state, self.hold(state, q)
        threshold = s.threshold
        if np.isnan(threshold).any():
            threshold = contact_threshold(s.tactile_sum / self.n_calibration, s.tactile_max, c)
        angles = np.vstack([s.angles[1:], q])
        closing = periods - still + 1
        touched = np.median(forces, axis=0) > threshold
        stalled = (closing > self.n_delay) & (angles[-1] - angles[0] < c.stall_angle)
        newly = ~s.stopped & (touched | stalled)
        stopped = s.stopped | newly
        q_hold = np.where(newly, q, s.q_hold)
        a = self.approach
        moving = ~stopped & (s.targets < a.close_limit)
        targets = np.where(moving, np.minimum(s.targets + a.speed * dt, a.close_limit),
                           np.where(stopped, q_hold, s.targets))
        state = BaselineState(periods, forces, angles, s.tactile_sum, s.tactile_max, threshold,
                              targets, stopped, q_hold)
        tau = position_effort(q, targets, np.where(moving, a.speed, 0.0), a, self.effort_limit)
        return state, tau

    def hold(self, s: BaselineState, q: np.ndarray) -> np.ndarray:
        """Efforts of the position loop on the reference: the held angles once all stopped."""
        return position_effort(np.asarray(q, dtype=float), s.targets, np.zeros(3),
                               self.approach, self.effort_limit)

    @staticmethod
    def done(s: BaselineState) -> bool:
        """True once every finger holds."""
        return bool(np.all(s.stopped))
