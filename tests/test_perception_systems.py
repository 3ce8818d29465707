"""The perception LeafSystems with fixed input port values (no station)."""

import functools

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.perception import BaseField, DepthImageToPointCloud, Fields, PointCloud
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, ImageDepth32F, ImageRgba8U, PixelType

from handover_drake.perception.config import AcquisitionConfig, CloudFilterConfig
from handover_drake.perception.results import CloudResult
from handover_drake.perception.synthetic import HAND, hand_and_box_scene
from handover_drake.perception.systems import CloudFilter, PointCloudAcquisition, to_point_cloud

X_WC = RigidTransform(RollPitchYaw(-np.pi / 2, 0.0, -np.pi / 2), [0.1, 0.0, 1.2])
X_CH1 = RigidTransform(RollPitchYaw(0.3, -0.2, 0.1), [0.02, -0.05, 0.4])


@functools.cache
def scene():
    return hand_and_box_scene(rng=np.random.default_rng(seed=0), gap=0.004)


def camera_cloud(points_C: np.ndarray, colors: np.ndarray) -> PointCloud:
    cloud = PointCloud(len(points_C), Fields(BaseField.kXYZs | BaseField.kRGBs))
    cloud.mutable_xyzs()[:] = points_C.T
    cloud.mutable_rgbs()[:] = colors.T
    return cloud


def acquire_with(cloud: PointCloud, config: AcquisitionConfig) -> CloudResult:
    system = PointCloudAcquisition(config=config)
    context = system.CreateDefaultContext()
    system.GetInputPort("point_cloud").FixValue(context, AbstractValue.Make(cloud))
    system.GetInputPort("X_WC").FixValue(context, AbstractValue.Make(X_WC))
    system.GetInputPort("X_WH1").FixValue(context, AbstractValue.Make(X_WC @ X_CH1))
    return system.GetOutputPort("cloud").Eval(context)


def filter_with(
    cloud: CloudResult, config: CloudFilterConfig, shapes=None, first_hand: str = "right"
) -> CloudResult:
    system = CloudFilter(config=config, first_hand=first_hand)
    context = system.CreateDefaultContext()
    system.GetInputPort("cloud").FixValue(context, AbstractValue.Make(cloud))
    if shapes is not None:
        system.GetInputPort("hand_shapes").FixValue(context, AbstractValue.Make(shapes))
    return system.GetOutputPort("filtered_cloud").Eval(context)


