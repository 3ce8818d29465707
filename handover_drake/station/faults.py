"""Fault injection (issue 23): systems that corrupt a signal while a scenario's fault is active.

Each FaultConfig (station.config) acts on simulated time, on inputs evaluated in [time, time +
duration). The station wires its own (build_station): the camera's frames (camera_empty,
camera_black), the encoders' reading (encoder_glitch) and a push on the object (push). The
handover pipeline wires the fingertip sensors' (tactile_*) with :class:`SignalFault`, and the
localization's and pose selection's in handover.faults. Nothing here decides anything: the
supervisor has to notice each fault from what it reads.
"""

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue, Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from handover_drake.errors import UserInputError
from handover_drake.station.config import FaultConfig, HeadCameraConfig

CAMERA_FAULTS = ("camera_empty", "camera_black")
TACTILE_FAULTS = ("tactile_dropout", "tactile_freeze")
ONCE = 1.0e9
"""The period of an event meant to fire once, at its offset (s)."""


def of_kind(faults: list[FaultConfig], *kinds: str) -> list[FaultConfig]:
    """The faults of the given kinds, in order."""
    return [fault for fault in faults if fault.kind in kinds]


@dataclasses.dataclass(frozen=True)
class Corruption:
    """What one fault does to some entries of a vector signal while it is active: "drop"
    sets them to `value`, "add" adds `value`, "freeze" holds them at what they read when the
    fault started."""

    fault: FaultConfig
    indices: tuple[int, ...]
    mode: str
    value: float = 0.0


def corrupt(signal: np.ndarray, t: float, corruptions: list[Corruption],
            held: list[np.ndarray]) -> np.ndarray:
    """The signal at time t (s) under the active corruptions; held[k] is the signal sampled at
    corruption k's start (NaN until sampled: the live value is passed on)."""
    out = np.array(signal, dtype=float)
    for corruption, sample in zip(corruptions, held, strict=True):
        if not corruption.fault.active(t):
            continue
        index = list(corruption.indices)
        if corruption.mode == "drop":
            out[index] = corruption.value
        elif corruption.mode == "add":
            out[index] += corruption.value
        elif np.all(np.isfinite(sample[index])):
            out[index] = sample[index]
    return out


class SignalFault(LeafSystem):
    """A vector signal ("signal" in, "signal" out, `size` values) passed through its
    corruptions; each "freeze" samples the input once, at its fault's start."""

    def __init__(self, size: int, corruptions: list[Corruption]):
        super().__init__()
        self._corruptions = corruptions
        self.DeclareVectorInputPort("signal", size)
        self._held = []
        for corruption in corruptions:
            group = self.DeclareDiscreteState(np.full(size, np.nan))
            self._held.append(group)
            if corruption.mode == "freeze":
                self.DeclarePeriodicDiscreteUpdateEvent(
                    ONCE, corruption.fault.time, self._sampler(group))
        self.DeclareVectorOutputPort("signal", size, self._calc)

    def _sampler(self, group: int):
        def sample(context: Context, values: DiscreteValues) -> None:
            values.set_value(group, self.get_input_port().Eval(context))
        return sample

    def _calc(self, context: Context, output: BasicVector) -> None:
        held = [context.get_discrete_state(group).get_value() for group in self._held]
        output.SetFromVector(corrupt(self.get_input_port().Eval(context), context.get_time(),
                                     self._corruptions, held))


def encoder_corruptions(faults: list[FaultConfig], plant: MultibodyPlant, instance,
                        default_joint: str) -> list[Corruption]:
    """The encoder_glitch faults as "add" corruptions of `instance`'s state [q; v]: the named
    joint's angle reads `size` rad more ("" names `default_joint`)."""
    order = plant.GetPositionsFromArray(instance, np.arange(plant.num_positions(), dtype=float))
    corruptions = []
    for fault in of_kind(faults, "encoder_glitch"):
        name = fault.joint or default_joint
        if not plant.HasJointNamed(name, instance):
            raise UserInputError(f"faults: encoder_glitch joint '{name}' is not a joint of the "
                                 "iCub; name a controlled joint such as l_elbow")
        start = plant.GetJointByName(name, instance).position_start()
        index = int(np.flatnonzero(order == start)[0])
        corruptions.append(Corruption(fault, (index,), "add", fault.size))
    return corruptions


