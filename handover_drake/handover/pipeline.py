"""The whole handover pipeline (paper Fig. 1) as one Diagram, and one run of it.

Station (plant, camera), per hand a TactileSensor and GraspStabilizer
(Sec. 3.1), the giver's support of the first grasp, the perception systems
(Sec. 3.2), the InHandLocalizer (Sec. 3.3; fed the camera's origin in H1, and with
localization.tactile the first hand's fingertip contacts), the PoseSelector (Sec. 3.4) and the
HandoverSupervisor (Sec. 3.5) that drives the arms and both hands. A scenario's faults sit
between the systems they corrupt and the supervisor (handover.faults, station.faults).
"""

import dataclasses
import functools
import time
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Mesh, Meshcat, Rgba
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import MatrixGain

from handover_drake.grasp.gmm import GraspGMM
from handover_drake.grasp.wiring import (
    HandController,
    WeightSupport,
    add_hand_controller,
    automatic_grip_strength,
    set_grasp_start,
)
from handover_drake.handover.faults import add_faults
from handover_drake.handover.supervisor import Stage, Supervisor, SupervisorState
from handover_drake.handover.system import HandoverSupervisor
from handover_drake.localization.model import MeshDistanceModel, surface_samples
from handover_drake.localization.system import InHandLocalizer, TouchedPoints
from handover_drake.localization.views import add_s
from handover_drake.objects import ObjectModel
from handover_drake.perception.results import CloudResult
from handover_drake.perception.station_cloud import add_perception, hand_bodies, show_clouds
from handover_drake.perception.systems import HandShapesFromState
from handover_drake.perception.two_hands_system import TwoHandLook
from handover_drake.pose_selection.engine import PoseSelectionEngine
from handover_drake.pose_selection.picture import publish_to_meshcat
from handover_drake.pose_selection.system import PoseSelector
from handover_drake.scenario import Scenario
from handover_drake.station.builder import Station, build_station
from handover_drake.station.config import HandConfig
from handover_drake.station.hands import FINGERS, behind_palm, finger_base, model_name, palm_face
from handover_drake.station.icub import arm_joints, controlled_joints, hand_frame
from handover_drake.station.mesh_queries import MeshQueries
from handover_drake.station.selectors import state_selector

SUPPORT_HOLD = 0.2
"""The giver lets go this long after the first hand has closed (s)."""


def surface_distance(queries: MeshQueries, X_HO: RigidTransform) -> float:
    """Distance [m] from the hand frame H's origin to the surface of the object at X_HO
    (`queries` on its mesh in O); 0 when the origin is inside the mesh."""
    p_OH = X_HO.inverse().translation()
    return max(float(queries.signed_distance(p_OH[None])[0]), 0.0)


def finger_reach(hand: HandConfig, side: str) -> float:
    """The farthest [m] a fingertip's surface gets from the hand frame H: a finger's base,
    its proximal and distal links and the fingertip sphere's radius, end to end (the
    triangle inequality's bound over every joint angle). An object whose surface is farther
    from H than this cannot be touched by that hand, whatever its size."""
    return max(float(np.linalg.norm(finger_base(hand, side, finger))) + length_1 + length_2
               + hand.fingertip_radius
               for finger, length_1, length_2 in zip(FINGERS, hand.proximal_lengths,
                                                     hand.distal_lengths, strict=True))


def camera_origin(cloud: CloudResult, X_WC: RigidTransform, X_WH1: RigidTransform) -> np.ndarray:
    """The camera's origin (3,) in the cloud's frame (m), moved as its points were: p_H1C of
    the X_WC and X_WH1 that acquisition expressed them with (perception.acquisition), the
    origin for a cloud still in C, moved by the registration's hand_rotation and hand_shift;
    so the rays from it to the points are the camera's rays, whatever the calibration error."""
    p_FC = (X_WH1.inverse() @ X_WC).translation() if cloud.frame == "H1" else np.zeros(3)
    return np.asarray(cloud.hand_rotation, dtype=float) @ p_FC + np.asarray(cloud.hand_shift,
                                                                           dtype=float)


