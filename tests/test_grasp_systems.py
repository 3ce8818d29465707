"""TactileSensor and GraspStabilizer on a tiny MultibodyPlant: three sphere fingertips on
prismatic joints around a fixed box (point contact, discrete SAP, 2 ms)."""

import dataclasses

import numpy as np
import pytest
from pydrake.geometry import AddContactMaterial, Box, ProximityProperties, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PrismaticJoint,
    SpatialInertia,
    UnitInertia,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from handover_drake.grasp.controllers import ApproachConfig, ForcePIConfig, triangle_edges
from handover_drake.grasp.gmm import DEFAULT_GMM, GraspGMM
from handover_drake.grasp.stabilizer import GraspCommand, GraspMode, GraspStabilizerConfig
from handover_drake.grasp.systems import GraspStabilizer, TactileSensor
from handover_drake.grasp.tactile import TactileConfig

RADIUS = 0.007
HALF = 0.02
START = 0.035
# (name, start position, closing direction): the thumb opposes index and middle.
FINGERS = (("thumb", [-START, 0.0, 0.0], [1.0, 0.0, 0.0]),
           ("index", [START, 0.01, 0.0], [-1.0, 0.0, 0.0]),
           ("middle", [START, -0.01, 0.0], [-1.0, 0.0, 0.0]))
DAMPING = 5.0
EFFORT_LIMIT = 20.0


def contact_properties() -> ProximityProperties:
    properties = ProximityProperties()
    AddContactMaterial(dissipation=None, point_stiffness=1e4,
                       friction=CoulombFriction(0.8, 0.8), properties=properties)
    return properties


def build_plant(builder: DiagramBuilder):
    """Each fingertip's +z (its pad) faces the box; positive joint translation closes."""
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.002, discrete_contact_approximation="sap",
                             contact_model="point"), builder)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(), Box(2 * HALF,
                                    2 * HALF, 2 * HALF), "box", contact_properties())
    palm = plant.AddRigidBody("palm", SpatialInertia(1.0, np.zeros(3),
                                                     UnitInertia.SolidSphere(0.01)))
    plant.WeldFrames(plant.world_frame(), palm.body_frame(),
                     RigidTransform(RotationMatrix.MakeZRotation(np.pi / 2), [0.0, 0.0, 0.1]))
    for name, start, direction in FINGERS:
        tip = plant.AddRigidBody(name, SpatialInertia(0.01, np.zeros(3),
                                                      UnitInertia.SolidSphere(RADIUS)))
        plant.RegisterCollisionGeometry(tip, RigidTransform(), Sphere(RADIUS), name,
                                        contact_properties())
        base = plant.AddFrame(FixedOffsetFrame(
            f"{name}_base", plant.world_frame(),
            RigidTransform(RotationMatrix.MakeYRotation(direction[0] * np.pi / 2), start)))
        joint = plant.AddJoint(PrismaticJoint(name, base, tip.body_frame(), [0.0, 0.0, 1.0],
                                              damping=DAMPING))
        plant.AddJointActuator(name, joint, effort_limit=EFFORT_LIMIT)
    plant.Finalize()
    return plant


def finger_configs() -> tuple[GraspStabilizerConfig, float]:
    """Stabilizer gains for prismatic fingers (N, m) with the same time constants as the
    defaults, and the time the fingers need to reach the box."""
    config = GraspStabilizerConfig(
        effort_limit=EFFORT_LIMIT,
        open_non_proximal=[],
        approach=ApproachConfig(speed=0.02, close_limit=0.03, position_gain=DAMPING / 0.02,
                                damping_compensation=DAMPING),
        force=ForcePIConfig(lever_arm=1.0, proportional_gain=0.25, integral_gain=10.0,
                            centring_stiffness=0.0),
    )
    return config, (START - HALF - RADIUS) / 0.02


