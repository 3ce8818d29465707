"""The perception systems on the simulated station (paper Sec. 3.2, Fig. 4).

:func:`add_perception` wires the perception systems to a built station's exported ports;
:func:`show_clouds` draws a raw and a filtered cloud in Meshcat. Running them on a station is
:mod:`handover_drake.apps.cloud`.
"""

import dataclasses

import numpy as np
from pydrake.geometry import Meshcat, Rgba
from pydrake.math import RigidTransform
from pydrake.perception import BaseField, Fields, PointCloud
from pydrake.systems.framework import Diagram, DiagramBuilder

from handover_drake.perception.config import PerceptionConfig
from handover_drake.perception.results import CloudResult
from handover_drake.perception.systems import (
    CloudFilter,
    HandRegistration,
    HandShapesFromState,
    PointCloudAcquisition,
    to_point_cloud,
)
from handover_drake.station.builder import Station
from handover_drake.station.hands import model_name
from handover_drake.station.icub import forearm_links, hand_frame

KEPT_RGBA = Rgba(0.0, 0.0, 1.0, 1.0)


def hand_bodies(station: Station, side: str) -> list:
    """The bodies of the hand model (palm, finger links): exact primitives."""
    plant = station.plant
    return [plant.get_body(i) for i in plant.GetBodyIndices(station.hands[side])]


def hand_parts(station: Station, side: str) -> list[tuple[list, str]]:
    """The bodies of the kinematic filter: the hand model's primitives and the
    forearm and wrist links (meshes, as their bounding boxes), all visual."""
    arm = [station.plant.GetBodyByName(link, station.icub) for link in forearm_links(side)]
    return [(hand_bodies(station, side) + arm, "visual")]


@dataclasses.dataclass(frozen=True)
class PerceptionSystems:
    """The perception systems wired to a station in a builder: hand_shapes, the kinematic
    filter's (hand model and forearm); registration_shapes, the hand model's alone."""

    acquisition: PointCloudAcquisition
    hand_shapes: HandShapesFromState
    registration_shapes: HandShapesFromState
    registration: HandRegistration
    cloud_filter: CloudFilter


def add_perception(
    builder: DiagramBuilder,
    station_system: Diagram,
    station: Station,
    config: PerceptionConfig,
    first_hand: str,
) -> PerceptionSystems:
    """Add the acquisition, hand shapes and filter systems to `builder`, fed by the
    station's outputs (`station_system` is `station.diagram` added to `builder`)."""
    plant = station.plant
    acquisition = builder.AddSystem(PointCloudAcquisition(config.acquisition))
    acquisition.set_name("perception.acquisition")
    builder.Connect(
        station_system.GetOutputPort("camera.point_cloud"),
        acquisition.GetInputPort("point_cloud"),
    )
    builder.Connect(station_system.GetOutputPort("camera.X_WC"), acquisition.GetInputPort("X_WC"))
    hand = model_name(first_hand)
    builder.Connect(
        station_system.GetOutputPort(f"{hand}.X_WH"), acquisition.GetInputPort("X_WH1")
    )
    shapes = builder.AddSystem(
        HandShapesFromState(
            plant,
            station.scene_graph.model_inspector(),
            [station.icub, station.hands[first_hand]],
            hand_parts(station, first_hand),
            plant.GetFrameByName(hand_frame(first_hand), station.icub),
        )
    )
    shapes.set_name("perception.hand_shapes")
    model_shapes = builder.AddSystem(
        HandShapesFromState(
            plant,
            station.scene_graph.model_inspector(),
            [station.icub, station.hands[first_hand]],
            [(hand_bodies(station, first_hand), "visual")],
            plant.GetFrameByName(hand_frame(first_hand), station.icub),
        )
    )
    model_shapes.set_name("perception.hand_model_shapes")
    for system in (shapes, model_shapes):
        builder.Connect(station_system.GetOutputPort("icub.state"), system.get_input_port(0))
        builder.Connect(station_system.GetOutputPort(f"{hand}.state"), system.get_input_port(1))
    registration = builder.AddSystem(HandRegistration(config.registration))
    registration.set_name("perception.hand_registration")
    builder.Connect(acquisition.GetOutputPort("cloud"), registration.GetInputPort("cloud"))
    builder.Connect(
        model_shapes.GetOutputPort("hand_shapes"), registration.GetInputPort("hand_shapes")
    )
    cloud_filter = builder.AddSystem(CloudFilter(config.cloud_filter, first_hand))
    cloud_filter.set_name("perception.cloud_filter")
    builder.Connect(registration.GetOutputPort("cloud"), cloud_filter.GetInputPort("cloud"))
    builder.Connect(shapes.GetOutputPort("hand_shapes"), cloud_filter.GetInputPort("hand_shapes"))
    return PerceptionSystems(acquisition, shapes, model_shapes, registration, cloud_filter)


def show_clouds(
    meshcat: Meshcat, raw: CloudResult, filtered: CloudResult, X_WH1: RigidTransform
) -> None:
    """Meshcat "/clouds/raw" (the acquired points in their colours) and "/clouds/kept"
    (the filtered points in blue, as in Fig. 4), posed at the first hand's frame."""
    meshcat.SetTransform("/clouds", X_WH1)
    meshcat.SetObject("/clouds/raw", to_point_cloud(raw), point_size=0.002)
    kept = PointCloud(len(filtered), Fields(BaseField.kXYZs))
    kept.mutable_xyzs()[:] = np.asarray(filtered.points, dtype=np.float32).T
    meshcat.SetObject("/clouds/kept", kept, point_size=0.003, rgba=KEPT_RGBA)
