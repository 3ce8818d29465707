"""The head camera: an RgbdSensor at the iCub's eyes, and the gaze.

The iCub's eyes are 320 x 240 cameras with a focal length of about 257 px
(a vertical field of view near 50 degrees); ours sits in the head between
the eyes. Drake's camera frame C looks along +z with +x right and +y down;
in the head link +z points forward and +y up, hence R_head_C = Rz(pi).

The gaze turns neck pitch and yaw so that the optical axis passes through a
target (the first hand), as the iCub's gaze controller does before an
acquisition (Sec. 3.2).

The camera renders in a SceneGraph of its own that mirrors the plant's perception
geometries: a renderer in the plant's SceneGraph would have its poses updated at every
plant step (about a third of the stepping's cost), while the mirror's poses are copied
only when a picture is taken (docs/decisions.md, "The station's cost").
"""


import copy

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    FrameId,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
    Role,
    SceneGraph,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Body, ModelInstanceIndex
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from handover_drake.station.config import HeadCameraConfig

RENDERER = "vtk"
HEAD_BODY = "head"


def X_head_camera(config: HeadCameraConfig) -> RigidTransform:
    """Pose of the camera frame C in the head link frame."""
    return RigidTransform(RotationMatrix.MakeZRotation(np.pi), config.p_head_camera)


def camera_info(config: HeadCameraConfig) -> CameraInfo:
    return CameraInfo(
        width=config.width,
        height=config.height,
        focal_x=config.focal_length,
        focal_y=config.focal_length,
        center_x=config.width / 2 - 0.5,
        center_y=config.height / 2 - 0.5,
    )


class RenderFramePoses(LeafSystem):
    """The render graph's frame poses (FramePoseVector): the plant's body poses, computed
    only when the camera's output is evaluated."""

    def __init__(self, frames: dict[int, FrameId]) -> None:
        super().__init__()
        self._frames = list(frames.items())
        self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self.DeclareAbstractOutputPort(
            "frame_poses", lambda: AbstractValue.Make(FramePoseVector()), self._calc)

    def _calc(self, context: Context, output: AbstractValue) -> None:
        X_WB = self.get_input_port().Eval(context)
        poses = output.get_mutable_value()
        poses.clear()
        for body, frame in self._frames:
            poses.set_value(frame, X_WB[body])


def add_render_graph(
    builder: DiagramBuilder, plant: MultibodyPlant, scene_graph: SceneGraph, parents: list[Body]
) -> tuple[SceneGraph, dict[int, FrameId]]:
    """A SceneGraph with the VTK renderer (EGL, headless) and a copy of every perception
    geometry of the plant's `scene_graph` (shape, pose in its body, properties: colours and
    labels), posed from the plant's body poses; `parents` get a frame even without
    geometry. Returns the graph and its frame of each body index."""
    inspector = scene_graph.model_inspector()
    render = builder.AddSystem(SceneGraph())
    render.set_name("camera.scene_graph")
    render.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    source = render.RegisterSource("camera.bodies")
    frames: dict[int, FrameId] = {}

    def frame_of(body: Body) -> FrameId:
        if body.index() == plant.world_body().index():
            return render.world_frame_id()
        if int(body.index()) not in frames:
            name = f"{plant.GetModelInstanceName(body.model_instance())}::{body.name()}"
            frames[int(body.index())] = render.RegisterFrame(source, GeometryFrame(name))
        return frames[int(body.index())]

    for body in parents:
        frame_of(body)
    for geometry in inspector.GetAllGeometryIds(Role.kPerception):
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry))
        instance = GeometryInstance(inspector.GetPoseInFrame(geometry),
                                    inspector.GetShape(geometry), inspector.GetName(geometry))
        instance.set_perception_properties(
            copy.copy(inspector.GetPerceptionProperties(geometry)))
        render.RegisterGeometry(source, frame_of(body), instance)
    poses = builder.AddSystem(RenderFramePoses(frames))
    poses.set_name("camera.frame_poses")
    builder.Connect(plant.get_body_poses_output_port(), poses.get_input_port())
    builder.Connect(poses.get_output_port(), render.get_source_pose_port(source))
    return render, frames


def add_camera(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    icub: ModelInstanceIndex,
    config: HeadCameraConfig,
) -> RgbdSensor:
    """Add the head RgbdSensor, rendering in its own mirror of the perception geometries
    (:func:`add_render_graph`). Call after `plant.Finalize()`."""
    head = plant.GetBodyByName(HEAD_BODY, icub)
    render, frames = add_render_graph(builder, plant, scene_graph, [head])
    core = RenderCameraCore(
        RENDERER, camera_info(config), ClippingRange(config.near, config.far), RigidTransform()
    )
    sensor = RgbdSensor(
        parent_id=frames[int(head.index())],
        X_PB=X_head_camera(config),
        color_camera=ColorRenderCamera(core, show_window=False),
        depth_camera=DepthRenderCamera(core, DepthRange(config.near, config.far)),
    )
    sensor.set_name("head_camera")
    builder.AddSystem(sensor)
    builder.Connect(render.get_query_output_port(), sensor.query_object_input_port())
    return sensor


def gaze_neck_angles(
    plant: MultibodyPlant,
    plant_context: Context,
    target_W: np.ndarray,
    config: HeadCameraConfig,
    iterations: int = 20,
) -> tuple[float, float]:
    """Neck (pitch, yaw) that put `target_W` on the optical axis.

    Gauss-Newton on the two image-plane coordinates of the target, with the
    other joints as they are in `plant_context` (which is modified: the
    neck joints end at the solution), clipped to the joint limits.
    """
    pitch = plant.GetJointByName("neck_pitch")
    yaw = plant.GetJointByName("neck_yaw")
    head = plant.GetBodyByName(HEAD_BODY)
    X_HC = X_head_camera(config)

    def image_offset(angles: np.ndarray) -> np.ndarray:
        pitch.set_angle(plant_context, angles[0])
        yaw.set_angle(plant_context, angles[1])
        X_WC = plant.EvalBodyPoseInWorld(plant_context, head) @ X_HC
        p_C = X_WC.inverse() @ target_W
        return p_C[:2] / p_C[2]

    lower = np.array([pitch.position_lower_limit(), yaw.position_lower_limit()])
    upper = np.array([pitch.position_upper_limit(), yaw.position_upper_limit()])
    angles = np.array([pitch.get_angle(plant_context), yaw.get_angle(plant_context)])
    for _ in range(iterations):
        residual = image_offset(angles)
        if np.linalg.norm(residual) < 1e-6:
            break
        step = 1e-6
        jacobian = np.column_stack(
            [(image_offset(angles + step * e) - residual) / step for e in np.eye(2)]
        )
        angles = np.clip(angles - np.linalg.lstsq(jacobian, residual, rcond=None)[0], lower, upper)
    image_offset(angles)
    return float(angles[0]), float(angles[1])
