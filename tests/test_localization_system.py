"""InHandLocalizer on its own, with fixed input values."""

import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, VectorLogSink

from handover_drake.localization.model import MeshDistanceModel, surface_samples
from handover_drake.localization.mupf import MemoryUnscentedParticleFilter
from handover_drake.localization.system import (
    InHandLocalizer,
    LocalizationEstimate,
    TouchedPoints,
)
from handover_drake.localization.views import far_side_contacts, random_pose, render_view
from handover_drake.objects import load_object


@pytest.fixture(scope="module")
def scene():
    obj = load_object("mustard_bottle")
    rng = np.random.default_rng(0)
    X_H1O = random_pose(rng)
    cloud = render_view(obj.mesh, X_H1O, rng)
    return obj, X_H1O, cloud, far_side_contacts(obj.mesh, X_H1O, rng)


@pytest.fixture
def localizer(scene):
    return InHandLocalizer(scene[0].mesh, seed=3)


class TestPorts:
    def test_names(self, localizer):
        inputs = [
            localizer.get_input_port(i).get_name() for i in range(localizer.num_input_ports())
        ]
        outputs = [
            localizer.get_output_port(i).get_name() for i in range(localizer.num_output_ports())
        ]
        assert inputs == ["cloud", "contacts", "viewpoint"]
        assert outputs == ["X_H1O", "likelihood", "estimate"]
        assert localizer.GetOutputPort("likelihood").size() == 1


class TestTouchedPoints:
    def test_only_the_fingertips_in_contact(self):
        system = TouchedPoints()
        context = system.CreateDefaultContext()
        points = np.arange(9.0)
        system.GetInputPort("contact_points").FixValue(context, points)
        system.GetInputPort("in_contact").FixValue(context, [1.0, 0.0, 1.0])
        touched = system.GetOutputPort("points").Eval(context)
        np.testing.assert_array_equal(touched, [[0.0, 1.0, 2.0], [6.0, 7.0, 8.0]])
        system.GetInputPort("in_contact").FixValue(context, np.zeros(3))
        assert system.GetOutputPort("points").Eval(context).shape == (0, 3)


class TestWithoutCloud:
    def test_not_ok_with_reason(self, localizer):
        context = localizer.CreateDefaultContext()
        estimate = localizer.GetOutputPort("estimate").Eval(context)
        assert not estimate.ok
        assert estimate.reason == "0 finite cloud points, need at least 10"
        assert math.isnan(localizer.GetOutputPort("likelihood").Eval(context)[0])
        X = localizer.GetOutputPort("X_H1O").Eval(context)
        np.testing.assert_array_equal(X.GetAsMatrix4(), np.eye(4))
        assert localizer.num_localizations == 0

    def test_too_few_finite_points(self, localizer, scene):
        context = localizer.CreateDefaultContext()
        cloud = scene[2][:12].copy()
        cloud[:3] = np.nan
        localizer.GetInputPort("cloud").FixValue(context, cloud)
        estimate = localizer.GetOutputPort("estimate").Eval(context)
        assert not estimate.ok
        assert estimate.reason == "9 finite cloud points, need at least 10"
        assert estimate.dropped_points == 3