class CloudPoints(LeafSystem):
    """The xyz of a CloudResult, as the (N, 3) array the localizer takes (empty if not ok),
    and its "viewpoint", :func:`camera_origin` of the "X_WC" and "X_WH1" inputs (connect the
    ports perception's acquisition reads)."""

    def __init__(self):
        super().__init__()
        self._cloud = self.DeclareAbstractInputPort(
            "cloud", AbstractValue.Make(CloudResult()))
        self._X_WC = self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self._X_WH1 = self.DeclareAbstractInputPort("X_WH1", AbstractValue.Make(RigidTransform()))
        self.DeclareAbstractOutputPort(
            "points", lambda: AbstractValue.Make(np.zeros((0, 3))), self._calc
        )
        self.DeclareVectorOutputPort("viewpoint", 3, self._calc_viewpoint)

    def _calc(self, context: Context, output: AbstractValue) -> None:
        cloud = self._cloud.Eval(context)
        output.set_value(cloud.points if cloud.ok else np.zeros((0, 3)))

    def _calc_viewpoint(self, context: Context, output) -> None:
        output.SetFromVector(camera_origin(self._cloud.Eval(context), self._X_WC.Eval(context),
                                           self._X_WH1.Eval(context)))


class RelativePose(LeafSystem):
    """X_AB = X_WA^-1 X_WB from two world poses (ports "X_WA", "X_WB" in, "X_AB" out)."""

    def __init__(self):
        super().__init__()
        for name in ("X_WA", "X_WB"):
            self.DeclareAbstractInputPort(name, AbstractValue.Make(RigidTransform()))
        self.DeclareAbstractOutputPort(
            "X_AB", lambda: AbstractValue.Make(RigidTransform()), self._calc
        )

    def _calc(self, context: Context, output: AbstractValue) -> None:
        X_WA = self.GetInputPort("X_WA").Eval(context)
        output.set_value(X_WA.inverse() @ self.GetInputPort("X_WB").Eval(context))


@dataclasses.dataclass
class HandoverSetup:
    """The built pipeline and the handles to run and read it."""

    diagram: Diagram
    station: Station
    station_system: Diagram
    controllers: dict[str, HandController]
    supervisor: HandoverSupervisor
    localizer: InHandLocalizer

    def supervisor_state(self, context: Context) -> SupervisorState:
        return self.supervisor.state(self.supervisor.GetMyContextFromRoot(context))

    def _X_HO(self, context: Context, side: str) -> RigidTransform:
        station_context = self.station_system.GetMyContextFromRoot(context)
        X_WH = self.station_system.GetOutputPort(f"{model_name(side)}.X_WH").Eval(
            station_context
        )
        return X_WH.inverse() @ self.station_system.GetOutputPort("object.X_WO").Eval(
            station_context
        )

    @functools.cached_property
    def _object_queries(self) -> MeshQueries:
        mesh = self.station.object_model.mesh
        return MeshQueries(mesh.vertices, mesh.faces)

    def object_distance_from(self, context: Context, side: str) -> float:
        """:func:`surface_distance` of the hand `side`, by the simulator's poses."""
        return surface_distance(self._object_queries, self._X_HO(context, side))

    def within_reach(self, context: Context, side: str) -> bool:
        """Whether the object's surface is within :func:`finger_reach` of hand `side`, by the
        simulator's poses."""
        return (self.object_distance_from(context, side)
                < finger_reach(self.station.scenario.hand, side))

    def holds(self, context: Context, side: str) -> bool:
        """Whether hand `side` holds the object now, by the simulator: its surface within
        :func:`finger_reach` of the hand, so that the touch is the object's, and at least two
        fingertips touching. The surface, not the centre, since a long object held near one
        end has its centre far from the hand."""
        tactile = self.controllers[side].tactile
        touching = tactile.GetOutputPort("in_contact").Eval(tactile.GetMyContextFromRoot(context))
        return self.within_reach(context, side) and int(np.sum(touching > 0.5)) >= 2


