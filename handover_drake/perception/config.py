"""Knobs of point cloud acquisition and filtering (paper Sec. 3.2).

Plain dataclasses with defaults, loadable with
``pydrake.common.yaml.yaml_load_typed``. Lengths in metres, colours on the
0-255 RGB scale. Each ``validate()`` raises :class:`UserInputError` naming the
bad field and the fix.
"""

import dataclasses

from handover_drake.errors import UserInputError

HANDS = ("left", "right")
METHODS = ("color", "kinematic")


def _positive(name: str, value: float) -> None:
    if not value > 0:
        raise UserInputError(f"{name} = {value}: must be > 0; give a positive number")


def _non_negative(name: str, value: float) -> None:
    if not value >= 0:
        raise UserInputError(f"{name} = {value}: must be >= 0; give zero or a positive number")


@dataclasses.dataclass
class CoarseBox:
    """An axis-aligned box [lower, upper] (bounds included) in the first hand's frame H1."""

    lower: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    upper: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])

    def validate(self, name: str) -> None:
        if len(self.lower) != 3 or len(self.upper) != 3:
            raise UserInputError(f"{name}: lower and upper need 3 values each (x, y, z)")
        if any(lo > up for lo, up in zip(self.lower, self.upper, strict=True)):
            raise UserInputError(f"{name}: lower {self.lower} exceeds upper {self.upper}; swap")


@dataclasses.dataclass
class CoarseFilterConfig:
    """The coarse filter's box per hand; defaults from the original implementation."""

    right: CoarseBox = dataclasses.field(
        default_factory=lambda: CoarseBox(lower=[-0.03, -0.28, 0.0], upper=[0.15, 0.08, 0.25])
    )
    left: CoarseBox = dataclasses.field(
        default_factory=lambda: CoarseBox(lower=[-0.10, -0.25, -0.25], upper=[0.15, 0.15, 0.02])
    )

    def box(self, hand: str) -> CoarseBox:
        """The box around `hand` ("left" or "right")."""
        if hand not in HANDS:
            raise UserInputError(f"first hand {hand!r}: unknown; use one of {HANDS}")
        return getattr(self, hand)

    def validate(self) -> None:
        for hand in HANDS:
            getattr(self, hand).validate(f"coarse.{hand}")


@dataclasses.dataclass
class SaturationFilterConfig:
    """Eq. 2: keep a point when the mean saturation S over its L neighbours exceeds mu.

    The neighbours of a point are the points at distance <= r, the point itself
    included; a point with L < min_neighbours is rejected. r = 3.2 cm is the
    radius the original really used (its r = 0.001 went to a search on squared
    distances). With voxel_size > 0 the neighbourhoods are searched on a voxel
    grid of that edge (every point of a voxel at its centroid, see
    filters.voxel_neighbourhood_mean): on a 20,000-point camera blob the exact
    search visits ~3000 neighbours per point. voxel_size = 0 is the exact search.
    """

    r: float = 0.032
    min_neighbours: int = 20
    mu: float = 25.0
    voxel_size: float = 0.004

    def validate(self) -> None:
        _positive("saturation.r", self.r)
        _positive("saturation.min_neighbours", self.min_neighbours)
        _non_negative("saturation.mu", self.mu)
        _non_negative("saturation.voxel_size", self.voxel_size)


@dataclasses.dataclass
class KinematicFilterConfig:
    """The kinematic hand filter (the paper's future work, Sec. 5).

    A point is removed when its signed distance to the hand's geometry is <=
    margin. The injected kinematic error is a rigid error on the hand pose of
    exactly `error_translation` metres and `error_rotation` radians (about the
    origin of H1) in directions drawn once from `error_seed`; zero disables it.
    """

    margin: float = 0.005
    error_translation: float = 0.0
    error_rotation: float = 0.0
    error_seed: int = 0

    def validate(self) -> None:
        _non_negative("kinematic.margin", self.margin)
        _non_negative("kinematic.error_translation", self.error_translation)
        _non_negative("kinematic.error_rotation", self.error_rotation)


@dataclasses.dataclass
class CloudFilterConfig:
    """Coarse filter, then the hand filter chosen by `method` ("color" or "kinematic").

    A filtered cloud with fewer than `min_points` points is a failure: the
    localizer subsamples L = 100 measurements from it (the original looped
    forever with fewer).
    """

    method: str = "color"
    min_points: int = 100
    coarse: CoarseFilterConfig = dataclasses.field(default_factory=CoarseFilterConfig)
    saturation: SaturationFilterConfig = dataclasses.field(default_factory=SaturationFilterConfig)
    kinematic: KinematicFilterConfig = dataclasses.field(default_factory=KinematicFilterConfig)

    def validate(self) -> None:
        if self.method not in METHODS:
            raise UserInputError(f"cloud_filter.method {self.method!r}: unknown; use {METHODS}")
        _positive("cloud_filter.min_points", self.min_points)
        self.coarse.validate()
        self.saturation.validate()
        self.kinematic.validate()


