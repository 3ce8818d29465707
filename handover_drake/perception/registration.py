"""Hand registration: the camera-to-arm calibration error read off the first hand itself.

The cloud is expressed in the first hand's frame H1 through the camera's calibrated pose
X_WC and the arm's kinematics. A calibration error moves every point, the hand's and the
object's alike, by about the same offset near the hand (Sec. 4's "errors in kinematics of
the robot"). The hand's own geometry is known (:class:`HandShapes` from the joint angles), so
the translation that puts the cloud's hand points back on the hand's surfaces measures that
offset; adding it to every point corrects the object's points as well. The localization
(Sec. 3.3) then sees the object where it is relative to the hand, whatever the calibration.

The fit is a damped Gauss-Newton on the translation t minimizing the Huber loss of the
signed distances sd(p_i + t) of the points within a band of the surfaces, the band shrinking
over `bands` as the fit closes in. Directions the visible surfaces do not constrain stay at
0 through the damping. One fit reaches only about as far as its first band, and the fingers
repeat across the hand, so a fit from 0 can end one finger's pitch off. It therefore runs
from every shift of a coarse grid about 0, each first over the wide bands on a few points
(the screening), then again to the last band from the best of them; the fit ending with the
most points in the last band wins, since any ranking of the grid's shifts before a fit can
favour such an alias (see docs/decisions.md, "Registration: grey points, then fits from
every grid start").

The iCub's hand is grey and the objects are coloured, so only the points whose own
saturation (Eq. 2's measure) says grey are fitted: the object's points within the band
would otherwise pull the fit towards the object.
"""

import dataclasses

import numpy as np

from handover_drake.errors import UserInputError
from handover_drake.perception.color import saturation
from handover_drake.perception.hand_shapes import HandShapes
from handover_drake.perception.results import CloudResult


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
    longer correction is refused as a bad fit (iCub eye-hand calibration errors are about 1
    cm). max_points: each fit uses at most this many of the points near the hand, every
    k-th, for speed.
    max_saturation: only the points of at most this saturation (Eq. 2's measure, 0-170) are
    fitted, the hand's grey ones; 25 is the colour filter's mu. 170 fits every point (an
    object as grey as the hand).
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

    def validate(self) -> None:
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
                    f"registration.{name} = {getattr(self, name)}: must be positive "
                    "(damping: >= 0; bands: a non-empty list of positive widths; "
                    "screen_bands: at most len(bands)); fix it")


@dataclasses.dataclass(frozen=True)
class HandFit:
    """The correction t (3,) to add to every cloud point, and how the fit went."""

    shift: np.ndarray
    inliers: int
    ok: bool
    reason: str = ""


def register_hand(
    points: np.ndarray, shapes: HandShapes, config: HandRegistrationConfig
) -> HandFit:
    """The translation that best puts the points near the hand on its surfaces.

    `points` (N, 3) and `shapes` share one frame (H1). Returns a zero shift with ok=False and
    the reason when fewer than config.min_points points lie in the last band or the shift
    exceeds config.max_shift.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    points = points[np.abs(shapes.signed_distance(points)) < config.bands[0] + config.max_shift]
    t, inliers = max(
        (_gauss_newton(points, shapes, config, t, config.bands[config.screen_bands - 1:],
                       config.max_points) for t in _screened(points, shapes, config)),
        key=lambda fit: _preference(fit, config))
    if inliers < config.min_points:
        return HandFit(np.zeros(3), inliers, False, (
            f"{inliers} points within {1000 * config.bands[-1]:.0f} mm of the hand, fewer "
            f"than registration.min_points = {config.min_points}"))
    if np.linalg.norm(t) > config.max_shift:
        return HandFit(np.zeros(3), inliers, False, (
            f"the hand fit moved the cloud {1000 * np.linalg.norm(t):.0f} mm, more than "
            f"registration.max_shift = {1000 * config.max_shift:.0f} mm"))
    return HandFit(t, inliers, True)


def _preference(fit: tuple[np.ndarray, int], config: HandRegistrationConfig) -> tuple:
    """How a fit (shift, inliers) ranks: within max_shift first, then by its inliers."""
    return np.linalg.norm(fit[0]) <= config.max_shift, fit[1]


def _screened(
    points: np.ndarray, shapes: HandShapes, config: HandRegistrationConfig
) -> list[np.ndarray]:
    """The config.refine best (3,) shifts, more than bands[-1] apart, of the screening fits
    from every node of the start grid (see :class:`HandRegistrationConfig`)."""
    axis = config.bands[0] * np.arange(-config.start_reach, config.start_reach + 1)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    sample = points[:: max(1, -(-len(points) // config.screen_sample))]
    fits = sorted(
        (_gauss_newton(sample, shapes, config, t, config.bands[: config.screen_bands],
                       config.screen_points) for t in grid),
        key=lambda fit: _preference(fit, config), reverse=True)
    chosen: list[np.ndarray] = []
    for t, _ in fits:
        if len(chosen) < config.refine and all(
                np.linalg.norm(t - u) > config.bands[-1] for u in chosen):
            chosen.append(t)
    return chosen


def _gauss_newton(
    points: np.ndarray, shapes: HandShapes, config: HandRegistrationConfig, t: np.ndarray,
    bands: list[float], max_points: int,
) -> tuple[np.ndarray, int]:
    """The damped Gauss-Newton fit from the shift t over `bands`, on every k-th of the points
    within bands[0] of the surfaces at t (at most max_points): the shift, and how many of
    all the points it puts within config.bands[-1]."""
    fitted = points[np.abs(shapes.signed_distance(points + t)) < bands[0]]
    fitted = fitted[:: max(1, -(-len(fitted) // max_points))]
    for band in bands:
        for _ in range(config.iterations):
            moved = fitted + t
            distance = shapes.signed_distance(moved)
            near = np.abs(distance) < band
            if near.sum() < 3:
                break
            r = distance[near]
            J = shapes.gradient(moved[near])
            w = np.minimum(1.0, config.huber / np.maximum(np.abs(r), 1e-12))
            H = J.T @ (w[:, None] * J)
            H += config.damping * max(np.linalg.eigvalsh(H).max(), 1e-12) * np.eye(3)
            t = t - np.linalg.solve(H, J.T @ (w * r))
    inliers = int((np.abs(shapes.signed_distance(points + t)) < config.bands[-1]).sum())
    return t, inliers


def register_cloud(
    cloud: CloudResult, shapes: HandShapes, config: HandRegistrationConfig
) -> CloudResult:
    """The cloud with :func:`register_hand`'s shift added to every point (`hand_shift`), or
    as it came when the fit fails (`registration_note` says why), is disabled or the cloud
    is a failure. `shapes`: the hand's exact geometry in the cloud's frame. Only the points of
    saturation at most config.max_saturation are fitted."""
    if not config.enabled or not cloud.ok:
        return cloud
    grey = saturation(cloud.colors) <= config.max_saturation
    fit = register_hand(cloud.points[grey], shapes, config)
    result = dataclasses.replace(
        cloud, points=cloud.points + fit.shift, counts=dict(cloud.counts),
        hand_shift=fit.shift, registration_note=fit.reason,
    )
    result.counts["registration"] = fit.inliers
    return result
