"""`TwoHandLook`: :func:`register_two_hands` on the head camera's whole cloud, a LeafSystem.

Inputs: "point_cloud" (PointCloud in the camera frame C with XYZs and RGBs), "X_WC",
"X_WH1" (RigidTransform, as the acquisition takes them), "first_shapes" and
"second_shapes" (HandShapes in H1: the first hand's own, the second hand's where the
encoders' kinematics put it). Output "fit": the TwoHandFit, computed only when pulled.
Unlike the acquisition it keeps every valid point, not the nearest blob: the second hand
is a blob of its own.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.perception import PointCloud
from pydrake.systems.framework import LeafSystem

from handover_drake.perception.config import AcquisitionConfig, HandRegistrationConfig
from handover_drake.perception.registration import HandFit
from handover_drake.perception.two_hands import TwoHandFit, register_two_hands
from handover_drake.station.hand_shapes import HandShapes


class TwoHandLook(LeafSystem):
    """Both hands registered in one camera cloud; see the module docstring for ports."""

    def __init__(self, acquisition: AcquisitionConfig, first: HandRegistrationConfig,
                 second: HandRegistrationConfig):
        super().__init__()
        self._range = (acquisition.min_range, acquisition.max_range)
        self._configs = (first, second)
        self.DeclareAbstractInputPort("point_cloud", AbstractValue.Make(PointCloud()))
        for name in ("X_WC", "X_WH1"):
            self.DeclareAbstractInputPort(name, AbstractValue.Make(RigidTransform()))
        for name in ("first_shapes", "second_shapes"):
            self.DeclareAbstractInputPort(name, AbstractValue.Make(HandShapes()))
        unfitted = HandFit(np.zeros(3), 0, False, "not fitted")
        self.DeclareAbstractOutputPort(
            "fit", lambda: AbstractValue.Make(TwoHandFit(unfitted, unfitted)), self._calc,
            prerequisites_of_calc={self.all_input_ports_ticket()})

    def _calc(self, context, output) -> None:
        cloud: PointCloud = self.GetInputPort("point_cloud").Eval(context)
        points_C, colors = cloud.xyzs().T, cloud.rgbs().T
        distance = np.linalg.norm(points_C, axis=1)
        valid = (distance >= self._range[0]) & (distance <= self._range[1])  # False on NaN
        X_H1C = (self.GetInputPort("X_WH1").Eval(context).inverse()
                 @ self.GetInputPort("X_WC").Eval(context)).GetAsMatrix4()
        points = points_C[valid] @ X_H1C[:3, :3].T + X_H1C[:3, 3]
        output.set_value(register_two_hands(
            points, colors[valid], self.GetInputPort("first_shapes").Eval(context),
            self.GetInputPort("second_shapes").Eval(context), *self._configs))