@dataclasses.dataclass
class AcquisitionConfig:
    """Nearest-blob extraction from the head camera's cloud.

    Points outside [min_range, max_range] from the camera are dropped. Blobs are
    the connected components of the graph linking voxel centroids (voxel edge
    `voxel_size`) closer than `cluster_radius`; components with fewer than
    `min_cluster_points` points are noise. The blob holding the valid point
    nearest to the camera is the acquisition, refused below `min_blob_points`:
    the original asked for 7000 px, which we scale by a quarter, assuming its
    640x480 images against our 320x240 camera (tune once the station runs).
    """

    min_range: float = 0.05
    max_range: float = 1.5
    voxel_size: float = 0.004
    cluster_radius: float = 0.01
    min_cluster_points: int = 20
    min_blob_points: int = 1750

    def validate(self) -> None:
        _non_negative("acquisition.min_range", self.min_range)
        if not self.max_range > self.min_range:
            raise UserInputError(
                f"acquisition.max_range = {self.max_range}: must exceed min_range "
                f"= {self.min_range}; raise it"
            )
        _positive("acquisition.voxel_size", self.voxel_size)
        _positive("acquisition.cluster_radius", self.cluster_radius)
        _positive("acquisition.min_cluster_points", self.min_cluster_points)
        _positive("acquisition.min_blob_points", self.min_blob_points)




@dataclasses.dataclass
class HandRegistrationConfig:
    """Knobs of the hand registration (m).

    bands: successive half-widths of the band of points about the hand's surfaces that the
    fit uses; the last (2 mm) keeps out the held object's points a few mm off the palm and
    the forearm's beside the wrist, which would bias the shift. iterations: Gauss-Newton steps
    per band. huber: the loss is quadratic within this distance, linear beyond. damping:
    Levenberg damping in units of the normal matrix's largest eigenvalue.
    start_reach: the fit starts from every shift of a grid of step bands[0] within this many
    steps of 0 along each axis, (2 start_reach + 1)^3 of them. screen_bands: each start is
    first fitted over this many of the bands, on at most screen_points of the points near
    the hand at the start, drawn from at most screen_sample of them (every k-th); the fits
    are ranked by how many of the screen_sample lie in the last band, the count that tells
    the true shift from an alias a finger's pitch off. refine: this many of the best
    screened shifts, each more than bands[-1] from the others, are fitted again from the
    last screened band to the last band, on max_points (two for margin over the one that
    sufficed on the clouds measured).
    min_points: fewer points in the last band leave the cloud unregistered. max_shift: a
    longer correction is refused as a bad fit (the realistic profile's calibration moves the
    hand about 1 cm; the icub profile's several, and its scenario widens start_reach and
    max_shift). max_points: each fit uses at most this many of the points near the hand, every
    k-th, for speed.
    max_saturation: only the points of at most this saturation (Eq. 2's measure, 0-170) are
    fitted, the hand's grey ones; 25 is the colour filter's mu. 170 fits every point (an
    object as grey as the hand).
    rotation: the translation's fit goes on to a rigid motion (refine_rigid), so that the
    calibration's rotation, which a translation leaves as a lever arm from the hand to the
    object, cancels too.
    """

    enabled: bool = True
    bands: list[float] = dataclasses.field(default_factory=lambda: [0.015, 0.008, 0.004, 0.002])
    iterations: int = 5
    huber: float = 0.002
    damping: float = 1e-3
    min_points: int = 200
    max_shift: float = 0.03
    max_points: int = 500
    max_saturation: float = 25.0
    start_reach: int = 1
    screen_bands: int = 2
    screen_points: int = 100
    screen_sample: int = 1000
    refine: int = 2
    rotation: bool = False

    def validate(self, where: str = "perception.registration") -> None:
        """Raise naming the field under `where`, the block's path in the scenario."""
        checks = {
            "bands": bool(self.bands) and all(b > 0 for b in self.bands),
            "iterations": self.iterations > 0, "huber": self.huber > 0,
            "damping": self.damping >= 0, "min_points": self.min_points > 0,
            "max_shift": self.max_shift > 0, "max_points": self.max_points > 0,
            "max_saturation": self.max_saturation > 0, "start_reach": self.start_reach > 0,
            "screen_bands": 0 < self.screen_bands <= len(self.bands),
            "screen_points": self.screen_points > 0, "screen_sample": self.screen_sample > 0,
            "refine": self.refine > 0,
        }
        for name, good in checks.items():
            if not good:
                raise UserInputError(
                    f"{where}.{name} = {getattr(self, name)}: must be positive "
                    "(damping: >= 0; bands: a non-empty list of positive widths; "
                    "screen_bands: at most len(bands)); fix it")


@dataclasses.dataclass
class PerceptionConfig:
    """The scenario's perception: acquisition of the nearest blob, the hand registration, then
    the cloud filter (its `method` is "the method chosen in the scenario")."""

    acquisition: AcquisitionConfig = dataclasses.field(default_factory=AcquisitionConfig)
    registration: HandRegistrationConfig = dataclasses.field(
        default_factory=HandRegistrationConfig)
    cloud_filter: CloudFilterConfig = dataclasses.field(default_factory=CloudFilterConfig)

    def validate(self) -> None:
        self.acquisition.validate()
        self.registration.validate()
        self.cloud_filter.validate()
