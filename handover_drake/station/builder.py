"""build_station(scenario): the simulated iCub handover station as one Diagram.

The world of the paper's experiments (Sec. 4): the iCub with two three-finger
hands, the object in the first hand, the head camera, optionally Meshcat.
Every port is exported by name:

inputs
- ``icub.desired_state``: [q; v] targets of torso, neck, left arm, right arm
  (40 values, :func:`handover_drake.station.icub.controlled_joints` order)
- ``<side>_hand.finger_effort``: proximal joint efforts thumb, index, middle (N m)
- ``<side>_hand.distal_targets``: distal joint angles thumb, index, middle (rad)
- ``applied_spatial_force``: external forces on bodies (optional; e.g. the giver's support)

outputs
- ``icub.state``, ``<side>_hand.state``, ``object.state``: plant states
- ``body_poses``, ``contact_results``: the plant's
- ``<side>_hand.X_WH``, ``object.X_WO``, ``camera.X_WC``: frame poses (``camera.X_WC`` is
  the pose perception believes: the true one with the noise.calibration error)
- ``icub.state`` is what the encoders read (true angles plus noise.encoder offsets), and
  ``icub.desired_state`` is tracked by that reading
- ``camera.rgb_image``, ``camera.depth_image``, ``camera.label_image``
- ``camera.point_cloud``: coloured cloud in the camera frame C (XYZs | RGBs)

The scenario's camera, encoder and push faults (station.faults) act inside: on the images
before the cloud, on the ``icub.state`` reading, and added to ``applied_spatial_force``.
"""

import dataclasses

import numpy as np
from pydrake.geometry import (
    CollisionFilterDeclaration,
    Meshcat,
    MeshcatVisualizer,
    SceneGraph,
)
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.perception import BaseField, DepthImageToPointCloud
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain
from pydrake.systems.sensors import PixelType

from handover_drake.objects import ObjectModel, load_object, object_sdf
from handover_drake.scenario import Scenario
from handover_drake.station.camera import X_head_camera, add_camera, camera_info, gaze_neck_angles
from handover_drake.station.faults import (
    CAMERA_FAULTS,
    CameraFault,
    ObjectPush,
    SignalFault,
    encoder_corruptions,
    of_kind,
)
from handover_drake.station.frames import FramePose
from handover_drake.station.hands import add_hand, hand_desired_state, joint_names, model_name
from handover_drake.station.icub import SIDES, add_icub, arm_joints, controlled_joints, hand_frame
from handover_drake.station.noise import (
    DepthNoise,
    draw_noise,
    encoder_offset_systems,
    has_depth_noise,
    varied_object_sdf,
)
from handover_drake.station.placement import start_pose, touching_angles

HOME_ARM = {
    "first": [-0.478, 0.178, 0.007, 1.54, -0.038, 0.072, 0.178],
    "second": [-0.3, 0.5, 0.0, 1.0, 0.0, 0.0, 0.0],
}
OPEN_PROXIMAL = -0.3


@dataclasses.dataclass
class Station:
    """The built station and the handles its users need."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: SceneGraph
    scenario: Scenario
    object_model: ObjectModel
    icub: ModelInstanceIndex
    hands: dict[str, ModelInstanceIndex]
    object_instance: ModelInstanceIndex
    home_desired_state: np.ndarray
    """icub.desired_state that holds the initial posture (gaze on the first hand)."""
    X_H1O_start: RigidTransform = dataclasses.field(default_factory=RigidTransform)
    """Where the object starts in the first hand (the scenario's grasp and initial pose)."""
    meshcat: Meshcat | None = None

    @property
    def object_body_index(self) -> int:
        return int(self.plant.GetBodyByName(self.object_model.name, self.object_instance).index())


def _filter_robot_collisions(
    plant: MultibodyPlant, scene_graph: SceneGraph, instances: list[ModelInstanceIndex]
) -> None:
    """Robot and hands never collide with themselves, only with the object
    (docs/references.md#robot-self-collision-filtering)."""
    bodies = [plant.get_body(i) for m in instances for i in plant.GetBodyIndices(m)]
    geometries = plant.CollectRegisteredGeometries(bodies)
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeWithin(geometries)
    )


