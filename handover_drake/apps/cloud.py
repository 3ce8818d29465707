"""Acquisition and filtering on the simulated station (paper Sec. 3.2, Fig. 4).

:func:`run_cloud` builds the station with the perception systems
(:func:`handover_drake.perception.station_cloud.add_perception`), evaluates them once at the
station's default (home) state and scores the filtered cloud with the label image;
:func:`registration_case` gives the hand registration's inputs and right answer.
"""

import dataclasses
import time

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.systems.framework import Diagram, DiagramBuilder

from handover_drake.perception.filters import coarse_box_filter
from handover_drake.perception.results import CloudResult
from handover_drake.perception.scores import ObjectScores, object_scores
from handover_drake.perception.station_cloud import add_perception, show_clouds
from handover_drake.scenario import Scenario
from handover_drake.station.builder import Station, build_station
from handover_drake.station.camera import X_head_camera, gaze_neck_angles
from handover_drake.station.hand_shapes import HandShapes
from handover_drake.station.hands import model_name
from handover_drake.station.icub import controlled_joints
from handover_drake.station.noise import believed_to_true, draw_noise


@dataclasses.dataclass
class CloudRun:
    """One acquisition and filtering on the station, scored with the label image.

    raw: the acquired blob in H1; registered: the blob after the hand registration;
    filtered: after the coarse and hand filters;
    coarse: how many raw points the coarse box kept; shapes: the hand's
    geometry in H1 (before any injected error); labels: the label image,
    row-major; X_WH1: the first hand's pose; seconds: wall time of the
    acquisition and of the registration and filtering (hand shapes included).
    """

    object: str
    first_hand: str
    method: str
    raw: CloudResult
    registered: CloudResult
    filtered: CloudResult
    coarse: int
    scores: ObjectScores
    shapes: HandShapes
    labels: np.ndarray
    object_label: int
    X_WH1: RigidTransform
    seconds: dict[str, float]

    def as_dict(self) -> dict:
        """The counts, scores and times, for JSON."""
        return {
            "object": self.object,
            "first_hand": self.first_hand,
            "method": self.method,
            "ok": self.filtered.ok,
            "reason": self.filtered.reason,
            "counts": {"raw": len(self.raw), "coarse": self.coarse, "filtered": len(self.filtered)},
            "stages": self.filtered.counts,
            "hand_shift": [float(v) for v in self.filtered.hand_shift],
            "registration_note": self.filtered.registration_note,
            "scores": dataclasses.asdict(self.scores),
            "seconds": self.seconds,
        }



def score(
    raw: CloudResult, filtered: CloudResult, scenario: Scenario, labels: np.ndarray, label: int
) -> tuple[int, ObjectScores]:
    """The coarse count and the scores of `filtered` (reference: object points of `raw`
    inside the coarse box)."""
    box = scenario.perception.cloud_filter.coarse.box(scenario.first_hand)
    reference = raw.indices[coarse_box_filter(raw.points, box)]
    return len(reference), object_scores(filtered.indices, reference, labels, label)



def build_cloud_diagram(
    scenario: Scenario, meshcat: Meshcat | None = None
) -> tuple[Diagram, Station]:
    """The station with the perception systems of the scenario's config."""
    station = build_station(scenario, meshcat=meshcat)
    builder = DiagramBuilder()
    station_system = builder.AddSystem(station.diagram)
    systems = add_perception(
        builder, station_system, station, scenario.perception, scenario.first_hand
    )
    builder.ExportOutput(systems.acquisition.GetOutputPort("cloud"), "perception.cloud")
    builder.ExportOutput(
        systems.registration.GetOutputPort("cloud"), "perception.registered_cloud")
    builder.ExportOutput(systems.hand_shapes.GetOutputPort("hand_shapes"), "perception.hand_shapes")
    builder.ExportOutput(
        systems.registration_shapes.GetOutputPort("hand_shapes"), "perception.hand_model_shapes")
    builder.ExportOutput(
        systems.cloud_filter.GetOutputPort("filtered_cloud"), "perception.filtered_cloud"
    )
    for i in range(station.diagram.num_output_ports()):
        port = station_system.get_output_port(i)
        builder.ExportOutput(port, port.get_name())
    diagram = builder.Build()
    diagram.set_name("station_with_perception")
    return diagram, station



def run_cloud(scenario: Scenario, meshcat: Meshcat | None = None) -> CloudRun:
    """Acquire and filter one cloud at the station's home state, with the scenario's method."""
    diagram, station = build_cloud_diagram(scenario, meshcat)
    context = diagram.CreateDefaultContext()
    start = time.perf_counter()
    raw = diagram.GetOutputPort("perception.cloud").Eval(context)
    acquired = time.perf_counter()
    registered = diagram.GetOutputPort("perception.registered_cloud").Eval(context)
    filtered = diagram.GetOutputPort("perception.filtered_cloud").Eval(context)
    done = time.perf_counter()
    labels = np.asarray(diagram.GetOutputPort("camera.label_image").Eval(context).data).reshape(-1)
    coarse, scores = score(registered, filtered, scenario, labels, station.object_body_index)
    X_WH1 = diagram.GetOutputPort(f"{model_name(scenario.first_hand)}.X_WH").Eval(context)
    if meshcat is not None:
        diagram.ForcedPublish(context)
        show_clouds(meshcat, raw, filtered, X_WH1)
    return CloudRun(
        object=scenario.object,
        first_hand=scenario.first_hand,
        method=scenario.perception.cloud_filter.method,
        raw=raw,
        registered=registered,
        filtered=filtered,
        coarse=coarse,
        scores=scores,
        shapes=diagram.GetOutputPort("perception.hand_shapes").Eval(context),
        labels=labels,
        object_label=station.object_body_index,
        X_WH1=X_WH1,
        seconds={"acquisition": acquired - start, "filter": done - acquired},
    )



@dataclasses.dataclass(frozen=True)
class RegistrationCase:
    """The hand registration's inputs on the station, and its right answer.

    cloud: the acquired blob in H1, not registered; shapes: the hand model's geometry in H1
    at the measured joint angles; seen_at (3,): where the scenario's drawn camera-to-arm
    calibration error puts the first hand's origin in H1, the shift an exact registration
    returns (near the hand, where the error's rotation moves points alike)."""

    cloud: CloudResult
    shapes: HandShapes
    seen_at: np.ndarray



def registration_case(scenario: Scenario, gaze: bool = False) -> RegistrationCase:
    """The station at home, or with the head turned as the handover's GAZE turns it to the
    object's nominal place in the first hand (`gaze`)."""
    diagram, station = build_cloud_diagram(scenario)
    context = diagram.CreateDefaultContext()
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    X_WH1 = diagram.GetOutputPort(f"{model_name(scenario.first_hand)}.X_WH").Eval(context)
    if gaze:
        gaze_neck_angles(station.plant, plant_context,
                         X_WH1 @ station.X_H1O_start.translation(), scenario.camera)
    head = station.plant.GetBodyByName("head", station.icub).body_frame()
    X_WC = head.CalcPoseInWorld(plant_context) @ X_head_camera(scenario.camera)
    X_CCb = draw_noise(scenario.noise, scenario.seed, controlled_joints()).X_CCb
    return RegistrationCase(
        cloud=diagram.GetOutputPort("perception.cloud").Eval(context),
        shapes=diagram.GetOutputPort("perception.hand_model_shapes").Eval(context),
        seen_at=X_WH1.inverse() @ (believed_to_true(X_WC, X_CCb) @ X_WH1.translation()),
    )
