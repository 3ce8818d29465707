"""The hold experiment: grasp the object with the first hand and move the arm (Sec. 3.1, 4).

The station's first hand runs the GraspStabilizer of Fig. 2 on its three
fingertip sensors (TactileSensor, hand frame), the second hand stays open,
and the first arm follows a standard motion:

- "handover": a smooth joint move of shoulder pitch and elbow that carries the
  hand about 21 cm in 2 s (like the prototype's, docs/references.md#fingertip-grasps-in-drake),
  then rest;
- "shake": the wrist pitch oscillating +-0.3 rad at 1 Hz for 3 s, with
  half-cycle ramps.

The object starts where the station puts it, the first hand's proximal joints
APPROACH_GAP short of touching it (the approach then closes them until
contact, Sec. 3.1), the object held up by a support (a force
cancelling its weight at its centre of mass, the hand of the person giving
it) while the fingers close; the support lets go SUPPORT_HOLD seconds after
the approach ends (Fig. 2: all fingertips in contact). The arm rests for
`settle` seconds, so the grasp reaches its steady state; the object's
displacement in the hand frame H is measured from then to the end. With
stabilization off the hand only closes until contact (the baseline of Table 1).
"""

import dataclasses
import math
import time
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    TrajectorySource,
    VectorLogSink,
)
from pydrake.trajectories import PiecewisePolynomial

from handover_drake.grasp.controllers import FINGERS, grip_strength
from handover_drake.grasp.gmm import GraspGMM
from handover_drake.grasp.stabilizer import GraspCommand, GraspMode, GraspStabilizerConfig
from handover_drake.grasp.systems import GraspStabilizer, TactileSensor
from handover_drake.grasp.wiring import WeightSupport, add_hand_controller, set_grasp_start
from handover_drake.scenario import Scenario
from handover_drake.station.builder import OPEN_PROXIMAL, Station, build_station
from handover_drake.station.hands import OPEN_EFFORT, model_name, proximal_spring
from handover_drake.station.icub import controlled_joints, prefix

MOTIONS = ("handover", "shake")
HANDOVER_DELTA = {"shoulder_pitch": 0.4, "elbow": -0.5}
"""Joint offsets of the handover move [rad]: the hand travels about 21 cm."""
HANDOVER_DURATION = 2.0
SHAKE_JOINT, SHAKE_AMPLITUDE, SHAKE_FREQUENCY, SHAKE_CYCLES = "wrist_pitch", 0.3, 1.0, 3
REST = 0.5
"""Rest after the motion before the final measurement [s]."""
FELL_DISTANCE = 0.05
"""The object fell if it ends this far [m] from where it was in the hand, or out of contact."""
STILL_SPEED, STILL_RATE = 0.005, math.radians(5.0)
"""A held object moves slower than these in the hand over the last 0.2 s [m/s, rad/s]."""
SAMPLE = 0.01
SUPPORT_HOLD = 0.2
"""Time the support stays after the approach, so the force loops build the grip [s]."""


@dataclasses.dataclass
class HoldResult:
    """What `handover hold` reports. status: held, unstable (still moving or a fingertip off
    the object at the end), fell, or failed (the contact solver threw)."""

    object: str
    first_hand: str
    motion: str
    stabilization: bool
    status: str
    displacement_mm: float
    """Translation of the object in the hand frame H from the settled grasp to the end."""
    rotation_deg: float
    fell: bool
    grip_strength_target: float
    """g of Eq. 1 [N] (the stabilizer's target)."""
    final_grip_strength: float
    """Eq. 1 on the measured fingertip forces at the end [N]."""
    duration: float
    wall_seconds: float
    error: str | None = None
    plot: str | None = None
    series: dict[str, list] = dataclasses.field(default_factory=dict)
    """Sampled every 10 ms: t [s], grip_strength [N], forces and force_setpoints [N]
    (thumb, index, middle), alpha_o and alpha_target [rad], displacement_mm."""

    def as_dict(self, series: bool = True) -> dict:
        d = dataclasses.asdict(self)
        if not series:
            d.pop("series")
        return d


