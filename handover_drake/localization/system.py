"""`InHandLocalizer`: the MUPF as a Drake LeafSystem (paper Sec. 3.3, design "3.3 localization").

Input ports:
  "cloud"     AbstractValue of an (N, 3) numpy array: the filtered cloud in the first hand's
              frame H1 (the perception stage's xyz output; colours are not used). Unconnected
              or empty: no acquisition yet.
  "contacts"  AbstractValue of a (K, 3) numpy array of fingertip contacts in H1; optional,
              leave it unconnected for vision only (:class:`TouchedPoints` makes it of a
              TactileSensor's outputs).
  "viewpoint" BasicVector(3): the camera's origin in the cloud's frame (m), where the rays
              that measured the cloud start; optional, it turns on the filter's
              line-of-sight term (localization.mupf, SeenDepth). Unconnected: no such term.
Output ports:
  "X_H1O"     AbstractValue of a RigidTransform: the object O in H1 (identity while not ok).
  "likelihood" BasicVector(1): the log proximity likelihood of the measurements (Eqs. 6-7),
              NaN while not ok.
  "estimate"  AbstractValue of a :class:`LocalizationEstimate` (pose, likelihood, ok, reason).

Given `free_space`, the space in H1 that the held object cannot take (the pipeline gives
station.hands.behind_palm; constant, the palm is welded to H1), the filter's refinement keeps
the object out of it (localization.mupf, the free space).

The estimate is a deterministic function of the input contents (the filter's generator is
re-seeded from `seed` for every acquisition), so it is computed once per distinct cloud and
contacts and reused, however often the outputs are evaluated. Bad clouds (fewer than
MIN_POINTS finite points) give ok=False with the reason, not an exception.
"""

import dataclasses
import hashlib
import math

import numpy as np
import trimesh
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from handover_drake.localization.model import MeshDistanceModel
from handover_drake.localization.mupf import (
    MIN_POINTS,
    MemoryUnscentedParticleFilter,
    MupfConfig,
    split_finite,
)
from handover_drake.station.hand_shapes import HandShapes


@dataclasses.dataclass
class LocalizationEstimate:
    """One localization of the object in the first hand."""

    X_H1O: RigidTransform = dataclasses.field(default_factory=RigidTransform)
    log_likelihood: float = math.nan
    mean_distance: float = math.nan
    ok: bool = False
    reason: str = "no cloud yet"
    dropped_points: int = 0
    """Non-finite cloud points dropped before the filter."""
    num_measurements: int = 0
    """Down-sampled cloud points plus contacts that the filter used."""


def touched_points(contact_points: np.ndarray, in_contact: np.ndarray) -> np.ndarray:
    """The (K, 3) contact points of the fingertips that touch: rows of the TactileSensor's
    `contact_points` (9, finger order) whose `in_contact` flag (3) is set."""
    points = np.asarray(contact_points, dtype=float).reshape(3, 3)
    return points[np.asarray(in_contact) > 0.5]


class TouchedPoints(LeafSystem):
    """The first hand's fingertip contacts as the localizer's "contacts" (the paper's future
    work: tactile points fused into the localization).

    Inputs "contact_points" (9) and "in_contact" (3), a TactileSensor's outputs in the hand
    frame H1; output "points", AbstractValue of the (K, 3) array of :func:`touched_points`.
    """

    def __init__(self):
        super().__init__()
        self._points = self.DeclareVectorInputPort("contact_points", 9)
        self._in_contact = self.DeclareVectorInputPort("in_contact", 3)
        self.DeclareAbstractOutputPort(
            "points", lambda: AbstractValue.Make(np.zeros((0, 3))), self._calc
        )

    def _calc(self, context: Context, output: AbstractValue) -> None:
        output.set_value(touched_points(self._points.Eval(context),
                                        self._in_contact.Eval(context)))


