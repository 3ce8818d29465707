"""Both hands registered in one camera cloud: where the second hand is relative to the first.

The arms' kinematics place the second hand relative to the first (X_H1H2 from the encoders)
about a centimetre off per arm on the real iCub (docs/results.md, "The icub noise profile").
The camera sees both hands in one image, so the calibration error moves both hands' points
alike: the first hand's fit (:func:`register_hand` against its own shapes) measures it,
and the second hand's fit, started from the cloud already corrected by it, measures only
what the kinematics got wrong between the hands. A translation alone does not cancel the
calibration's rotation: it leaves (I - R) times the vector between the hands, 15 mm for 5
deg at 17 cm, as large as the error sought. So the first fit goes on to a rigid motion
(perception.registration.refine_rigid, rotation about the fitted points' centroid) and the
second hand is fitted in the cloud moved by it (see docs/decisions.md, "Both hands
registered before the final approach").
"""

import dataclasses

import numpy as np

from handover_drake.perception.color import saturation
from handover_drake.perception.config import HandRegistrationConfig
from handover_drake.perception.registration import HandFit, fitted_motion, register_hand
from handover_drake.station.hand_shapes import HandShapes


@dataclasses.dataclass(frozen=True)
class TwoHandFit:
    """The first hand's fit (its shift: the calibration error near it) and the second's, on
    the cloud moved by the first shift (its shift: the kinematic error between the hands).

    `offset` (3,) in the cloud's frame: the move to add to the second hand's commanded
    position so that it ends where its kinematics meant it to be relative to the first
    hand, 0 unless both fits succeeded.
    """

    first: HandFit
    second: HandFit
    X_first: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(4))
    """The rigid motion (4x4) that put the cloud on the first hand: its shift, then the
    rotation refinement when it ran."""

    @property
    def ok(self) -> bool:
        return self.first.ok and self.second.ok

    @property
    def offset(self) -> np.ndarray:
        return self.second.shift if self.ok else np.zeros(3)

    @property
    def reason(self) -> str:
        if not self.first.ok:
            return f"first hand: {self.first.reason}"
        return "" if self.second.ok else f"second hand: {self.second.reason}"


def register_two_hands(
    points: np.ndarray,
    colors: np.ndarray,
    first: HandShapes,
    second: HandShapes,
    first_config: HandRegistrationConfig,
    second_config: HandRegistrationConfig,
) -> TwoHandFit:
    """Fit the first hand's shapes (perception.registration.fitted_motion: a translation, then
    with first_config.rotation a rigid motion), then the second's on the cloud moved by the
    first fit.

    `points` (N, 3) and both shapes share one frame (the cloud's, H1); `colors` (N, 3) RGB;
    only the points of saturation at most first_config.max_saturation (the hands' grey) are
    fitted. The second hand's shapes are where the kinematics put it from the encoders, so
    its shift is the opposite of its kinematic error relative to the first hand: adding it
    to the second hand's target corrects that error.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    grey = points[saturation(np.asarray(colors).reshape(-1, 3)) <= first_config.max_saturation]
    first_fit = register_hand(grey, first, first_config)
    if not first_fit.ok:
        return TwoHandFit(first_fit, HandFit(np.zeros(3), 0, False, "not fitted"))
    X = fitted_motion(grey, first, first_config, first_fit)
    moved = grey @ X[:3, :3].T + X[:3, 3]
    return TwoHandFit(first_fit, register_hand(moved, second, second_config), X)