def _set_home(station: Station, encoder_offsets: np.ndarray) -> None:
    """Default positions: home arms, gaze on the first hand, fingers on the object.

    The home posture is the command; each controlled joint starts where its servo holds it,
    `encoder_offsets` [rad] (reading minus truth) short of the command, and the object is
    placed in that true hand, so that nothing moves at the start (a robot at rest before the
    object is put in its hand)."""
    plant, scenario = station.plant, station.scenario
    context = plant.CreateDefaultContext()
    for side in SIDES:
        role = "first" if side == scenario.first_hand else "second"
        for name, angle in zip(arm_joints(side), HOME_ARM[role], strict=True):
            plant.GetJointByName(name).set_angle(context, angle)
    hand = plant.GetFrameByName(hand_frame(scenario.first_hand))
    X_HO = start_pose(station.object_model, scenario.hand, scenario.first_hand, scenario.grasp,
                      scenario.initial_tilt, scenario.in_hand_pose)
    station.X_H1O_start = X_HO
    gaze_neck_angles(plant, context, (hand.CalcPoseInWorld(context) @ X_HO).translation(),
                     scenario.camera)
    q_controlled = [plant.GetJointByName(n).get_angle(context) for n in controlled_joints()]
    station.home_desired_state[:] = np.concatenate([q_controlled, np.zeros(len(q_controlled))])
    if len(encoder_offsets):
        for name, angle, offset in zip(controlled_joints(), q_controlled, encoder_offsets,
                                       strict=True):
            plant.GetJointByName(name).set_angle(context, angle - offset)
    X_WH = hand.CalcPoseInWorld(context)
    icub_q = plant.GetPositions(context, station.icub)
    plant.SetDefaultPositions(station.icub, icub_q)
    for side in station.hands:
        if side == scenario.first_hand:
            proximal = touching_angles(
                station.object_model, scenario.hand, side, X_HO, scenario.distal_angle
            )
        else:
            proximal = np.full(3, OPEN_PROXIMAL)
        angles = zip(
            joint_names(side, "proximal") + joint_names(side, "distal"),
            [*proximal, *np.full(3, scenario.distal_angle)],
            strict=True,
        )
        for name, angle in angles:
            plant.GetJointByName(name).set_default_angle(float(angle))
    body = plant.GetBodyByName(station.object_model.name, station.object_instance)
    plant.SetDefaultFloatingBaseBodyPose(body, X_WH @ X_HO)