def faulted_frame(depth: np.ndarray, rgba: np.ndarray, t: float,
                  faults: list[FaultConfig]) -> tuple[np.ndarray, np.ndarray]:
    """A depth image (m) and an RGBA image at time t under the active camera faults: an empty
    frame has no depth (+inf, as out of range), a black one has every colour 0."""
    depth, rgba = depth.copy(), rgba.copy()
    for fault in faults:
        if fault.active(t) and fault.kind == "camera_empty":
            depth[:] = np.inf
        elif fault.active(t) and fault.kind == "camera_black":
            rgba[..., :3] = 0
    return depth, rgba


class CameraFault(LeafSystem):
    """The camera's "depth_image" (32F) and "color_image" (RGBA) passed through the
    camera_empty and camera_black faults (:func:`faulted_frame`); ports of the same names."""

    def __init__(self, camera: HeadCameraConfig, faults: list[FaultConfig]):
        super().__init__()
        self._faults = faults
        depth = Value(ImageDepth32F(camera.width, camera.height))
        color = Value(ImageRgba8U(camera.width, camera.height))
        self._depth = self.DeclareAbstractInputPort("depth_image", depth)
        self._color = self.DeclareAbstractInputPort("color_image", color)
        self.DeclareAbstractOutputPort("depth_image", depth.Clone,
                                       lambda c, o: self._calc(c, o, 0))
        self.DeclareAbstractOutputPort("color_image", color.Clone,
                                       lambda c, o: self._calc(c, o, 1))

    def _calc(self, context: Context, output: AbstractValue, which: int) -> None:
        depth, color = self._depth.Eval(context), self._color.Eval(context)
        images = faulted_frame(depth.data, color.data, context.get_time(), self._faults)
        image = (ImageDepth32F if which == 0 else ImageRgba8U)(depth.width(), depth.height())
        image.mutable_data[:] = images[which]
        output.set_value(image)


def push_forces(faults: list[FaultConfig], t: float) -> np.ndarray:
    """The total force (N, world) of the push faults active at time t."""
    return sum((fault.size * np.array(fault.unit_direction())
                for fault in of_kind(faults, "push") if fault.active(t)), np.zeros(3))


class ObjectPush(LeafSystem):
    """The external forces of "spatial_forces" in (a list for the plant's applied spatial force
    input; unconnected: none) and, while a push fault is active, its force at the object's
    centre of mass, out as "spatial_forces"."""

    def __init__(self, plant: MultibodyPlant, body_index: int, p_BoBcm_B: np.ndarray,
                 faults: list[FaultConfig]):
        super().__init__()
        self._faults = of_kind(faults, "push")
        self._body = plant.get_body(BodyIndex(body_index)).index()
        self._p_BoBcm_B = np.asarray(p_BoBcm_B, dtype=float)
        forces = AbstractValue.Make([ExternallyAppliedSpatialForce()])
        self._input = self.DeclareAbstractInputPort("spatial_forces", forces)
        self.DeclareAbstractOutputPort("spatial_forces", forces.Clone, self._calc)

    def _calc(self, context: Context, output: AbstractValue) -> None:
        forces = list(self._input.Eval(context)) if self._input.HasValue(context) else []
        f_W = push_forces(self._faults, context.get_time())
        if np.any(f_W):
            push = ExternallyAppliedSpatialForce()
            push.body_index = self._body
            push.p_BoBq_B = self._p_BoBcm_B
            push.F_Bq_W = SpatialForce(np.zeros(3), f_W)
            forces.append(push)
        output.set_value(forces)