class InHandLocalizer(LeafSystem):
    """Estimates X_H1O from the filtered cloud (and contacts) once per acquisition."""

    def __init__(
        self,
        mesh: trimesh.Trimesh,
        config: MupfConfig | None = None,
        seed: int = 0,
        free_space: HandShapes | None = None,
    ):
        super().__init__()
        self._mupf = MemoryUnscentedParticleFilter(MeshDistanceModel(mesh), config)
        self._seed = seed
        self._free_space = free_space
        self._last: tuple[bytes, LocalizationEstimate] | None = None
        self.num_localizations = 0
        """How many times the filter has run (for tests and logs)."""
        empty = AbstractValue.Make(np.zeros((0, 3)))
        self._cloud = self.DeclareAbstractInputPort("cloud", empty)
        self._contacts = self.DeclareAbstractInputPort("contacts", empty)
        self._viewpoint = self.DeclareVectorInputPort("viewpoint", 3)
        self.DeclareAbstractOutputPort(
            "X_H1O", lambda: AbstractValue.Make(RigidTransform()), self._calc_pose
        )
        self.DeclareVectorOutputPort("likelihood", 1, self._calc_likelihood)
        self.DeclareAbstractOutputPort(
            "estimate", lambda: AbstractValue.Make(LocalizationEstimate()), self._calc_estimate
        )

    @property
    def free_space(self) -> HandShapes | None:
        """The space in H1 that the estimate keeps the object out of; None: vision alone."""
        return self._free_space

    @staticmethod
    def _points(port, context: Context) -> np.ndarray:
        """The (K, 3) value of a points port; empty when the port is unconnected."""
        if not port.HasValue(context):
            return np.zeros((0, 3))
        return np.asarray(port.Eval(context), dtype=np.float64).reshape(-1, 3)

    def estimate(self, context: Context) -> LocalizationEstimate:
        """The estimate for the current inputs, computed only when their contents change."""
        cloud = self._points(self._cloud, context)
        contacts = self._points(self._contacts, context)
        viewpoint = (np.asarray(self._viewpoint.Eval(context), dtype=np.float64)
                     if self._viewpoint.HasValue(context) else None)
        shapes = f"{cloud.shape}{contacts.shape}{viewpoint is None}".encode()
        seen = b"" if viewpoint is None else viewpoint.tobytes()
        key = hashlib.sha256(shapes + cloud.tobytes() + contacts.tobytes() + seen).digest()
        if self._last is None or self._last[0] != key:
            self._last = (key, self._localize(cloud, contacts if len(contacts) else None,
                                              viewpoint))
        return self._last[1]

    def _localize(
        self, cloud: np.ndarray, contacts: np.ndarray | None, viewpoint: np.ndarray | None
    ) -> LocalizationEstimate:
        points, dropped = split_finite(cloud)
        if len(points) < MIN_POINTS:
            return LocalizationEstimate(
                ok=False,
                reason=f"{len(points)} finite cloud points, need at least {MIN_POINTS}",
                dropped_points=dropped,
            )
        if contacts is not None:
            contacts, _ = split_finite(contacts)
        self.num_localizations += 1
        found = self._mupf.localize(
            points, np.random.default_rng(self._seed), contacts, self._free_space, viewpoint
        )
        X_H1O = RigidTransform(RotationMatrix(found.X_CO[:3, :3]), found.X_CO[:3, 3])
        return LocalizationEstimate(
            X_H1O=X_H1O,
            log_likelihood=found.log_likelihood,
            mean_distance=found.mean_distance,
            ok=True,
            reason="",
            dropped_points=dropped,
            num_measurements=found.num_measurements,
        )

    def _calc_pose(self, context: Context, output: AbstractValue) -> None:
        output.set_value(self.estimate(context).X_H1O)

    def _calc_likelihood(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, self.estimate(context).log_likelihood)

    def _calc_estimate(self, context: Context, output: AbstractValue) -> None:
        output.set_value(self.estimate(context))