def motion_trajectory(station: Station, motion: str, settle: float) -> PiecewisePolynomial:
    """Positions of the controlled joints (icub.controlled_joints order) over time."""
    if motion not in MOTIONS:
        raise ValueError(f"motion must be one of {MOTIONS}, got {motion!r}")
    names = controlled_joints()
    q_home = station.home_desired_state[: len(names)]
    side = station.scenario.first_hand
    if motion == "handover":
        delta = np.zeros(len(names))
        for suffix, value in HANDOVER_DELTA.items():
            delta[names.index(f"{prefix(side)}_{suffix}")] = value
        times = [0.0, settle, settle + HANDOVER_DURATION, settle + HANDOVER_DURATION + REST]
        knots = np.column_stack([q_home, q_home, q_home + delta, q_home + delta])
        zero = np.zeros((len(names), 1))
        pieces = [PiecewisePolynomial.FirstOrderHold(times[:2], knots[:, :2]),
                  PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
                      times[1:3], knots[:, 1:3], zero, zero),
                  PiecewisePolynomial.FirstOrderHold(times[2:], knots[:, 2:])]
        trajectory = pieces[0]
        for piece in pieces[1:]:
            trajectory.ConcatenateInTime(piece)
        return trajectory
    joint = names.index(f"{prefix(side)}_{SHAKE_JOINT}")
    period = 1.0 / SHAKE_FREQUENCY
    t = np.arange(0.0, SHAKE_CYCLES * period + 1e-9, 0.01)
    # The amplitude ramps up over the first half cycle and down over the last.
    ramp = np.clip(np.minimum(t, t[-1] - t) / (0.5 * period), 0.0, 1.0)
    envelope = ramp * ramp * (3.0 - 2.0 * ramp)
    offset = SHAKE_AMPLITUDE * envelope * np.sin(2.0 * np.pi * SHAKE_FREQUENCY * t)
    times = np.concatenate([[0.0], settle + t, [settle + t[-1] + REST]])
    knots = np.repeat(q_home[:, None], times.size, axis=1)
    knots[joint, 1:-1] += offset
    return PiecewisePolynomial.CubicShapePreserving(times, knots, zero_end_point_derivatives=True)


@dataclasses.dataclass
class HoldSetup:
    """The built hold diagram and the handles to read it."""

    station: Station
    simulator: Simulator
    tactile: TactileSensor
    stabilizer: GraspStabilizer
    logs: dict[str, VectorLogSink]
    config: GraspStabilizerConfig

    def station_context(self) -> Context:
        return self.station.diagram.GetMyContextFromRoot(self.simulator.get_context())

    def X_HO(self) -> RigidTransform:
        """The object in the first hand's frame now."""
        diagram, context = self.station.diagram, self.station_context()
        name = model_name(self.station.scenario.first_hand)
        X_WH = diagram.GetOutputPort(f"{name}.X_WH").Eval(context)
        return X_WH.inverse() @ diagram.GetOutputPort("object.X_WO").Eval(context)

    def in_contact(self) -> np.ndarray:
        context = self.tactile.GetMyContextFromRoot(self.simulator.get_context())
        return self.tactile.GetOutputPort("in_contact").Eval(context) > 0.5

    def mode(self) -> GraspMode:
        context = self.stabilizer.GetMyContextFromRoot(self.simulator.get_context())
        return GraspMode(int(self.stabilizer.GetOutputPort("mode").Eval(context)[0]))


