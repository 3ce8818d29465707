"""LeafSystems of the grasp stage (paper Sec. 3.1, Fig. 2): TactileSensor and GraspStabilizer.

Both wrap the pure cores of this package; the stabilizer keeps its whole
state (mode and controllers) as one immutable value in abstract state, so
contexts stay independent.
"""

from collections.abc import Sequence

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.multibody.tree import Body, BodyIndex
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from handover_drake.grasp.gmm import GraspGMM
from handover_drake.grasp.stabilizer import GraspStabilizerConfig, GraspStateMachine
from handover_drake.grasp.tactile import TactileConfig, TactileReading, sense
from handover_drake.station.contacts import ContactPairs


def _body(plant: MultibodyPlant, body: BodyIndex | str) -> Body:
    return plant.get_body(body) if isinstance(body, BodyIndex) else plant.GetBodyByName(body)


class TactileSensor(LeafSystem):
    """The three fingertip sensors of one hand, from the plant's contact results.

    Input "contact_results" (AbstractValue ContactResults); input
    "body_poses" (the plant's body poses output) only in "taxels" mode or
    with a `reference_body`. Outputs, rows in finger order (thumb, index,
    middle), in the frame of `reference_body` (world if None): "forces" (9,
    the force of the object on each fingertip [N]), "force_magnitudes" (3),
    "contact_points" (9, [m]; zeros when not in contact), "in_contact" (3, 1 or 0).

    The sensor is sampled when a consumer evaluates an output (the stabilizer and
    supervisor, on their periodic events): one cached reading serves every output at that
    time, and no work happens on steps where nothing reads it. Point and hydroelastic
    contact forces are both read in place (station.contacts.ContactPairs.on_bodies). Noise
    and dropout draws are seeded by (config.seed, sample index), so readings are reproducible.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        fingertips: Sequence[BodyIndex | str],
        config: TactileConfig | None = None,
        reference_body: BodyIndex | str | None = None,
    ):
        super().__init__()
        if len(fingertips) != 3:
            raise ValueError(f"fingertips: need 3 bodies (thumb, index, middle); got {fingertips}")
        self._config = config or TactileConfig()
        self._tips = [_body(plant, b).index() for b in fingertips]
        self._contacts = ContactPairs(plant)
        self._reference = None if reference_body is None else _body(plant, reference_body).index()
        self._results = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults()))
        self._poses = None
        tickets = {self._results.ticket(), self.time_ticket()}
        if self._config.mode == "taxels" or self._reference is not None:
            self._poses = self.DeclareAbstractInputPort(
                "body_poses", plant.get_body_poses_output_port().Allocate())
            tickets.add(self._poses.ticket())
        empty = np.zeros((3, 3))
        self._reading = self.DeclareCacheEntry(
            "reading",
            ValueProducer(
                allocate=AbstractValue.Make(
                    TactileReading(empty, np.zeros(3), empty, np.zeros(3, dtype=bool))).Clone,
                calc=lambda context, value: value.set_value(self._read(context))),
            tickets)
        for name, field in (("forces", "forces"), ("force_magnitudes", "magnitudes"),
                            ("contact_points", "points"), ("in_contact", "in_contact")):
            size = 9 if name in ("forces", "contact_points") else 3
            self.DeclareVectorOutputPort(name, size, self._output(field),
                                         prerequisites_of_calc={self._reading.ticket()})

    def _output(self, field: str):
        def calc(context, output: BasicVector):
            value = getattr(self.reading(context), field)
            output.SetFromVector(np.asarray(value, dtype=float).reshape(-1))
        return calc

    def reading(self, context) -> TactileReading:
        """The sensor reading in the output frame (cached until the contacts or time change)."""
        return self._reading.Eval(context)

    def _read(self, context) -> TactileReading:
        forces, points = self._contacts.on_bodies(self._results.Eval(context), self._tips)
        poses = None if self._poses is None else self._poses.Eval(context)
        X_WF = None
        if poses is not None:
            X_WF = [(poses[b].rotation().matrix(), poses[b].translation()) for b in self._tips]
        rng = None
        if self._config.noisy:
            sample = int(round(context.get_time() / self._config.sample_period))
            rng = np.random.default_rng([self._config.seed, sample])
        r = sense(forces, points, self._config, rng, X_WF)
        if self._reference is None:
            return r
        X_WR = poses[self._reference]
        R_RW = X_WR.rotation().matrix().T
        points_R = (r.points - X_WR.translation()) @ R_RW.T
        points_R[~r.in_contact] = 0.0
        return TactileReading(r.forces @ R_RW.T, r.magnitudes, points_R, r.in_contact)


class GraspStabilizer(LeafSystem):
    """The grasp stabilizer of one hand (Fig. 2), stepped every config.period.

    Inputs: "command" (1: GraspCommand, >= 0.5 grasp), "force_magnitudes" (3)
    [N], "contact_points" (9) [m] and "in_contact" (3) from the
    TactileSensor, "proximal_positions" (3) [rad]; optional "grip_strength" (1) [N]:
    when connected and positive, it replaces config.object_position.grip_strength (the
    handover supervisor sets the second hand's from the selected candidate); optional
    "hold_alpha" (1): when connected and >= 0.5, alpha_o's target stays at its first value
    instead of the GMM's (the supervisor's, for the second hand's fingertip pinches).
    Outputs: "finger_effort" (3) proximal efforts [N m]: the last update's, with the spring
    of its position loop or centring evaluated at the current proximal angles (the joint
    servo, at the plant's step; StabilizerState.effort_at); "distal_targets"
    (len(config.open_non_proximal)) non-proximal joint targets [rad] for a
    position controller; "mode" (1, GraspMode); "force_setpoints" (3) [N];
    "object_position" (2: alpha_o and its target [rad], nan before stabilization).
    The other outputs are the last update's values (zero-order hold).
    """

    def __init__(self, config: GraspStabilizerConfig | None = None, gmm: GraspGMM | None = None):
        super().__init__()
        self._machine = GraspStateMachine(config or GraspStabilizerConfig(), gmm)
        c = self._machine.config
        self._state = self.DeclareAbstractState(
            AbstractValue.Make(self._machine.initial_state()))
        self._command = self.DeclareVectorInputPort("command", 1)
        self._forces = self.DeclareVectorInputPort("force_magnitudes", 3)
        self._points = self.DeclareVectorInputPort("contact_points", 9)
        self._contact = self.DeclareVectorInputPort("in_contact", 3)
        self._q = self.DeclareVectorInputPort("proximal_positions", 3)
        self._grip = self.DeclareVectorInputPort("grip_strength", 1)
        self._hold_alpha = self.DeclareVectorInputPort("hold_alpha", 1)
        self.DeclareVectorOutputPort(
            "finger_effort", 3, self._calc_effort,
            prerequisites_of_calc={self.all_state_ticket(), self._q.ticket()})
        outputs = {
            "distal_targets": (len(c.open_non_proximal), lambda s: s.non_proximal),
            "mode": (1, lambda s: [float(s.mode)]),
            "force_setpoints": (3, lambda s: s.f_ref),
            "object_position": (2, lambda s: [s.alpha, s.alpha_target]),
        }
        for name, (size, read) in outputs.items():
            self.DeclareVectorOutputPort(name, size, self._output(read),
                                         prerequisites_of_calc={self.all_state_ticket()})
        self.DeclarePeriodicUnrestrictedUpdateEvent(c.period, 0.0, self._update)

    def _output(self, read):
        def calc(context, output: BasicVector):
            s = context.get_abstract_state(self._state).get_value()
            output.SetFromVector(np.asarray(read(s), dtype=float))
        return calc

    def _calc_effort(self, context, output: BasicVector) -> None:
        s = context.get_abstract_state(self._state).get_value()
        output.SetFromVector(s.effort_at(self._q.Eval(context), self._machine.config.effort_limit))

    def _grip_strength(self, context) -> float | None:
        if not self._grip.HasValue(context):
            return None
        g = float(self._grip.Eval(context)[0])
        return g if g > 0.0 else None

    def _update(self, context, state) -> None:
        s = context.get_abstract_state(self._state).get_value()
        new = self._machine.step(
            s,
            grasp=bool(self._command.Eval(context)[0] >= 0.5),
            q=self._q.Eval(context),
            forces=self._forces.Eval(context),
            points=self._points.Eval(context),
            in_contact=self._contact.Eval(context) > 0.5,
            grip_strength=self._grip_strength(context),
            hold_alpha=bool(self._hold_alpha.HasValue(context)
                            and self._hold_alpha.Eval(context)[0] >= 0.5),
        )
        state.get_mutable_abstract_state(self._state).set_value(new)