def build_handover(
    scenario: Scenario, meshcat: Meshcat | None = None, gmm: GraspGMM | None = None
) -> HandoverSetup:
    """The pipeline Diagram for a validated scenario."""
    station = build_station(scenario, meshcat)
    plant = station.plant
    first, second = scenario.first_hand, scenario.second_hand
    builder = DiagramBuilder()
    st = builder.AddSystem(station.diagram)
    controllers = {side: add_hand_controller(builder, st, station, side, gmm)
                   for side in (first, second)}
    support = builder.AddSystem(WeightSupport(
        plant, station.object_body_index, station.object_model.center_of_mass, SUPPORT_HOLD))
    builder.Connect(controllers[first].stabilizer.GetOutputPort("mode"), support.get_input_port())
    builder.Connect(support.get_output_port(), st.GetInputPort("applied_spatial_force"))

    perception = add_perception(builder, st, station, scenario.perception, first)
    points = builder.AddSystem(CloudPoints())
    builder.Connect(
        perception.cloud_filter.GetOutputPort("filtered_cloud"), points.GetInputPort("cloud")
    )
    builder.Connect(st.GetOutputPort("camera.X_WC"), points.GetInputPort("X_WC"))
    builder.Connect(st.GetOutputPort(f"{model_name(first)}.X_WH"), points.GetInputPort("X_WH1"))
    free_space = (
        behind_palm(scenario.hand, first, station.object_model.diameter)
        if scenario.localization.free_space else None
    )
    localizer = builder.AddSystem(
        InHandLocalizer(
            station.object_model.mesh, scenario.localization, scenario.seed, free_space
        )
    )
    localizer.set_name("localizer")
    builder.Connect(points.GetOutputPort("points"), localizer.GetInputPort("cloud"))
    builder.Connect(points.GetOutputPort("viewpoint"), localizer.GetInputPort("viewpoint"))
    if scenario.localization.tactile:
        touched = builder.AddSystem(TouchedPoints())
        touched.set_name("first_hand_contacts")
        for port in ("contact_points", "in_contact"):
            builder.Connect(controllers[first].tactile.GetOutputPort(port),
                            touched.GetInputPort(port))
        builder.Connect(touched.get_output_port(), localizer.GetInputPort("contacts"))
    engine = PoseSelectionEngine(station.object_model, first, scenario.pose_selection)
    selector = builder.AddSystem(PoseSelector(engine))
    selector.set_name("pose_selector")
    tactile = {role: {name: controllers[side].tactile.GetOutputPort(port)
                      for name, port in (("forces", "force_magnitudes"),
                                         ("in_contact", "in_contact"))}
               for role, side in (("first", first), ("second", second))}
    faulted = add_faults(builder, scenario.faults, tactile, localizer.GetOutputPort("estimate"),
                         selector.GetOutputPort("selection"))
    builder.Connect(faulted.X_H1O or localizer.GetOutputPort("X_H1O"),
                    selector.GetInputPort("X_H1O"))
    arm_names = arm_joints(first) + arm_joints(second)
    arms = builder.AddSystem(MatrixGain(state_selector(plant, station.icub, arm_names)))
    arms.set_name("arm_positions")
    builder.Connect(st.GetOutputPort("icub.state"), arms.get_input_port())
    builder.Connect(arms.get_output_port(), selector.GetInputPort("q_arms"))

    names = controlled_joints()
    core = Supervisor(
        scenario.supervisor,
        station.home_desired_state[: len(names)],
        np.array([names.index(j) for j in arm_joints(first)]),
        np.array([names.index(j) for j in arm_joints(second)]),
    )
    model = station.object_model
    supervisor = builder.AddSystem(HandoverSupervisor(
        core, scenario.perception_gate, plant, scenario.camera,
        station.X_H1O_start.translation(), first, second,
        second_grip=(
            None if scenario.grasp_controller.object_position.grip_strength > 0.0
            else lambda arm, spread: automatic_grip_strength(model, "second", arm, spread)
        ),
        distances=MeshDistanceModel(model.mesh),
        second_palm_H2=palm_face(scenario.hand, second),
    ))
    supervisor.set_name("supervisor")
    encoders = builder.AddSystem(MatrixGain(state_selector(plant, station.icub, names)))
    encoders.set_name("controlled_positions")
    builder.Connect(st.GetOutputPort("icub.state"), encoders.get_input_port())
    builder.Connect(encoders.get_output_port(), supervisor.GetInputPort("q_measured"))
    builder.Connect(controllers[second].tactile.GetOutputPort("contact_points"),
                    supervisor.GetInputPort("second_contact_points"))
    truth = builder.AddSystem(RelativePose())
    truth.set_name("X_H1O_true")
    builder.Connect(st.GetOutputPort(f"{model_name(first)}.X_WH"), truth.GetInputPort("X_WA"))
    builder.Connect(st.GetOutputPort("object.X_WO"), truth.GetInputPort("X_WB"))
    builder.Connect(truth.get_output_port(), supervisor.GetInputPort("X_H1O_true"))
    builder.Connect(
        supervisor.GetOutputPort("icub.desired_state"), st.GetInputPort("icub.desired_state")
    )
    for role, side in (("first", first), ("second", second)):
        controller = controllers[side]
        builder.Connect(
            supervisor.GetOutputPort(f"{role}_command"),
            controller.stabilizer.GetInputPort("command"),
        )
        builder.Connect(
            controller.stabilizer.GetOutputPort("mode"), supervisor.GetInputPort(f"{role}_mode")
        )
        for name in ("in_contact", "forces"):
            builder.Connect(faulted.touch.get((role, name), tactile[role][name]),
                            supervisor.GetInputPort(f"{role}_{name}"))
        builder.Connect(
            controller.stabilizer.GetOutputPort("force_setpoints"),
            supervisor.GetInputPort(f"{role}_force_setpoints"),
        )
    builder.Connect(
        supervisor.GetOutputPort("second_grip_strength"),
        controllers[second].stabilizer.GetInputPort("grip_strength"),
    )
    builder.Connect(
        supervisor.GetOutputPort("second_hold_alpha"),
        controllers[second].stabilizer.GetInputPort("hold_alpha"),
    )
    builder.Connect(
        perception.cloud_filter.GetOutputPort("filtered_cloud"),
        supervisor.GetInputPort("filtered_cloud"),
    )
    builder.Connect(faulted.estimate or localizer.GetOutputPort("estimate"),
                    supervisor.GetInputPort("estimate"))
    builder.Connect(faulted.selection or selector.GetOutputPort("selection"),
                    supervisor.GetInputPort("selection"))
    look = _add_two_hand_look(builder, st, station, scenario, perception.registration_shapes)
    builder.Connect(look.get_output_port(), supervisor.GetInputPort("two_hand_fit"))
    diagram = builder.Build()
    diagram.set_name("handover")
    return HandoverSetup(diagram, station, st, controllers, supervisor, localizer)