def build_hold(
    scenario: Scenario,
    motion: str,
    gmm: GraspGMM | None = None,
    settle: float = 1.0,
    jitter: float = 0.0,
) -> HoldSetup:
    """The station with the first hand's TactileSensor and GraspStabilizer, the open second hand
    and the arm trajectory, in a Simulator at time 0 (object start shifted by up to `jitter`)."""
    station = build_station(scenario)
    plant, side = station.plant, scenario.first_hand
    builder = DiagramBuilder()
    st = builder.AddSystem(station.diagram)
    arm = builder.AddSystem(TrajectorySource(motion_trajectory(station, motion, settle), 1))
    builder.Connect(arm.get_output_port(), st.GetInputPort("icub.desired_state"))
    controller = add_hand_controller(builder, st, station, side, gmm)
    tactile, stabilizer = controller.tactile, controller.stabilizer
    command = builder.AddSystem(ConstantVectorSource([float(GraspCommand.GRASP)]))
    builder.Connect(command.get_output_port(), stabilizer.GetInputPort("command"))
    support = builder.AddSystem(WeightSupport(
        plant, station.object_body_index, station.object_model.center_of_mass, SUPPORT_HOLD))
    builder.Connect(stabilizer.GetOutputPort("mode"), support.get_input_port())
    builder.Connect(support.get_output_port(), st.GetInputPort("applied_spatial_force"))
    other = model_name(scenario.second_hand)
    opener = builder.AddSystem(proximal_spring(
        plant, station.hands[scenario.second_hand], scenario.second_hand, OPEN_EFFORT,
        np.full(3, OPEN_PROXIMAL)))
    builder.Connect(st.GetOutputPort(f"{other}.state"), opener.get_input_port())
    builder.Connect(opener.get_output_port(), st.GetInputPort(f"{other}.finger_effort"))
    distal = builder.AddSystem(ConstantVectorSource(np.full(3, scenario.distal_angle)))
    builder.Connect(distal.get_output_port(), st.GetInputPort(f"{other}.distal_targets"))
    logs = {}
    for key, system, port in (("forces", tactile, "force_magnitudes"),
                              ("force_setpoints", stabilizer, "force_setpoints"),
                              ("object_position", stabilizer, "object_position")):
        output = system.GetOutputPort(port)
        logs[key] = builder.AddSystem(VectorLogSink(output.size(), SAMPLE))
        builder.Connect(output, logs[key].get_input_port())
    simulator = Simulator(builder.Build())
    set_grasp_start(
        station, plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), jitter
    )
    simulator.Initialize()
    return HoldSetup(station, simulator, tactile, stabilizer, logs, controller.config)


def _motion_end(motion: str, settle: float) -> float:
    length = HANDOVER_DURATION if motion == "handover" else SHAKE_CYCLES / SHAKE_FREQUENCY
    return settle + length + REST


def run_trial(
    setup: HoldSetup, end: float, settle: float
) -> tuple[list[float], list[RigidTransform], str | None]:
    """Advance to `end`; the support lets go SUPPORT_HOLD after the approach by itself.

    Returns the times from `settle` on (every 50 ms), the object's poses in the hand at them,
    and the first line of a contact-solver error (None if the simulation ran through).
    """
    times, X_HOs, error = [], [], None
    try:
        t = setup.simulator.get_context().get_time()
        while t < end - 1e-9:
            t = min(end, t + (0.05 if t >= settle else SAMPLE))
            setup.simulator.AdvanceTo(t)
            if t >= settle - 1e-9:
                times.append(t)
                X_HOs.append(setup.X_HO())
    except RuntimeError as exception:
        error = str(exception).splitlines()[0]
    return times, X_HOs, error


def hold_object(
    scenario: Scenario,
    motion: str = "handover",
    gmm: GraspGMM | None = None,
    settle: float = 1.0,
    plot: Path | None = None,
    jitter: float = 0.0,
) -> HoldResult:
    """Grasp, settle, move through `motion`; report the object's motion in the hand.

    A contact-solver failure (SAP "failed to converge" on a marginal grasp) ends
    the trial with status "failed"; it is never reported as a hold.
    """
    if motion not in MOTIONS:
        raise ValueError(f"motion must be one of {MOTIONS}, got {motion!r}")
    setup = build_hold(scenario, motion, gmm, settle, jitter)
    start = time.perf_counter()
    times, X_HOs, error = run_trial(setup, _motion_end(motion, settle), settle)
    wall = time.perf_counter() - start
    return _result(setup, motion, times, X_HOs, error, wall, plot)


