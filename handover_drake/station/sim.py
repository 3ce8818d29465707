"""`handover sim`: the station with the object closed into the first hand.

The simple finger closing of the station demo: every proximal joint of the
first hand pushes with the squeeze effort (see squeeze_effort) plus a weak centring
spring about its touching angle (it keeps opposing fingers from pushing the object out
along the grasp axis: docs/references.md#centring-spring), the
second hand stays open, the arms hold their home posture. The full tactile
stabilizer of Sec. 3.1 lives in handover_drake.grasp.
"""

import dataclasses
import time
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, DiagramBuilder
from pydrake.systems.primitives import AffineSystem, ConstantVectorSource

from handover_drake.scenario import Scenario
from handover_drake.station.builder import OPEN_PROXIMAL, Station, build_station
from handover_drake.station.contacts import ContactPairs
from handover_drake.station.hands import (
    FINGERS,
    OPEN_EFFORT,
    fingertip_body,
    model_name,
    proximal_selector,
    proximal_spring,
)


@dataclasses.dataclass
class SimResult:
    """What `handover sim` reports."""

    object: str
    first_hand: str
    duration: float
    wall_seconds: float
    real_time_factor: float
    displacement_mm: float
    """Translation of the object in the first hand's frame, start to end."""
    rotation_deg: float
    fell: bool
    """The object ended more than 5 cm from where it started in the hand."""
    fingertip_forces: dict[str, float]
    """Contact force magnitude on each fingertip of the first hand at the end (N)."""
    record: str | None = None

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def squeeze_effort(station: Station) -> float:
    """The scenario's squeeze_effort, or when 0 one from the object's mass (see Scenario)."""
    if station.scenario.squeeze_effort > 0:
        return station.scenario.squeeze_effort
    return 0.5 + 3.0 * max(0.0, station.object_model.spec.mass - 0.5)


def _squeeze(station: Station, side: str) -> AffineSystem:
    """The first hand squeezes about its touching angles; the other stays open."""
    plant, hand = station.plant, station.hands[side]
    if side != station.scenario.first_hand:
        return proximal_spring(plant, hand, side, OPEN_EFFORT, np.full(3, OPEN_PROXIMAL))
    q_default = plant.GetDefaultPositions(hand)
    q_touch = proximal_selector(plant, hand, side) @ np.concatenate(
        [q_default, np.zeros_like(q_default)]
    )
    return proximal_spring(plant, hand, side, squeeze_effort(station), q_touch)


def _X_HO(station: Station, context: Context) -> RigidTransform:
    diagram = station.diagram
    X_WH = diagram.GetOutputPort(f"{model_name(station.scenario.first_hand)}.X_WH").Eval(context)
    return X_WH.inverse() @ diagram.GetOutputPort("object.X_WO").Eval(context)


def fingertip_forces(station: Station, station_context: Context) -> dict[str, float]:
    """Magnitude of the object's contact force on each first-hand fingertip (N), point and
    hydroelastic contacts alike."""
    plant = station.plant
    side = station.scenario.first_hand
    tips = {int(plant.GetBodyByName(fingertip_body(side, f)).index()): f for f in FINGERS}
    forces = dict.fromkeys(FINGERS, 0.0)
    contacts = station.diagram.GetOutputPort("contact_results").Eval(station_context)
    for contact in ContactPairs(plant)(contacts):
        bodies = {int(contact.body_a), int(contact.body_b)}
        if station.object_body_index in bodies:
            for tip in bodies & tips.keys():
                forces[tips[tip]] += float(np.linalg.norm(contact.force_W))
    return forces


def simulate_station(
    scenario: Scenario,
    duration: float,
    meshcat: Meshcat | None = None,
    record: Path | None = None,
) -> SimResult:
    """Simulate the held object for `duration` seconds; optionally record an HTML replay."""
    if not duration > 0:
        raise ValueError(f"duration must be positive, got {duration}")
    if record is not None and meshcat is None:
        meshcat = Meshcat()
    station = build_station(scenario, meshcat)
    builder = DiagramBuilder()
    station_system = builder.AddSystem(station.diagram)
    home = builder.AddSystem(ConstantVectorSource(station.home_desired_state))
    builder.Connect(home.get_output_port(), station_system.GetInputPort("icub.desired_state"))
    for side in station.hands:
        name = model_name(side)
        squeeze = builder.AddSystem(_squeeze(station, side))
        builder.Connect(station_system.GetOutputPort(f"{name}.state"), squeeze.get_input_port())
        builder.Connect(
            squeeze.get_output_port(), station_system.GetInputPort(f"{name}.finger_effort")
        )
        distal = builder.AddSystem(ConstantVectorSource(np.full(3, scenario.distal_angle)))
        builder.Connect(
            distal.get_output_port(), station_system.GetInputPort(f"{name}.distal_targets")
        )
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    station_context = station.diagram.GetMyContextFromRoot(context)
    X_HO_start = _X_HO(station, station_context)
    if meshcat is not None and record is not None:
        meshcat.StartRecording()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    X_HO_end = _X_HO(station, station_context)
    if meshcat is not None and record is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        record.parent.mkdir(parents=True, exist_ok=True)
        record.write_text(meshcat.StaticHtml())
    delta = X_HO_start.inverse() @ X_HO_end
    displacement = float(np.linalg.norm(X_HO_end.translation() - X_HO_start.translation()))
    return SimResult(
        object=station.object_model.name,
        first_hand=scenario.first_hand,
        duration=duration,
        wall_seconds=wall,
        real_time_factor=duration / wall,
        displacement_mm=1000 * displacement,
        rotation_deg=float(np.degrees(delta.rotation().ToAngleAxis().angle())),
        fell=displacement > 0.05,
        fingertip_forces=fingertip_forces(station, station_context),
        record=str(record) if record is not None else None,
    )