def _add_two_hand_look(builder: DiagramBuilder, st: Diagram, station: Station,
                       scenario: Scenario, first_shapes: HandShapesFromState) -> TwoHandLook:
    """The look at both hands (corrections.second_hand_look): the camera's cloud, the first
    hand's model shapes and the second hand's, placed in H1 by the encoders' kinematics."""
    plant, second = station.plant, scenario.second_hand
    second_shapes = builder.AddSystem(HandShapesFromState(
        plant, station.scene_graph.model_inspector(), [station.icub, station.hands[second]],
        [(hand_bodies(station, second), "visual")],
        plant.GetFrameByName(hand_frame(scenario.first_hand), station.icub)))
    second_shapes.set_name("perception.second_hand_shapes")
    builder.Connect(st.GetOutputPort("icub.state"), second_shapes.get_input_port(0))
    builder.Connect(st.GetOutputPort(f"{model_name(second)}.state"),
                    second_shapes.get_input_port(1))
    corrections = scenario.supervisor.corrections
    look = builder.AddSystem(TwoHandLook(scenario.perception.acquisition,
                                         corrections.first_registration,
                                         corrections.second_registration))
    look.set_name("perception.two_hand_look")
    builder.Connect(st.GetOutputPort("camera.point_cloud"), look.GetInputPort("point_cloud"))
    builder.Connect(st.GetOutputPort("camera.X_WC"), look.GetInputPort("X_WC"))
    builder.Connect(st.GetOutputPort(f"{model_name(scenario.first_hand)}.X_WH"),
                    look.GetInputPort("X_WH1"))
    builder.Connect(first_shapes.GetOutputPort("hand_shapes"), look.GetInputPort("first_shapes"))
    builder.Connect(second_shapes.GetOutputPort("hand_shapes"),
                    look.GetInputPort("second_shapes"))
    return look


