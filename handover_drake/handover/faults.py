"""Fault injection above the station (issue 23): the fingertip sensors the supervisor reads, the
localization's estimate and the pose selection's solve, each while a scenario's fault is
active (station.config.FaultConfig; the station's own faults are station.faults').

:func:`add_faults` puts the systems between the producers and their consumers in a builder
and returns the ports the consumers should read instead.
"""

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem, OutputPort

from handover_drake.localization.system import LocalizationEstimate
from handover_drake.pose_selection.results import PoseSelection
from handover_drake.station.config import FaultConfig
from handover_drake.station.faults import TACTILE_FAULTS, Corruption, SignalFault, of_kind

SOLVE_FAILURE = "pose selection solve failed (injected fault)"


def offset_estimate(estimate: LocalizationEstimate, t: float,
                    faults: list[FaultConfig]) -> LocalizationEstimate:
    """The estimate with the active localization_offset faults added to its translation
    (`size` m along `direction` in H1); the rest of the estimate as reported."""
    p = np.array(estimate.X_H1O.translation())
    for fault in of_kind(faults, "localization_offset"):
        if fault.active(t):
            p = p + fault.size * np.array(fault.unit_direction())
    return dataclasses.replace(estimate, X_H1O=RigidTransform(estimate.X_H1O.rotation(), p))


class EstimateFault(LeafSystem):
    """The localizer's "estimate" in, that estimate offset by the active faults out as
    "estimate" and its pose as "X_H1O"."""

    def __init__(self, faults: list[FaultConfig]):
        super().__init__()
        self._faults = faults
        self.DeclareAbstractInputPort("estimate", AbstractValue.Make(LocalizationEstimate()))
        self.DeclareAbstractOutputPort(
            "estimate", lambda: AbstractValue.Make(LocalizationEstimate()),
            lambda c, o: o.set_value(self._offset(c)))
        self.DeclareAbstractOutputPort(
            "X_H1O", lambda: AbstractValue.Make(RigidTransform()),
            lambda c, o: o.set_value(self._offset(c).X_H1O))

    def _offset(self, context: Context) -> LocalizationEstimate:
        return offset_estimate(self.get_input_port().Eval(context), context.get_time(),
                               self._faults)


class SelectionFault(LeafSystem):
    """The pose selector's "selection" passed through; while a solve_failure fault is active,
    evaluating it raises RuntimeError, as a solver that fails does."""

    def __init__(self, faults: list[FaultConfig]):
        super().__init__()
        self._faults = of_kind(faults, "solve_failure")
        blank = AbstractValue.Make(PoseSelection(-1, [], 0.0, [], np.zeros(7), np.zeros(7)))
        self.DeclareAbstractInputPort("selection", blank)
        self.DeclareAbstractOutputPort("selection", blank.Clone, self._calc)

    def _calc(self, context: Context, output: AbstractValue) -> None:
        if any(fault.active(context.get_time()) for fault in self._faults):
            raise RuntimeError(SOLVE_FAILURE)
        output.set_value(self.get_input_port().Eval(context))


@dataclasses.dataclass(frozen=True)
class FaultedPorts:
    """Where the supervisor reads each faulted signal; None: the producer's own port."""

    touch: dict[tuple[str, str], OutputPort]
    """(role, "forces" or "in_contact") -> the faulted port of that hand's sensor."""
    estimate: OutputPort | None = None
    X_H1O: OutputPort | None = None
    selection: OutputPort | None = None


def tactile_corruptions(faults: list[FaultConfig], role: str) -> dict[str, list[Corruption]]:
    """A hand's tactile faults as corruptions of its "forces" (NaN when dropped out) and
    "in_contact" (0 when dropped out) readings; a frozen sensor holds both."""
    corruptions = {"forces": [], "in_contact": []}
    for fault in of_kind(faults, *TACTILE_FAULTS):
        if fault.hand != role:
            continue
        mode = "drop" if fault.kind == "tactile_dropout" else "freeze"
        corruptions["forces"].append(Corruption(fault, (fault.finger,), mode, np.nan))
        corruptions["in_contact"].append(Corruption(fault, (fault.finger,), mode, 0.0))
    return corruptions


def add_faults(builder: DiagramBuilder, faults: list[FaultConfig],
               tactile: dict[str, dict[str, OutputPort]], estimate: OutputPort,
               selection: OutputPort) -> FaultedPorts:
    """Add the fault systems of `faults` fed by the producers' ports: `tactile[role][name]`
    ("forces", "in_contact") of each hand's sensor, the localizer's estimate and the pose
    selector's selection."""
    touch = {}
    for role, ports in tactile.items():
        for name, corruptions in tactile_corruptions(faults, role).items():
            if corruptions:
                system = builder.AddSystem(SignalFault(3, corruptions))
                system.set_name(f"{role}_hand.{name}.faults")
                builder.Connect(ports[name], system.get_input_port())
                touch[(role, name)] = system.get_output_port()
    result = FaultedPorts(touch)
    if of_kind(faults, "localization_offset"):
        system = builder.AddSystem(EstimateFault(faults))
        system.set_name("estimate.faults")
        builder.Connect(estimate, system.get_input_port())
        result = dataclasses.replace(result, estimate=system.GetOutputPort("estimate"),
                                     X_H1O=system.GetOutputPort("X_H1O"))
    if of_kind(faults, "solve_failure"):
        system = builder.AddSystem(SelectionFault(faults))
        system.set_name("selection.faults")
        builder.Connect(selection, system.get_input_port())
        result = dataclasses.replace(result, selection=system.get_output_port())
    return result