class TestPointCloudAcquisition:
    def test_ports(self):
        system = PointCloudAcquisition(config=AcquisitionConfig())
        inputs = [system.get_input_port(i).get_name() for i in range(system.num_input_ports())]
        assert inputs == ["point_cloud", "X_WC", "X_WH1"]
        assert system.get_output_port(0).get_name() == "cloud"

    def test_scene_cloud_comes_out_in_the_hand_frame(self):
        s = scene()
        points_C = X_CH1.multiply(s.points.T).T
        result = acquire_with(camera_cloud(points_C, s.colors), AcquisitionConfig())
        assert result.ok and result.frame == "H1" and len(result) == len(s.points)
        np.testing.assert_allclose(result.points, s.points, atol=1e-6)  # float32 storage
        np.testing.assert_array_equal(result.colors, s.colors)

    def test_empty_cloud_is_a_failure(self):
        result = acquire_with(camera_cloud(np.zeros((0, 3)), np.zeros((0, 3))), AcquisitionConfig())
        assert not result.ok and result.reason.startswith("no valid point within")

    def test_cloud_without_colors_is_a_failure(self):
        cloud = PointCloud(5, Fields(BaseField.kXYZs))
        result = acquire_with(cloud, AcquisitionConfig())
        assert not result.ok and result.reason == "point_cloud lacks the XYZs or RGBs field"

    def test_fed_by_depth_image_to_point_cloud(self):
        # A red wall 0.5 m in front of a 320x240 camera, with a band of invalid depth.
        width, height = 320, 240
        depth = ImageDepth32F(width, height)
        depth.mutable_data[:] = 0.5
        depth.mutable_data[:40] = np.inf
        color = ImageRgba8U(width, height)
        color.mutable_data[:] = [200, 30, 30, 255]
        builder = DiagramBuilder()
        to_cloud = builder.AddSystem(
            DepthImageToPointCloud(
                camera_info=CameraInfo(width, height, np.pi / 4),
                pixel_type=PixelType.kDepth32F,
                fields=BaseField.kXYZs | BaseField.kRGBs,
            )
        )
        acquisition = builder.AddSystem(PointCloudAcquisition(config=AcquisitionConfig()))
        builder.Connect(to_cloud.point_cloud_output_port(), acquisition.GetInputPort("point_cloud"))
        builder.ExportInput(to_cloud.depth_image_input_port(), "depth")
        builder.ExportInput(to_cloud.color_image_input_port(), "color")
        builder.ExportInput(acquisition.GetInputPort("X_WC"), "X_WC")
        builder.ExportInput(acquisition.GetInputPort("X_WH1"), "X_WH1")
        builder.ExportOutput(acquisition.GetOutputPort("cloud"), "cloud")
        diagram = builder.Build()
        context = diagram.CreateDefaultContext()
        diagram.GetInputPort("depth").FixValue(context, depth)
        diagram.GetInputPort("color").FixValue(context, color)
        diagram.GetInputPort("X_WC").FixValue(context, RigidTransform())
        diagram.GetInputPort("X_WH1").FixValue(context, RigidTransform([0.0, 0.0, 0.5]))
        result = diagram.GetOutputPort("cloud").Eval(context)
        assert result.ok and result.counts == {"valid": width * (height - 40), "blob": 64000}
        np.testing.assert_allclose(result.points[:, 2], 0.0, atol=1e-6)
        np.testing.assert_array_equal(np.unique(result.colors, axis=0), [[200, 30, 30]])


class TestCloudFilter:
    def acquired(self) -> CloudResult:
        s = scene()
        return CloudResult(ok=True, reason="", frame="H1", points=s.points, colors=s.colors)

    def test_ports(self):
        system = CloudFilter(config=CloudFilterConfig(), first_hand="left")
        inputs = [system.get_input_port(i).get_name() for i in range(system.num_input_ports())]
        assert inputs == ["cloud", "hand_shapes"]
        assert system.get_output_port(0).get_name() == "filtered_cloud"

    def test_color_method_needs_no_hand_shapes(self):
        result = filter_with(self.acquired(), CloudFilterConfig(method="color"))
        assert result.ok and result.counts["input"] == len(scene().points)
        assert 100 <= result.counts["hand"] < result.counts["coarse"]

    def test_kinematic_method_uses_the_hand_shapes(self):
        config = CloudFilterConfig(method="kinematic")
        config.kinematic.margin = 0.003
        result = filter_with(self.acquired(), config, shapes=scene().hand)
        s = scene()
        inside = np.all((s.points >= [-0.03, -0.28, 0.0]) & (s.points <= [0.15, 0.08, 0.25]), 1)
        np.testing.assert_array_equal(result.points, s.points[inside & (s.labels != HAND)])

    def test_empty_and_failed_clouds_are_failures(self):
        empty = CloudResult(ok=True, reason="", frame="H1")
        result = filter_with(empty, CloudFilterConfig())
        assert not result.ok and len(result) == 0
        assert result.reason.startswith("0 points left after the coarse (0)")
        failed = filter_with(CloudResult(), CloudFilterConfig())
        assert not failed.ok and failed.reason == "acquisition failed: no cloud yet"

    def test_output_round_trips_through_a_drake_point_cloud(self):
        result = filter_with(self.acquired(), CloudFilterConfig(method="color"))
        cloud = to_point_cloud(result)
        assert cloud.size() == len(result)
        np.testing.assert_allclose(cloud.xyzs().T, result.points, atol=1e-6)
        np.testing.assert_array_equal(cloud.rgbs().T, result.colors)
