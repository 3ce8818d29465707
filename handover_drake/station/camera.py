"""The head camera: an RgbdSensor at the iCub's eyes, and the gaze.

The iCub's eyes are 320 x 240 cameras with a focal length of about 257 px
(a vertical field of view near 50 degrees); ours sits in the head between
the eyes. Drake's camera frame C looks along +z with +x right and +y down;
in the head link +z points forward and +y up, hence R_head_C = Rz(pi).

The gaze turns neck pitch and yaw so that the optical axis passes through a
target (the first hand), as the iCub's gaze controller does before an
acquisition (Sec. 3.2).
"""


import numpy as np
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
    SceneGraph,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.framework import Context, DiagramBuilder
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


def add_camera(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    icub: ModelInstanceIndex,
    config: HeadCameraConfig,
) -> RgbdSensor:
    """Add the VTK renderer (EGL, headless) and the head RgbdSensor."""
    if not scene_graph.HasRenderer(RENDERER):
        scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    core = RenderCameraCore(
        RENDERER, camera_info(config), ClippingRange(config.near, config.far), RigidTransform()
    )
    head = plant.GetBodyByName(HEAD_BODY, icub)
    sensor = RgbdSensor(
        parent_id=plant.GetBodyFrameIdOrThrow(head.index()),
        X_PB=X_head_camera(config),
        color_camera=ColorRenderCamera(core, show_window=False),
        depth_camera=DepthRenderCamera(core, DepthRange(config.near, config.far)),
    )
    sensor.set_name("head_camera")
    builder.AddSystem(sensor)
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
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