def pressed(config: TactileConfig, efforts, reference_body=None, duration=0.3):
    """The sensor's outputs after pushing the fingertips into the box with fixed efforts."""
    builder = DiagramBuilder()
    plant = build_plant(builder)
    sensor = builder.AddSystem(TactileSensor(plant=plant, fingertips=["thumb", "index",
                                                                      "middle"],
                                             config=config, reference_body=reference_body))
    builder.Connect(plant.get_contact_results_output_port(), sensor.GetInputPort(
        "contact_results"))
    if sensor.num_input_ports() == 2:
        builder.Connect(plant.get_body_poses_output_port(), sensor.GetInputPort("body_poses"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    for name, _, _ in FINGERS:
        plant.GetJointByName(name).set_translation(context, START - HALF - RADIUS)
    plant.get_actuation_input_port().FixValue(context, efforts)
    simulator.AdvanceTo(duration)
    sensor_context = sensor.GetMyContextFromRoot(simulator.get_context())
    return {name: sensor.GetOutputPort(name).Eval(sensor_context).copy() for name in
            ("forces", "force_magnitudes", "contact_points", "in_contact")}


class TestTactileSensor:
    def test_reads_pressing_force(self):
        out = pressed(config=TactileConfig(), efforts=[3.0, 1.0, 0.0])
        np.testing.assert_allclose(out["force_magnitudes"], [3.0, 1.0, 0.0], atol=0.005)
        np.testing.assert_array_equal(out["in_contact"], [1.0, 1.0, 0.0])
        forces = out["forces"].reshape(3, 3)
        # The box pushes the thumb back along -x, the index along +x.
        np.testing.assert_allclose(forces[0], [-3.0, 0.0, 0.0], atol=0.005)
        np.testing.assert_allclose(forces[1], [1.0, 0.0, 0.0], atol=0.005)
        points = out["contact_points"].reshape(3, 3)
        np.testing.assert_allclose(points[0], [-HALF, 0.0, 0.0], atol=1e-3)
        np.testing.assert_allclose(points[1], [HALF, 0.01, 0.0], atol=1e-3)
        np.testing.assert_array_equal(points[2], 0.0)

    def test_taxels_and_reference_frame(self):
        out = pressed(config=TactileConfig(mode="taxels", radius=RADIUS),
                      efforts=[2.0, 2.0, 2.0], reference_body="palm")
        np.testing.assert_allclose(out["force_magnitudes"], 2.0, rtol=0.01)
        forces = out["forces"].reshape(3, 3)
        # The palm frame is the world turned 90 deg about z and raised 0.1 m: x_W = y_P.
        np.testing.assert_allclose(forces[0], [0.0, 2.0, 0.0], atol=0.03)
        points = out["contact_points"].reshape(3, 3)
        np.testing.assert_allclose(points[0], [0.0, HALF, -0.1], atol=1e-3)

    def test_noise_reproducible(self):
        config = TactileConfig(noise_std=0.1, seed=7)
        a = pressed(config=config, efforts=[2.0, 2.0, 2.0])
        b = pressed(config=config, efforts=[2.0, 2.0, 2.0])
        np.testing.assert_array_equal(a["force_magnitudes"], b["force_magnitudes"])
        assert np.abs(a["force_magnitudes"] - 2.0).max() > 1e-4


def stabilized(config: GraspStabilizerConfig, release_at: float, duration: float,
               grip: float | None = None):
    """Runs the closed loop; returns the stabilizer's mode, set-points and measured forces over
    time (sampled every 0.1 s)."""
    builder = DiagramBuilder()
    plant = build_plant(builder)
    sensor = builder.AddSystem(TactileSensor(plant=plant, fingertips=["thumb", "index",
                                                                      "middle"]))
    stabilizer = builder.AddSystem(GraspStabilizer(config=config))
    positions = builder.AddSystem(MatrixGain(np.hstack([np.eye(3), np.zeros((3, 3))])))
    builder.Connect(plant.get_contact_results_output_port(), sensor.GetInputPort(
        "contact_results"))
    for name in ("force_magnitudes", "contact_points", "in_contact"):
        builder.Connect(sensor.GetOutputPort(name), stabilizer.GetInputPort(name))
    builder.Connect(plant.get_state_output_port(), positions.get_input_port())
    builder.Connect(positions.get_output_port(), stabilizer.GetInputPort("proximal_positions"))
    builder.Connect(stabilizer.GetOutputPort("finger_effort"), plant.get_actuation_input_port())
    builder.ExportInput(stabilizer.GetInputPort("command"), "command")
    if grip is not None:
        builder.ExportInput(stabilizer.GetInputPort("grip_strength"), "grip_strength")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    diagram.get_input_port(0).FixValue(root, [float(GraspCommand.GRASP)])
    if grip is not None:
        diagram.GetInputPort("grip_strength").FixValue(root, [grip])
    samples = []
    for t in np.arange(0.1, duration + 1e-9, 0.1):
        if t > release_at:
            diagram.get_input_port(0).FixValue(root, [float(GraspCommand.RELEASE)])
        simulator.AdvanceTo(t)
        s_context = stabilizer.GetMyContextFromRoot(root)
        samples.append((
            GraspMode(int(stabilizer.GetOutputPort("mode").Eval(s_context)[0])),
            stabilizer.GetOutputPort("force_setpoints").Eval(s_context).copy(),
            sensor.GetOutputPort("force_magnitudes").Eval(
                sensor.GetMyContextFromRoot(root)).copy(),
        ))
    return samples


class TestGraspStabilizer:
    def test_holds_force_setpoints_then_releases(self):
        config, reach = finger_configs()
        samples = stabilized(config=config, release_at=2.0, duration=2.5)
        times = 0.1 * np.arange(1, len(samples) + 1)
        # Closing until the fingertips reach the box, stabilizing within 0.2 s of it.
        before = [s for t, s in zip(times, samples, strict=True) if t < reach - 1e-9]
        assert len(before) == 3
        assert all(m == GraspMode.APPROACH and np.all(f == 0.0) for m, _, f in before)
        start = next(t for t, (m, _, _) in zip(times, samples, strict=True)
                     if m == GraspMode.STABILIZE)
        assert reach < start <= reach + 0.2
        mode, f_ref, forces = samples[19]
        assert mode == GraspMode.STABILIZE
        g = config.object_position.grip_strength
        np.testing.assert_allclose(f_ref, [g, g / 2, g / 2], atol=1e-6)
        np.testing.assert_allclose(forces, f_ref, rtol=0.01)
        assert samples[20][0] == GraspMode.OPEN  # the first sample after the release
        mode, _, forces = samples[-1]
        assert mode == GraspMode.OPEN
        np.testing.assert_array_equal(forces, 0.0)

    def test_grip_strength_input_replaces_the_config(self):
        config, _ = finger_configs()
        g = 2.0 * config.object_position.grip_strength
        mode, f_ref, forces = stabilized(config=config, release_at=10.0, duration=2.0, grip=g)[-1]
        assert mode == GraspMode.STABILIZE
        np.testing.assert_allclose(f_ref, [g, g / 2, g / 2], atol=1e-6)
        np.testing.assert_allclose(forces, f_ref, rtol=0.01)

    def test_zero_grip_strength_input_keeps_the_config(self):
        config, _ = finger_configs()
        g = config.object_position.grip_strength
        _, f_ref, _ = stabilized(config=config, release_at=10.0, duration=2.0, grip=0.0)[-1]
        np.testing.assert_allclose(f_ref, [g, g / 2, g / 2], atol=1e-6)

    def test_baseline_without_stabilization(self):
        config, _ = finger_configs()
        config = dataclasses.replace(config, stabilization=False)
        samples = stabilized(config=config, release_at=10.0, duration=1.5)
        mode, f_ref, forces = samples[-1]
        assert mode == GraspMode.HOLD
        np.testing.assert_array_equal(f_ref, 0.0)
        assert np.all(forces > 0.0)

    def test_hold_alpha_input_keeps_the_first_alpha_instead_of_the_gmms(self):
        gmm = GraspGMM.load(DEFAULT_GMM)
        points = np.array([[0.03, -0.005, 0.0], [0.06, 0.01, 0.0], [0.06, -0.01, 0.0]])
        targets = {}
        for hold in (0.0, 1.0):
            stabilizer = GraspStabilizer(config=GraspStabilizerConfig(), gmm=gmm)
            context = stabilizer.CreateDefaultContext()
            for name, value in (("command", [1.0]), ("force_magnitudes", np.ones(3)),
                                ("contact_points", points.ravel()), ("in_contact", np.ones(3)),
                                ("proximal_positions", np.zeros(3)), ("hold_alpha", [hold])):
                stabilizer.GetInputPort(name).FixValue(context, value)
            Simulator(stabilizer, context).AdvanceTo(0.1)
            assert stabilizer.GetOutputPort("mode").Eval(context)[0] == GraspMode.STABILIZE
            alpha, targets[hold] = stabilizer.GetOutputPort("object_position").Eval(context)
        assert targets[1.0] == alpha
        assert targets[0.0] == pytest.approx(gmm.predict(triangle_edges(points))[0], abs=1e-12)
        assert abs(targets[0.0] - alpha) > 0.01

    def test_contexts_are_independent(self):
        config, _ = finger_configs()
        stabilizer = GraspStabilizer(config=config)
        a, b = stabilizer.CreateDefaultContext(), stabilizer.CreateDefaultContext()
        for context in (a, b):
            stabilizer.GetInputPort("command").FixValue(context, [1.0])
            for name, size in (("force_magnitudes", 3), ("contact_points", 9),
                               ("in_contact", 3), ("proximal_positions", 3)):
                stabilizer.GetInputPort(name).FixValue(context, np.zeros(size))
        Simulator(stabilizer, a).AdvanceTo(0.001)
        assert stabilizer.GetOutputPort("mode").Eval(a)[0] == GraspMode.APPROACH
        assert stabilizer.GetOutputPort("mode").Eval(b)[0] == GraspMode.OPEN