def build_station(scenario: Scenario, meshcat: Meshcat | None = None) -> Station:
    """Build the station Diagram for a validated scenario (see module docstring for ports)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant, builder)
    icub = add_icub(plant, scenario.icub)
    hands = {side: add_hand(plant, scenario.hand, side, icub) for side in SIDES}
    object_model = load_object(scenario.object)
    draws = draw_noise(scenario.noise, scenario.seed, controlled_joints())
    if draws.varies_object:
        sdf = varied_object_sdf(object_sdf(object_model), draws.friction_scale, draws.mass_scale)
        (object_instance,) = Parser(plant).AddModelsFromString(sdf, "sdf")
    else:
        (object_instance,) = Parser(plant).AddModels(str(object_sdf(object_model)))
    _filter_robot_collisions(plant, scene_graph, [icub, *hands.values()])
    plant.Finalize()

    desired_port = plant.get_desired_state_input_port(icub)
    state_port = plant.get_state_output_port(icub)
    if np.any(draws.encoder_offsets):
        # The servos track the reading q + offset: the joints stop `offset` short of a command.
        desired_port, desired = encoder_offset_systems(
            builder, -draws.encoder_offsets, desired_port.size(), "icub.desired_state")
        builder.Connect(desired, plant.get_desired_state_input_port(icub))
        reading = np.zeros(plant.num_positions())
        for name, offset in zip(controlled_joints(), draws.encoder_offsets, strict=True):
            reading[plant.GetJointByName(name, icub).position_start()] = offset
        state, state_port = encoder_offset_systems(
            builder, plant.GetPositionsFromArray(icub, reading), state_port.size(), "icub.state")
        builder.Connect(plant.get_state_output_port(icub), state)
    glitches = encoder_corruptions(scenario.faults, plant, icub,
                                   arm_joints(scenario.first_hand)[3])
    if glitches:
        glitch = builder.AddSystem(SignalFault(state_port.size(), glitches))
        glitch.set_name("icub.state.encoder_glitch")
        builder.Connect(state_port, glitch.get_input_port())
        state_port = glitch.get_output_port()
    builder.ExportInput(desired_port, "icub.desired_state")
    if of_kind(scenario.faults, "push"):
        body = plant.GetBodyByName(object_model.name, object_instance)
        push = builder.AddSystem(ObjectPush(plant, int(body.index()),
                                            object_model.center_of_mass, scenario.faults))
        push.set_name("object.push")
        builder.Connect(push.get_output_port(), plant.get_applied_spatial_force_input_port())
        builder.ExportInput(push.get_input_port(), "applied_spatial_force")
    else:
        builder.ExportInput(plant.get_applied_spatial_force_input_port(), "applied_spatial_force")
    for side, hand in hands.items():
        name = model_name(side)
        effort = builder.AddSystem(MatrixGain(np.vstack([np.eye(3), np.zeros((3, 3))])))
        effort.set_name(f"{name}.effort_to_actuation")
        builder.Connect(effort.get_output_port(), plant.get_actuation_input_port(hand))
        builder.ExportInput(effort.get_input_port(), f"{name}.finger_effort")
        targets = builder.AddSystem(MatrixGain(hand_desired_state_matrix()))
        targets.set_name(f"{name}.distal_to_desired_state")
        builder.Connect(targets.get_output_port(), plant.get_desired_state_input_port(hand))
        builder.ExportInput(targets.get_input_port(), f"{name}.distal_targets")
        builder.ExportOutput(plant.get_state_output_port(hand), f"{name}.state")
        X_WH = builder.AddSystem(FramePose(plant, plant.GetFrameByName(hand_frame(side), icub)))
        X_WH.set_name(f"{name}.frame_pose")
        builder.Connect(plant.get_body_poses_output_port(), X_WH.get_input_port())
        builder.ExportOutput(X_WH.get_output_port(), f"{name}.X_WH")
    builder.ExportOutput(state_port, "icub.state")
    builder.ExportOutput(plant.get_state_output_port(object_instance), "object.state")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    X_WO = builder.AddSystem(
        FramePose(plant, plant.GetFrameByName(object_model.name, object_instance))
    )
    X_WO.set_name("object.frame_pose")
    builder.Connect(plant.get_body_poses_output_port(), X_WO.get_input_port())
    builder.ExportOutput(X_WO.get_output_port(), "object.X_WO")

    camera = add_camera(builder, plant, scene_graph, icub, scenario.camera)
    X_WC = builder.AddSystem(
        FramePose(plant, plant.GetBodyByName("head", icub).body_frame(),
                  X_head_camera(scenario.camera) @ draws.X_CCb)
    )
    X_WC.set_name("camera.frame_pose")
    builder.Connect(plant.get_body_poses_output_port(), X_WC.get_input_port())
    builder.ExportOutput(X_WC.get_output_port(), "camera.X_WC")
    depth_port = camera.depth_image_32F_output_port()
    if has_depth_noise(scenario.noise):
        noise = builder.AddSystem(DepthNoise(scenario.camera, scenario.noise, scenario.seed))
        builder.Connect(depth_port, noise.get_input_port())
        depth_port = noise.get_output_port()
    color_port = camera.color_image_output_port()
    camera_faults = of_kind(scenario.faults, *CAMERA_FAULTS)
    if camera_faults:
        frames = builder.AddSystem(CameraFault(scenario.camera, camera_faults))
        frames.set_name("camera.faults")
        builder.Connect(depth_port, frames.GetInputPort("depth_image"))
        builder.Connect(color_port, frames.GetInputPort("color_image"))
        depth_port = frames.GetOutputPort("depth_image")
        color_port = frames.GetOutputPort("color_image")
    to_cloud = builder.AddSystem(
        DepthImageToPointCloud(
            camera_info(scenario.camera),
            PixelType.kDepth32F,
            1.0,
            BaseField.kXYZs | BaseField.kRGBs,
        )
    )
    to_cloud.set_name("camera.to_point_cloud")
    builder.Connect(depth_port, to_cloud.depth_image_input_port())
    builder.Connect(color_port, to_cloud.color_image_input_port())
    builder.ExportOutput(color_port, "camera.rgb_image")
    builder.ExportOutput(depth_port, "camera.depth_image")
    builder.ExportOutput(camera.label_image_output_port(), "camera.label_image")
    builder.ExportOutput(to_cloud.point_cloud_output_port(), "camera.point_cloud")

    if meshcat is not None:
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
        # Look at the hands from the robot's front right (the robot faces -x).
        meshcat.SetCameraPose(camera_in_world=[-0.9, 0.5, 0.45], target_in_world=[-0.25, 0, 0.1])
    diagram = builder.Build()
    diagram.set_name("station")
    station = Station(
        diagram=diagram,
        plant=plant,
        scene_graph=scene_graph,
        scenario=scenario,
        object_model=object_model,
        icub=icub,
        hands=hands,
        object_instance=object_instance,
        home_desired_state=np.zeros(2 * len(controlled_joints())),
        meshcat=meshcat,
    )
    _set_home(station, draws.encoder_offsets)
    return station


def hand_desired_state_matrix() -> np.ndarray:
    """The linear map distal targets (3) -> hand desired state (12), as a matrix."""
    return np.column_stack([hand_desired_state(e) for e in np.eye(3)])
