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
from scipy.spatial.transform import Rotation

from handover_drake.perception.color import saturation
from handover_drake.perception.config import HandRegistrationConfig
from handover_drake.perception.results import CloudResult
from handover_drake.station.hand_shapes import HandShapes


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
    reach = config.bands[0] + config.max_shift
    points = points[np.abs(shapes.signed_distance(points, cap=reach)) < reach]
    shifts, counts = _gauss_newton(points, shapes, config, _screened(points, shapes, config),
                                   config.bands[config.screen_bands - 1:], config.max_points)
    t, inliers = max(zip(shifts, counts.tolist(), strict=True),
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
) -> np.ndarray:
    """The config.refine best shifts (K, 3), more than bands[-1] apart, of the screening fits
    from every node of the start grid (see :class:`HandRegistrationConfig`)."""
    axis = config.bands[0] * np.arange(-config.start_reach, config.start_reach + 1)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    sample = points[:: max(1, -(-len(points) // config.screen_sample))]
    shifts, counts = _gauss_newton(sample, shapes, config, grid,
                                   config.bands[: config.screen_bands], config.screen_points)
    fits = sorted(zip(shifts, counts.tolist(), strict=True),
                  key=lambda fit: _preference(fit, config), reverse=True)
    chosen: list[np.ndarray] = []
    for t, _ in fits:
        if len(chosen) < config.refine and all(
                np.linalg.norm(t - u) > config.bands[-1] for u in chosen):
            chosen.append(t)
    return np.array(chosen)


def huber_step(J: np.ndarray, r: np.ndarray, huber: float, damping: float) -> np.ndarray:
    """The damped Gauss-Newton step s (..., k) that J (..., M, k) s best matches the residuals
    r (..., M) (the caller subtracts it), one per leading index, on the Huber loss of
    threshold `huber` (m): each residual weighted min(1, huber / |r|), and Levenberg-Marquardt
    damping `damping` relative to the largest eigenvalue of the normal matrix. A row of J and
    r of zeros is padding: it adds nothing."""
    w = np.minimum(1.0, huber / np.maximum(np.abs(r), 1e-12))
    Jt = np.swapaxes(J, -1, -2)
    H = Jt @ (w[..., None] * J)
    largest = np.maximum(np.linalg.eigvalsh(H).max(axis=-1), 1e-12)
    H += damping * largest[..., None, None] * np.eye(J.shape[-1])
    return np.linalg.solve(H, (Jt @ (w * r)[..., None]))[..., 0]


def _gauss_newton(
    points: np.ndarray, shapes: HandShapes, config: HandRegistrationConfig, starts: np.ndarray,
    bands: list[float], max_points: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The damped Gauss-Newton fits from each shift of `starts` (S, 3) over `bands`, each on
    every k-th of the points within bands[0] of the surfaces at its start (at most
    max_points): the shifts (S, 3), and how many of all the points each puts within
    config.bands[-1] (S,). The fits are independent; they run side by side, padded to the
    longest, so that each step is one distance query and one gradient query for all."""
    t = np.array(starts, dtype=float).reshape(-1, 3)
    first = bands[0]
    chosen = np.abs(shapes.signed_distance(
        (points[None] + t[:, None]).reshape(-1, 3), cap=first)).reshape(len(t), -1) < first
    every = np.maximum(1, -(-chosen.sum(axis=1) // max_points))
    chosen &= (np.cumsum(chosen, axis=1) - 1) % every[:, None] == 0
    order = np.argsort(~chosen, axis=1, kind="stable")[:, : chosen.sum(axis=1).max(initial=0)]
    fitted = points[order]  # (S, M, 3), padded
    valid = np.take_along_axis(chosen, order, axis=1)
    for band in bands:
        live = np.ones(len(t), dtype=bool)
        for _ in range(config.iterations):
            moved = fitted + t[:, None]
            distance = np.zeros(valid.shape)
            use = valid & live[:, None]
            distance[use] = shapes.signed_distance(moved[use], cap=band)
            near = use & (np.abs(distance) < band)
            live &= near.sum(axis=1) >= 3
            if not live.any():
                break
            near &= live[:, None]
            J = np.zeros(fitted[live].shape)
            J[near[live]] = shapes.gradient(moved[near])
            t[live] -= huber_step(J, np.where(near, distance, 0.0)[live], config.huber,
                                  config.damping)
    last = config.bands[-1]
    inliers = (np.abs(shapes.signed_distance((points[None] + t[:, None]).reshape(-1, 3),
                                             cap=last)) < last).reshape(len(t), -1).sum(axis=1)
    return t, inliers


def refine_rigid(points: np.ndarray, shapes: HandShapes, config: HandRegistrationConfig,
                 shift: np.ndarray) -> np.ndarray:
    """The rigid motion X (4x4) that best puts the points on the shapes, from the translation
    `shift`: damped Gauss-Newton on a small rotation w about the centroid c of the points
    within bands[1] (bands[0] if alone) and a translation, over bands[1:], on the Huber loss
    of the signed distances. A point p moved to p + w x (p - c) + dt changes its distance by
    J = [(p - c) x g, g] . (w, dt) for the surface gradient g."""
    X = np.eye(4)
    X[:3, 3] = shift
    moved = np.asarray(points, dtype=float) + shift
    first_band = config.bands[min(1, len(config.bands) - 1)]
    fitted = moved[np.abs(shapes.signed_distance(moved)) < first_band]
    fitted = fitted[:: max(1, -(-len(fitted) // config.max_points))]
    if len(fitted) < 6:
        return X
    centre = fitted.mean(axis=0)
    # The rotation's columns in length units (per radius of the points): the damping, scaled
    # by the largest eigenvalue, would otherwise all but freeze the rotation.
    radius = float(np.sqrt(np.mean(np.sum((fitted - centre) ** 2, axis=1))))
    for band in config.bands[1:]:
        for _ in range(config.iterations):
            distance = shapes.signed_distance(fitted)
            near = np.abs(distance) < band
            if near.sum() < 6:
                break
            g = shapes.gradient(fitted[near])
            J = np.hstack([np.cross(fitted[near] - centre, g) / radius, g])
            step = -huber_step(J, distance[near], config.huber, config.damping)
            step[:3] /= radius
            R = Rotation.from_rotvec(step[:3]).as_matrix()
            U = np.eye(4)
            U[:3, :3], U[:3, 3] = R, centre - R @ centre + step[3:]
            fitted = fitted @ R.T + U[:3, 3]
            X = U @ X
    return X


def fitted_motion(points: np.ndarray, shapes: HandShapes, config: HandRegistrationConfig,
                  fit: HandFit) -> np.ndarray:
    """The registration's rigid motion X (4x4) of the points from their translation fit `fit`
    (:func:`register_hand`): its shift, continued by :func:`refine_rigid` when config.rotation
    and the fit succeeded, so that the calibration's rotation cancels too."""
    if fit.ok and config.rotation:
        return refine_rigid(points, shapes, config, fit.shift)
    X = np.eye(4)
    X[:3, 3] = fit.shift
    return X


def register_cloud(
    cloud: CloudResult, shapes: HandShapes, config: HandRegistrationConfig
) -> CloudResult:
    """The cloud moved by :func:`fitted_motion` (`hand_shift`, and `hand_rotation` with
    config.rotation), or as it came when the fit fails (`registration_note` says why), is
    disabled or the cloud is a failure. `shapes`: the hand's exact geometry in the cloud's
    frame. Only the points of saturation at most config.max_saturation are fitted."""
    if not config.enabled or not cloud.ok:
        return cloud
    grey = saturation(cloud.colors) <= config.max_saturation
    fit = register_hand(cloud.points[grey], shapes, config)
    X = fitted_motion(cloud.points[grey], shapes, config, fit)
    result = dataclasses.replace(
        cloud, points=cloud.points @ X[:3, :3].T + X[:3, 3], counts=dict(cloud.counts),
        hand_shift=X[:3, 3], hand_rotation=X[:3, :3], registration_note=fit.reason,
    )
    result.counts["registration"] = fit.inliers
    return result
