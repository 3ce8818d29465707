"""A view of the mustard bottle held from below by the left hand, its cloud biased into the palm
(for the tests of the localizer's free space).

In the left hand's frame H1 the palm faces -z, its face at z = -palm_half_extents[2]; the
bottle stands on it, its axis z_O along the palm normal. A camera 0.5 m away sees it at 0.8 rad
from the palm normal; the 40 mm of the bottle next to the palm are hidden (the fingers and the
hand filter take them), and the cloud is shifted `bias` towards the palm, as a depth or
calibration error would.
"""

import dataclasses

import numpy as np

from handover_drake.localization.euler import euler_zyz_to_matrix
from handover_drake.localization.views import render_view
from handover_drake.objects import ObjectModel, load_object
from handover_drake.station.hand_shapes import HandShapes
from handover_drake.station.hands import HandConfig, HandDirections, behind_palm

HIDDEN = 0.04
VIEW_ANGLE = 0.8


@dataclasses.dataclass
class HeldBottle:
    obj: ObjectModel
    X_H1O: np.ndarray
    cloud_H1: np.ndarray
    free_space: HandShapes

    def penetration(self, X_H1O: np.ndarray, samples_O: np.ndarray) -> float:
        """The deepest point (m, >= 0) of the surface samples posed at X_H1O in the free space."""
        return self.free_space.penetration(samples_O @ X_H1O[:3, :3].T + X_H1O[:3, 3])


def held_bottle(bias: float, seed: int = 0) -> HeldBottle:
    obj = load_object("mustard_bottle")
    hand = HandConfig()
    n = HandDirections.of("left").n
    half_height = obj.mesh.bounds[1, 2]
    X_H1O = np.eye(4)
    X_H1O[:3, :3] = np.diag([1.0, -1.0, -1.0])  # z_O along n = -z_H1
    X_H1O[:3, 3] = (hand.palm_half_extents[2] + half_height) * n
    X_CH1 = np.eye(4)
    X_CH1[:3, :3] = euler_zyz_to_matrix(np.array([0.0, np.pi - VIEW_ANGLE, 0.0])) @ X_H1O[:3, :3].T
    X_CH1[:3, 3] = np.array([0.0, 0.0, 0.5]) - X_CH1[:3, :3] @ X_H1O[:3, 3]
    rng = np.random.default_rng(seed)
    cloud_C = render_view(obj.mesh, X_CH1 @ X_H1O, rng)
    cloud_H1 = (cloud_C - X_CH1[:3, 3]) @ X_CH1[:3, :3]
    height = (cloud_H1 - X_H1O[:3, 3]) @ n
    cloud_H1 = cloud_H1[height > -half_height + HIDDEN] - bias * n
    return HeldBottle(obj, X_H1O, cloud_H1, behind_palm(hand, "left", obj.diameter))