class TestEstimate:
    def test_pose_in_hand_frame(self, localizer, scene):
        obj, X_H1O, cloud, _ = scene
        context = localizer.CreateDefaultContext()
        cloud = cloud.copy()
        cloud[0] = np.inf
        localizer.GetInputPort("cloud").FixValue(context, cloud)
        estimate = localizer.GetOutputPort("estimate").Eval(context)
        assert estimate.ok and estimate.reason == ""
        assert estimate.dropped_points == 1
        assert estimate.num_measurements == 100
        X = localizer.GetOutputPort("X_H1O").Eval(context)
        assert isinstance(X, RigidTransform)
        # The mustard bottle's symmetry: a half turn about its z axis.
        R = X_H1O[:3, :3].T @ X.rotation().matrix()
        traces = np.einsum("kij,ij->k", obj.symmetry_rotations(), R)
        assert np.degrees(np.arccos(min(1.0, (traces.max() - 1) / 2))) < 5.0
        np.testing.assert_allclose(X.translation(), X_H1O[:3, 3], atol=0.003)
        assert localizer.GetOutputPort("likelihood").Eval(context)[0] == estimate.log_likelihood

    def test_contacts_are_measurements(self, localizer, scene):
        context = localizer.CreateDefaultContext()
        localizer.GetInputPort("cloud").FixValue(context, scene[2])
        localizer.GetInputPort("contacts").FixValue(context, scene[3])
        assert localizer.GetOutputPort("estimate").Eval(context).num_measurements == 103

    def test_free_space_keeps_the_estimate_in_front_of_the_palm(self, held_bottle):
        scene = held_bottle(bias=0.006)
        samples = surface_samples(scene.obj.mesh)
        depths = []
        for free_space in (None, scene.free_space):
            system = InHandLocalizer(scene.obj.mesh, seed=0, free_space=free_space)
            context = system.CreateDefaultContext()
            system.GetInputPort("cloud").FixValue(context, scene.cloud_H1)
            X = system.GetOutputPort("X_H1O").Eval(context).GetAsMatrix4()
            depths.append(scene.penetration(X, samples))
        assert depths[0] > 0.004
        assert depths[1] < 0.0005

    def test_seeded(self, scene):
        poses = []
        for _ in range(2):
            system = InHandLocalizer(scene[0].mesh, seed=3)
            context = system.CreateDefaultContext()
            system.GetInputPort("cloud").FixValue(context, scene[2])
            poses.append(system.GetOutputPort("X_H1O").Eval(context).GetAsMatrix4())
        np.testing.assert_array_equal(poses[0], poses[1])


class TestViewpoint:
    """The "viewpoint" port is the filter's viewpoint_C, part of what an acquisition is."""

    def test_the_filter_is_given_the_viewpoint(self, localizer, scene):
        obj, _, cloud, _ = scene
        context = localizer.CreateDefaultContext()
        localizer.GetInputPort("cloud").FixValue(context, cloud)
        camera = np.array([0.002, -0.001, 0.0])
        localizer.GetInputPort("viewpoint").FixValue(context, camera)
        estimate = localizer.GetOutputPort("estimate").Eval(context)
        found = MemoryUnscentedParticleFilter(MeshDistanceModel(obj.mesh)).localize(
            cloud, np.random.default_rng(3), viewpoint_C=camera)
        np.testing.assert_array_equal(estimate.X_H1O.GetAsMatrix4(), found.X_CO)
        assert estimate.log_likelihood == found.log_likelihood
        localizer.GetInputPort("viewpoint").FixValue(context, camera + [0.0, 0.0, 0.01])
        localizer.GetOutputPort("estimate").Eval(context)
        assert localizer.num_localizations == 2


class TestOncePerAcquisition:
    def test_reevaluation_reuses_the_estimate(self, localizer, scene):
        context = localizer.CreateDefaultContext()
        localizer.GetInputPort("cloud").FixValue(context, scene[2])
        for port in ("estimate", "X_H1O", "likelihood", "estimate"):
            localizer.GetOutputPort(port).Eval(context)
        assert localizer.num_localizations == 1
        localizer.GetInputPort("cloud").FixValue(context, scene[2].copy())
        localizer.GetOutputPort("estimate").Eval(context)
        assert localizer.num_localizations == 1
        localizer.GetInputPort("cloud").FixValue(context, scene[2][1:])
        localizer.GetOutputPort("estimate").Eval(context)
        assert localizer.num_localizations == 2

    def test_simulation_runs_the_filter_once(self, scene):
        builder = DiagramBuilder()
        source = builder.AddSystem(ConstantValueSource(AbstractValue.Make(scene[2])))
        localizer = builder.AddSystem(InHandLocalizer(scene[0].mesh))
        logger = builder.AddSystem(VectorLogSink(1, publish_period=0.01))
        builder.Connect(source.get_output_port(), localizer.GetInputPort("cloud"))
        builder.Connect(localizer.GetOutputPort("likelihood"), logger.get_input_port())
        diagram = builder.Build()
        simulator = Simulator(diagram)
        simulator.AdvanceTo(0.1)
        log = logger.FindLog(simulator.get_context()).data()[0]
        assert len(log) == 11
        assert localizer.num_localizations == 1
        assert np.all(log == log[0])


class TestLocalizationEstimate:
    def test_defaults(self):
        estimate = LocalizationEstimate()
        assert not estimate.ok and estimate.reason == "no cloud yet"
