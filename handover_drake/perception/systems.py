"""The Drake systems of paper Sec. 3.2, thin wrappers of :func:`acquire`,
:func:`hand_shapes_from_plant`, :func:`register_cloud` and :func:`filter_cloud`.

Outputs are computed in calc functions that depend only on the input ports,
so Drake caches them until an input changes.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import SceneGraphInspector
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex, RigidBody
from pydrake.perception import BaseField, Fields, PointCloud
from pydrake.systems.framework import LeafSystem

from handover_drake.perception.acquisition import acquire
from handover_drake.perception.cloud_filter import filter_cloud
from handover_drake.perception.config import AcquisitionConfig, CloudFilterConfig
from handover_drake.perception.plant_shapes import hand_shapes_from_plant
from handover_drake.perception.registration import HandRegistrationConfig, register_cloud
from handover_drake.perception.results import CloudResult
from handover_drake.station.hand_shapes import HandShapes


class PointCloudAcquisition(LeafSystem):
    """The nearest blob of the head camera's cloud, in the first hand's frame H1.

    Input "point_cloud": PointCloud in the camera frame C with XYZs and RGBs
    (DepthImageToPointCloud's output). Inputs "X_WC", "X_WH1": RigidTransform.
    Output "cloud": CloudResult in H1, or ok=False with the reason.
    """

    def __init__(self, config: AcquisitionConfig):
        super().__init__()
        config.validate()
        self._config = config
        self._point_cloud = self.DeclareAbstractInputPort(
            "point_cloud", AbstractValue.Make(PointCloud())
        )
        self._X_WC = self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self._X_WH1 = self.DeclareAbstractInputPort("X_WH1", AbstractValue.Make(RigidTransform()))
        self.DeclareAbstractOutputPort(
            "cloud",
            lambda: AbstractValue.Make(CloudResult()),
            self._calc_cloud,
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )

    def _calc_cloud(self, context, output) -> None:
        cloud: PointCloud = self._point_cloud.Eval(context)
        if not cloud.has_xyzs() or not cloud.has_rgbs():
            output.set_value(CloudResult(reason="point_cloud lacks the XYZs or RGBs field"))
            return
        result = acquire(
            points_C=cloud.xyzs().T,
            colors=cloud.rgbs().T,
            X_WC=self._X_WC.Eval(context).GetAsMatrix4(),
            X_WH1=self._X_WH1.Eval(context).GetAsMatrix4(),
            config=self._config,
        )
        output.set_value(result)


class HandShapesFromState(LeafSystem):
    """The hand's geometry by forward kinematics at the measured joint angles.

    One vector input "<instance>.state" ([q; v] of that model instance of
    `plant`) per entry of `instances`; output "hand_shapes": the
    :class:`HandShapes` of `parts` (pairs of bodies and "visual" or "collision")
    expressed in `frame`, named `frame_name`. The kinematic error the filter may
    inject is not applied here but by the CloudFilter (KinematicFilterConfig).
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        inspector: SceneGraphInspector,
        instances: list[ModelInstanceIndex],
        parts: list[tuple[list[RigidBody], str]],
        frame: Frame,
        frame_name: str = "H1",
    ):
        super().__init__()
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()
        self._inspector = inspector
        self._parts = parts
        self._frame = frame
        self._frame_name = frame_name
        self._states = [
            (
                instance,
                plant.num_positions(instance),
                self.DeclareVectorInputPort(
                    f"{plant.GetModelInstanceName(instance)}.state",
                    plant.num_positions(instance) + plant.num_velocities(instance),
                ),
            )
            for instance in instances
        ]
        self.DeclareAbstractOutputPort(
            "hand_shapes",
            lambda: AbstractValue.Make(HandShapes()),
            self._calc_hand_shapes,
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )

    def _calc_hand_shapes(self, context, output) -> None:
        for instance, num_positions, port in self._states:
            q = port.Eval(context)[:num_positions]
            self._plant.SetPositions(self._plant_context, instance, q)
        shapes = [
            hand_shapes_from_plant(
                self._plant,
                self._plant_context,
                self._inspector,
                bodies,
                self._frame,
                self._frame_name,
                geometry,
            )
            for bodies, geometry in self._parts
        ]
        output.set_value(HandShapes.union(shapes))


class _CloudStage(LeafSystem):
    """A stage from the cloud and the hand's shapes to a cloud: input "cloud" (CloudResult in
    H1), input "hand_shapes" (HandShapes in H1, evaluated only when the stage needs it), output
    `output` (CloudResult in H1, from :meth:`_result`)."""

    def __init__(self, output: str):
        super().__init__()
        self._cloud = self.DeclareAbstractInputPort("cloud", AbstractValue.Make(CloudResult()))
        self._hand_shapes = self.DeclareAbstractInputPort(
            "hand_shapes", AbstractValue.Make(HandShapes())
        )
        self.DeclareAbstractOutputPort(
            output,
            lambda: AbstractValue.Make(CloudResult()),
            lambda context, value: value.set_value(self._result(context)),
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )

    def _result(self, context) -> CloudResult:
        raise NotImplementedError


class HandRegistration(_CloudStage):
    """The acquired cloud corrected by the hand registration (registration module).

    Input "cloud": CloudResult in H1; input "hand_shapes": the hand's exact geometry in H1
    (evaluated only when the config is enabled). Output "cloud": the CloudResult with the
    correction applied to its points (`hand_shift`, and `hand_rotation` with
    config.rotation), or as it came.
    """

    def __init__(self, config: HandRegistrationConfig):
        config.validate()
        super().__init__("cloud")
        self._config = config

    def _result(self, context) -> CloudResult:
        cloud = self._cloud.Eval(context)
        if not self._config.enabled:
            return cloud
        return register_cloud(cloud, self._hand_shapes.Eval(context), self._config)


class CloudFilter(_CloudStage):
    """Coarse filter then hand filter ("color": Eq. 2, or "kinematic") on the acquired cloud.

    Input "cloud": CloudResult in H1. Input "hand_shapes": HandShapes in H1,
    evaluated (so it must be connected) with the kinematic method only.
    Output "filtered_cloud": CloudResult in H1, ok=False with the reason when
    the acquisition failed or too few points remain.
    """

    def __init__(self, config: CloudFilterConfig, first_hand: str):
        config.validate()
        config.coarse.box(first_hand)
        super().__init__("filtered_cloud")
        self._config = config
        self._first_hand = first_hand

    def _result(self, context) -> CloudResult:
        shapes = self._hand_shapes.Eval(context) if self._config.method == "kinematic" else None
        return filter_cloud(self._cloud.Eval(context), self._config, self._first_hand, shapes)


def to_point_cloud(result: CloudResult) -> PointCloud:
    """A Drake PointCloud (XYZs | RGBs) of a result's points, e.g. for Meshcat.SetObject."""
    cloud = PointCloud(len(result), Fields(BaseField.kXYZs | BaseField.kRGBs))
    cloud.mutable_xyzs()[:] = np.asarray(result.points, dtype=np.float32).T
    cloud.mutable_rgbs()[:] = np.asarray(result.colors, dtype=np.uint8).T
    return cloud