@dataclasses.dataclass
class HandoverResult:
    """What `handover run` reports."""

    object: str
    first_hand: str
    success: bool
    failure_reason: str
    stage_seconds: dict[str, float]
    """Simulated seconds spent in each stage, and wall seconds of each perception step."""
    localization_error: float | None
    """ADD-S (m) of the estimate used, against the simulator's X_H1O at that time."""
    selected_candidate: int | None
    simulated_seconds: float
    wall_seconds: float
    real_time_factor: float
    history: list[tuple[float, str]]
    retries: list[tuple[float, str]]
    """Failures that were retried before the end, with their simulated times."""
    record: str | None = None
    second_grip_strength: float | None = None
    """The grip strength g (N) the plan asked of the second hand for the selected pose."""
    alarms: list[tuple[float, str]] = dataclasses.field(default_factory=list)
    """The sensor faults the supervisor noticed, with their simulated times."""
    held_by: str = ""
    """Which hand holds the object at the end by the simulator (HandoverSetup.holds): "first",
    "second", or "" for neither."""
    second_hand_look: dict | None = None
    """What the look at both hands measured (HandoverSupervisor.correct), when it ran."""
    second_grasps: list[dict] = dataclasses.field(default_factory=list)
    """Each second grasp's object position in the second hand as it started to close, true
    and planned (m), their distance, and what the tactile approach measured: scoring only
    (_second_grasp_error)."""

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _stage_seconds(state: SupervisorState, end: float) -> dict[str, float]:
    seconds: dict[str, float] = {}
    times = [t for t, _ in state.history] + [end]
    for (start, name), stop in zip(state.history, times[1:], strict=True):
        seconds[name.lower()] = seconds.get(name.lower(), 0.0) + stop - start
    if state.perception is not None:
        for name, wall in state.perception.record.get("seconds", {}).items():
            seconds[f"{name}_wall"] = wall
    return seconds


def show_perception(meshcat: Meshcat, model: ObjectModel, record: dict) -> None:
    """The last perception in Meshcat: the filtered cloud (blue, Fig. 4), the estimated
    object (translucent green, Fig. 6) and the ranked candidates (red to green, the
    selected one blue, Fig. 16), where the first hand was when it looked."""
    X_WH1 = record["X_WH1"]
    cloud = record["cloud"]
    show_clouds(meshcat, cloud, cloud, X_WH1)
    estimate = record.get("estimate")
    if estimate is not None and estimate.ok:
        meshcat.SetObject("/estimate", Mesh(str(model.mesh_path), model.spec.mesh_scale),
                          Rgba(0.1, 0.9, 0.2, 0.4))
        meshcat.SetTransform("/estimate", X_WH1 @ estimate.X_H1O)
    selection = record.get("selection")
    if selection is not None:
        publish_to_meshcat(meshcat, X_WH1, selection)


def _second_grasp_error(setup: HandoverSetup, context: Context, second_hand: str) -> dict:
    """Where the object truly is in the second hand as it starts to close (within the 0.1 s
    the run advances by), against where the plan put it (HandoverSupervisor.planned_object
    at q_final, before a tactile re-centring moved it): for scoring only (m, second hand
    frame)."""
    state = setup.supervisor_state(context)
    plan, estimate = state.perception.plan, state.perception.record["estimate"]
    supervisor = setup.supervisor
    touch = state.perception.record.get("tactile_second_grasp") or {}
    planned = (np.asarray(touch["intended"]) if "intended" in touch
               else supervisor.planned_object(plan, estimate.X_H1O, plan.q_final)[:3, 3])
    true = setup._X_HO(context, second_hand).translation()
    return {"stage_start": state.stage_start, "t": float(context.get_time()),
            "planned": planned.tolist(), "true": true.tolist(),
            "error": float(np.linalg.norm(true - planned)),
            "tactile_second_grasp": touch or None}