def _result(setup: HoldSetup, motion, times, X_HOs, error, wall, plot) -> HoldResult:
    scenario = setup.station.scenario
    displacement, rotation = [0.0], [0.0]
    if X_HOs:
        X0 = X_HOs[0]
        displacement = [1000 * float(np.linalg.norm(X.translation() - X0.translation()))
                        for X in X_HOs]
        rotation = [math.degrees((X0.inverse() @ X).rotation().ToAngleAxis().angle())
                    for X in X_HOs]
    in_contact = setup.in_contact()
    fell = displacement[-1] > 1000 * FELL_DISTANCE or not np.any(in_contact)
    moving = False
    if len(X_HOs) >= 5:
        a, b, dt = X_HOs[-5], X_HOs[-1], times[-1] - times[-5]
        speed = np.linalg.norm(b.translation() - a.translation()) / dt
        rate = (a.inverse() @ b).rotation().ToAngleAxis().angle() / dt
        moving = speed > STILL_SPEED or rate > STILL_RATE
    if error is not None:
        status = "failed"
    elif fell:
        status = "fell"
    elif moving or not np.all(in_contact) or (
            scenario.stabilization and setup.mode() != GraspMode.STABILIZE):
        status = "unstable"
    else:
        status = "held"
    series = _series(setup)
    series["displacement_t"] = [round(t, 3) for t in times]
    series["displacement_mm"] = displacement
    result = HoldResult(
        object=setup.station.object_model.name,
        first_hand=scenario.first_hand,
        motion=motion,
        stabilization=scenario.stabilization,
        status=status,
        displacement_mm=displacement[-1],
        rotation_deg=rotation[-1],
        fell=fell,
        grip_strength_target=setup.config.object_position.grip_strength,
        final_grip_strength=series["grip_strength"][-1] if series["grip_strength"] else 0.0,
        duration=setup.simulator.get_context().get_time(),
        wall_seconds=wall,
        error=error,
        series=series,
    )
    if plot is not None:
        plot_hold(result, plot)
        result.plot = str(plot)
    return result


def _series(setup: HoldSetup) -> dict[str, list]:
    root = setup.simulator.get_context()
    data = {k: log.FindLog(root) for k, log in setup.logs.items()}
    forces = data["forces"].data()
    return {
        "t": data["forces"].sample_times().round(3).tolist(),
        "grip_strength": [grip_strength(f) for f in forces.T],
        "forces": forces.T.tolist(),
        "force_setpoints": data["force_setpoints"].data().T.tolist(),
        "alpha_o": data["object_position"].data()[0].tolist(),
        "alpha_target": data["object_position"].data()[1].tolist(),
    }


def plot_hold(result: HoldResult, path: Path) -> None:
    """PNG: fingertip forces and set-points, grip strength (Eq. 1), alpha_o (Fig. 3), slip."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result.series
    t = np.asarray(s["t"])
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    forces, setpoints = np.asarray(s["forces"]), np.asarray(s["force_setpoints"])
    for k, finger in enumerate(FINGERS):
        line, = axes[0].plot(t, forces[:, k], label=finger)
        if result.stabilization:
            axes[0].plot(t, setpoints[:, k], "--", color=line.get_color())
    axes[0].plot(t, s["grip_strength"], "k", label="grip strength g (Eq. 1)")
    axes[0].axhline(result.grip_strength_target, color="k", ls=":", lw=0.8)
    axes[0].set_ylabel("force [N]")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[1].plot(t, np.degrees(s["alpha_o"]), label="alpha_o")
    axes[1].plot(t, np.degrees(s["alpha_target"]), "--", label="target")
    axes[1].set_ylabel("alpha_o [deg]")
    axes[1].legend(loc="upper right", fontsize=8)
    axes[2].plot(s["displacement_t"], s["displacement_mm"])
    axes[2].set_ylabel("displacement in hand [mm]")
    axes[2].set_xlabel("t [s]")
    state = "on" if result.stabilization else "off"
    fig.suptitle(f"{result.object}, {result.motion}, stabilization {state}: {result.status}, "
                 f"{result.displacement_mm:.1f} mm / {result.rotation_deg:.1f} deg")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
