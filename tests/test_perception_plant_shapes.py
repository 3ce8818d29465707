"""HandShapes read from a MultibodyPlant at its joint angles."""

import numpy as np
import pytest
from pydrake.geometry import Box, Capsule, Cylinder, Ellipsoid, Mesh, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
from pydrake.multibody.tree import RevoluteJoint, SpatialInertia, default_model_instance
from pydrake.systems.framework import DiagramBuilder

from handover_drake.perception.plant_shapes import hand_shapes_from_plant
from handover_drake.perception.systems import HandShapesFromState


def two_link_hand(extra_shape=None):
    """A palm box welded to the world and a finger on a revolute joint about y at x = 0.1."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    inertia = SpatialInertia.SolidSphereWithMass(0.1, 0.01)
    palm = plant.AddRigidBody("palm", inertia)
    finger = plant.AddRigidBody("finger", inertia)
    friction, grey = CoulombFriction(0.5, 0.5), [0.5, 0.5, 0.5, 1.0]
    plant.WeldFrames(plant.world_frame(), palm.body_frame(), RigidTransform([0.0, 0.0, 0.5]))
    plant.RegisterCollisionGeometry(palm, RigidTransform(), Box(0.2, 0.1, 0.02), "palm", friction)
    plant.RegisterVisualGeometry(palm, RigidTransform(), Box(0.2, 0.1, 0.02), "palm", grey)
    plant.AddJoint(
        RevoluteJoint("knuckle", palm.body_frame(), finger.body_frame(), [0.0, 1.0, 0.0])
    )
    along_x = RigidTransform(RotationMatrix.MakeYRotation(np.pi / 2), [0.05, 0.0, 0.0])
    shapes = [("link", Capsule(0.01, 0.1), along_x), ("tip", Sphere(0.012), [0.1, 0.0, 0.0])]
    shapes += [("pad", Cylinder(0.005, 0.02), [0.05, 0.0, 0.0])]
    if extra_shape is not None:
        shapes.append(("extra", extra_shape, RigidTransform()))
    for name, shape, pose in shapes:
        X_BG = pose if isinstance(pose, RigidTransform) else RigidTransform(pose)
        plant.RegisterVisualGeometry(finger, X_BG, shape, name, grey)
    plant.RegisterCollisionGeometry(
        finger, RigidTransform([0.1, 0, 0]), Sphere(0.01), "tip", friction
    )
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return plant, plant.GetMyMutableContextFromRoot(context), scene_graph.model_inspector()


class TestHandShapesFromPlant:
    def test_shapes_follow_the_joint_angle(self):
        plant, context, inspector = two_link_hand()
        palm, finger = plant.GetBodyByName("palm"), plant.GetBodyByName("finger")
        plant.GetJointByName("knuckle").set_angle(context, -np.pi / 2)  # finger points up (+z)
        shapes = hand_shapes_from_plant(
            plant=plant,
            plant_context=context,
            inspector=inspector,
            bodies=[palm, finger],
            frame=palm.body_frame(),
        )
        assert shapes.frame == "H1" and len(shapes) == 4
        np.testing.assert_allclose(shapes.box_half_extents, [[0.1, 0.05, 0.01]])
        np.testing.assert_allclose(shapes.box_poses[0], np.eye(4), atol=1e-12)
        np.testing.assert_allclose(shapes.sphere_centers, [[0.0, 0.0, 0.1]], atol=1e-12)
        np.testing.assert_allclose(shapes.sphere_radii, [0.012])
        np.testing.assert_allclose(shapes.capsule_radii, [0.01, 0.005])
        np.testing.assert_allclose(
            np.sort(np.stack([shapes.capsule_starts[0], shapes.capsule_ends[0]]), axis=0),
            [[0.0, 0.0, 0.0], [0.0, 0.0, 0.1]],
            atol=1e-12,
        )
        np.testing.assert_allclose(
            # Past the tip sphere; past the pad cylinder's end (as a capsule); beside the link.
            shapes.signed_distance(np.array([[0, 0, 0.13], [0.03, 0, 0.05], [0, 0.03, 0.05]])),
            [0.018, 0.015, 0.02],
            atol=1e-12,
        )

    def test_collision_geometry(self):
        plant, context, inspector = two_link_hand()
        shapes = hand_shapes_from_plant(
            plant=plant,
            plant_context=context,
            inspector=inspector,
            bodies=[plant.GetBodyByName("palm"), plant.GetBodyByName("finger")],
            frame=plant.world_frame(),
            frame_name="W",
            geometry="collision",
        )
        assert (len(shapes.box_poses), len(shapes.capsule_radii), len(shapes.sphere_radii)) == (
            1,
            0,
            1,
        )
        np.testing.assert_allclose(shapes.sphere_centers, [[0.1, 0.0, 0.5]], atol=1e-12)

    def test_other_shapes_are_refused(self):
        plant, context, inspector = two_link_hand(extra_shape=Ellipsoid(0.01, 0.02, 0.03))
        with pytest.raises(ValueError, match="finger has a Ellipsoid visual shape"):
            hand_shapes_from_plant(
                plant=plant,
                plant_context=context,
                inspector=inspector,
                bodies=[plant.GetBodyByName("finger")],
                frame=plant.world_frame(),
            )


class TestMeshAsBox:
    def test_mesh_becomes_the_box_of_its_scaled_hull(self, tmp_path):
        obj = tmp_path / "wedge.obj"
        obj.write_text(
            "v 0 0 0\nv 0.02 0 0\nv 0 0.04 0\nv 0 0 0.06\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
        )
        plant, context, inspector = two_link_hand(extra_shape=Mesh(str(obj), 2.0))
        finger = plant.GetBodyByName("finger")
        shapes = hand_shapes_from_plant(
            plant=plant,
            plant_context=context,
            inspector=inspector,
            bodies=[finger],
            frame=finger.body_frame(),
        )
        np.testing.assert_allclose(shapes.box_half_extents, [[0.02, 0.04, 0.06]])
        np.testing.assert_allclose(shapes.box_poses[0][:3, 3], [0.02, 0.04, 0.06], atol=1e-12)


class TestHandShapesFromState:
    def test_shapes_follow_the_state_input(self):
        plant, _, inspector = two_link_hand()
        palm, finger = plant.GetBodyByName("palm"), plant.GetBodyByName("finger")
        system = HandShapesFromState(
            plant=plant,
            inspector=inspector,
            instances=[default_model_instance()],
            parts=[([palm], "visual"), ([finger], "collision")],
            frame=palm.body_frame(),
        )
        assert system.get_input_port(0).get_name() == "DefaultModelInstance.state"
        context = system.CreateDefaultContext()
        system.get_input_port(0).FixValue(context, [-np.pi / 2, 0.0])  # knuckle [q; v]
        shapes = system.GetOutputPort("hand_shapes").Eval(context)
        assert shapes.frame == "H1" and len(shapes.box_poses) == 1
        np.testing.assert_allclose(shapes.sphere_centers, [[0.0, 0.0, 0.1]], atol=1e-12)
        system.get_input_port(0).FixValue(context, [0.0, 0.0])
        shapes = system.GetOutputPort("hand_shapes").Eval(context)
        np.testing.assert_allclose(shapes.sphere_centers, [[0.1, 0.0, 0.0]], atol=1e-12)