def run_handover(
    scenario: Scenario,
    meshcat: Meshcat | None = None,
    record: Path | None = None,
    gmm: GraspGMM | None = None,
    max_time: float | None = None,
) -> HandoverResult:
    """Simulate one handover to its end (or `max_time` simulated seconds; None: the
    supervisor's longest run and one second more); success as in Table 3."""
    if max_time is None:
        max_time = scenario.supervisor.longest_run() + 1.0
    if record is not None and meshcat is None:
        meshcat = Meshcat()
    setup = build_handover(scenario, meshcat, gmm)
    simulator = Simulator(setup.diagram)
    context = simulator.get_mutable_context()
    set_grasp_start(
        setup.station, setup.station.plant.GetMyMutableContextFromRoot(context), jitter=0.0
    )
    simulator.Initialize()
    if record is not None:
        meshcat.StartRecording()
    start = time.perf_counter()
    error = ""
    closings = []
    try:
        while True:
            state = setup.supervisor_state(context)
            if state.stage == Stage.SECOND_GRASP and (
                    not closings or closings[-1]["stage_start"] != state.stage_start):
                closings.append(_second_grasp_error(setup, context, scenario.second_hand))
            if state.finished or context.get_time() >= max_time:
                break
            simulator.AdvanceTo(context.get_time() + 0.1)
    except RuntimeError as exception:
        error = f"simulation failed: {str(exception).splitlines()[0]}"
    wall = time.perf_counter() - start
    state = setup.supervisor_state(context)
    if meshcat is not None and state.perception is not None and state.perception.record:
        show_perception(meshcat, setup.station.object_model, state.perception.record)
    if record is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        record.parent.mkdir(parents=True, exist_ok=True)
        record.write_text(meshcat.StaticHtml())
    t = context.get_time()
    held = setup.within_reach(context, scenario.second_hand)
    held_by = next((role for role, side in (("second", scenario.second_hand),
                                            ("first", scenario.first_hand))
                    if setup.holds(context, side)), "")
    failure = error or state.failure
    if not failure and not state.finished:
        failure = f"not finished after {max_time:g} s (stage {state.stage.name})"
    if not failure and not held:
        failure = "object not in the second hand at the end"
    localization_error, selected, second_grip, look = None, None, None, None
    if state.perception is not None:
        estimate = state.perception.record.get("estimate")
        selection = state.perception.record.get("selection")
        truth = state.perception.record.get("X_H1O_true")
        if estimate is not None and estimate.ok and truth is not None:
            model = setup.station.object_model
            localization_error = add_s(
                MeshDistanceModel(model.mesh), surface_samples(model.mesh),
                estimate.X_H1O.GetAsMatrix4(), truth.GetAsMatrix4(),
            )
        if selection is not None and selection.selected >= 0:
            selected = int(selection.selected)
        second_grip = state.perception.record.get("second_grip_strength")
        look = state.perception.record.get("second_hand_look")
    return HandoverResult(
        object=setup.station.object_model.name,
        first_hand=scenario.first_hand,
        success=not failure and state.stage == Stage.DONE,
        failure_reason=failure,
        stage_seconds=_stage_seconds(state, t),
        localization_error=localization_error,
        selected_candidate=selected,
        simulated_seconds=t,
        wall_seconds=wall,
        real_time_factor=t / wall if wall > 0 else 0.0,
        history=[(float(a), b) for a, b in state.history],
        retries=[(float(a), b) for a, b in state.retries],
        record=str(record) if record is not None else None,
        second_grip_strength=second_grip,
        alarms=[(float(a), b) for a, b in state.alarms],
        held_by=held_by,
        second_hand_look=look,
        second_grasps=closings,
    )
