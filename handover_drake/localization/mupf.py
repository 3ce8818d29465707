"""The Memory Unscented Particle Filter (paper Sec. 3.3, after Vezzani et al. 2016), in numpy.

State (Eq. 3): x = [x, y, z, phi, theta, psi], the pose X_CO of the object O in
the cloud frame C with ZYZ Euler angles. The object is stationary (Eq. 5),
x_{t+1} = x_t + w_t with a small artificial noise w_t ~ N(0, Q). Measurements
(Eq. 4) are points y_t on the object surface, processed one per time step.

Per time step, for all N particles at once (one batch of 13 N sigma points,
one distance query):

1. predict: P^- = P + Q (the mean does not move, Eq. 5);
2. unscented correction with y_t; the predicted measurement of a sigma point
   is the closest point of the posed mesh to y_t, and the measurement noise
   is R (or the contact noise for tactile points);
3. proposal: draw x_t ~ N(x^+, P^+) from the particle's corrected Gaussian;
4. weights with memory: the memory likelihood Lambda_t(x) is the product of
   the proximity likelihoods (Eqs. 6-7) of the m most recent measurements.
   The weight increment is Lambda_t(x_t) / Lambda_{t-1}(x_{t-1}) times
   p(x_t | x_{t-1}) / q(x_t | x_{t-1}, y_t) (a sequential Monte Carlo sampler
   with the transition as backward kernel), so every measurement counts once;
   the original multiplied the whole window in at every step and so counted
   each measurement up to m times;
5. systematic resampling when N_eff < N * resample_threshold.

After the last measurement the output is the MAP particle (Eq. 8), with the
posterior estimated as Lambda_L(x^j) sum_i w^i_{L-1} p(x^j | x^i_{L-1}).
Angles are never averaged: sigma-point deviations are the generated offsets,
state differences are wrapped, so the naive Euler averaging of the original
does not arise.

Tactile contacts (the paper's future work) are measurements like cloud points
with their own noise; they are processed first and stay in every memory window.

Ours, beyond the paper (see :class:`MupfConfig`): the search region is centred
on the centroid of the cloud (not the hand); and the two most likely distinct
particles, each turned by the 24 rotations that permute the object's axes, are
refined by damped Gauss-Newton on the distances (the same measurements, with robust
weights), the best results refined once more from six slides each along their axes, and
the most likely of all kept, by the likelihood at the view's own noise scale. Without it
(refine_candidates = 0) the output is the MAP particle of Eq. 8.

Ours, the line of sight: given the camera's position, the choice of the refined result
also counts the object surface that a pose puts in front of what the camera saw there
(:class:`SeenDepth`): a cup upside down fits the points seen inside it as well as the cup
upright, but its bottom would have hidden them.

Ours, speed: the filter's steps (unscented corrections, memory windows) read the distances
and closest points from the mesh's signed distance on a grid (MupfConfig.grid_spacing,
localization.model.DistanceGrid), and so do the refinement's first iterations; its last
iterations and the choice of the result use the exact query.

Ours, outliers (residual hand points, mixed pixels): points that lie off every densely
sampled surface are dropped before the down-sampling (the isolation gate; farthest-point
sampling would pick them first); each measurement's proximity likelihood is a mixture of
the Gaussian of Eq. 7 and a uniform outlier density, in the weights, the choice of the
result and, as its inlier probability, in the unscented correction (the noise is divided by
it) and in the refinement's weights (at a noise scale estimated from the distances).

Ours, the hand's free space (the paper's future work: what the robot knows of its
hand, fused into the localization): given the space the object held in the hand
cannot take (:func:`handover_drake.station.hands.behind_palm`, in the cloud
frame), each of the object's surface samples that a pose puts there counts as one
more measurement, at its depth with the variance `hand_noise`, in the refinement
and in its choice of the most likely result, because vision alone can put the object
into the palm's space by more than a centimetre (scripts/bench_free_space.py,
docs/results.md "The hand's free space in the localization").
"""

import dataclasses
import itertools
import math

import numpy as np
from scipy.spatial import cKDTree

from handover_drake.localization.config import MupfConfig
from handover_drake.localization.euler import (
    euler_zyz_to_matrix,
    matrix_to_euler_zyz,
    random_rotations,
    rotate_zyz,
    wrap_angle,
)
from handover_drake.localization.model import DistanceGrid, MeshDistanceModel, surface_samples
from handover_drake.station.hand_shapes import HandShapes

STATE_DIM = 6
MIN_POINTS = 10
AXIS_PERMUTATIONS = np.array(
    [
        m
        for m in (
            np.diag(signs)[list(order)]
            for order in itertools.permutations(range(3))
            for signs in itertools.product((1.0, -1.0), repeat=3)
        )
        if np.linalg.det(m) > 0
    ]
)
"""The 24 rotations that map the object's axes onto its axes (signed permutations)."""


@dataclasses.dataclass
class MupfEstimate:
    """The result of one localization."""

    X_CO: np.ndarray
    """4x4 pose of the object (mesh frame O) in the cloud frame C."""
    state: np.ndarray
    """[x, y, z, phi, theta, psi] (Eq. 3) of X_CO."""
    log_likelihood: float
    """Sum over the measurements of the log proximity likelihood (Eqs. 6-7) at the estimate."""
    mean_distance: float
    """Mean distance (m) of the measurements to the posed mesh."""
    num_measurements: int
    """Measurements used: down-sampled cloud points plus contacts."""


def split_finite(points: np.ndarray) -> tuple[np.ndarray, int]:
    """The rows of an (N, 3) array with all coordinates finite, and the number dropped."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    finite = np.isfinite(points).all(axis=1)
    return points[finite], int(np.count_nonzero(~finite))


def downsample(points: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """`count` points by farthest-point sampling from a random start; all of them, in
    farthest-point order, when there are fewer. The order spreads the first measurements
    over the whole visible surface. Squared distances, in place and coordinates first: the
    same choice as distances (the order is kept) without a square root, new arrays per point
    or a reduction along a 3-wide axis."""
    count = min(count, len(points))
    chosen = np.empty(count, dtype=np.int64)
    chosen[0] = rng.integers(len(points))
    columns = np.ascontiguousarray(points.T)
    nearest = np.full(len(points), np.inf)
    squared = np.empty(len(points))
    term = np.empty(len(points))
    for k in range(count):
        if k:
            chosen[k] = int(np.argmax(nearest))
        np.subtract(columns[0], columns[0, chosen[k]], out=squared)
        np.multiply(squared, squared, out=squared)
        for axis in (1, 2):
            np.subtract(columns[axis], columns[axis, chosen[k]], out=term)
            np.multiply(term, term, out=term)
            np.add(squared, term, out=squared)
        np.minimum(nearest, squared, out=nearest)
    return points[chosen]


def isolated(points: np.ndarray, neighbours: int, ratio: float) -> np.ndarray:
    """Mask (N,) of the points whose `neighbours`-th nearest other point is more than `ratio`
    times the median such distance away: points off every densely sampled surface."""
    if neighbours < 1 or len(points) <= neighbours:
        return np.zeros(len(points), dtype=bool)
    distance = cKDTree(points).query(points, k=neighbours + 1)[0][:, -1]
    return distance > ratio * np.median(distance)


def log_proximity(
    distance: np.ndarray, variance: np.ndarray | float, share: float, spread: float
) -> tuple[np.ndarray, np.ndarray]:
    """(log likelihood, inlier probability) of distances d to the surface: the mixture
    (1 - share) N(d; 0, variance) + share / spread of an object point and an outlier."""
    log_inlier = -0.5 * (distance**2 / variance + np.log(2 * math.pi * variance))
    if share <= 0.0:
        return log_inlier, np.ones_like(log_inlier)
    log_inlier = log_inlier + math.log1p(-share)
    total = np.logaddexp(log_inlier, math.log(share / spread))
    return total, np.exp(log_inlier - total)


def state_to_transform(state: np.ndarray) -> np.ndarray:
    """4x4 X_CO (..., 4, 4) of states (..., 6) (Eq. 3)."""
    transform = np.zeros(state.shape[:-1] + (4, 4))
    transform[..., :3, :3] = euler_zyz_to_matrix(state[..., 3:])
    transform[..., :3, 3] = state[..., :3]
    transform[..., 3, 3] = 1.0
    return transform


def _sqrt_psd(covariance: np.ndarray) -> np.ndarray:
    """Lower Cholesky factors of a batch of covariances, symmetrized, with a tiny jitter."""
    symmetric = 0.5 * (covariance + np.swapaxes(covariance, -1, -2))
    jitter = 1e-12 * np.eye(covariance.shape[-1])
    try:
        return np.linalg.cholesky(symmetric + jitter)
    except np.linalg.LinAlgError:
        values, vectors = np.linalg.eigh(symmetric)
        factor = vectors * np.sqrt(np.clip(values, 1e-12, None))[..., None, :]
        return np.linalg.cholesky(factor @ np.swapaxes(factor, -1, -2) + jitter)


def _log_gaussian(delta: np.ndarray, chol: np.ndarray) -> np.ndarray:
    """log N(delta; 0, L L^T) for a batch of deviations (..., 6) and lower factors (..., 6,
    6). L z = delta by forward substitution over the 6 rows: a general solve's pivoted LU
    costs ten times more on the posterior's N x N pairs."""
    z = np.empty(np.broadcast_shapes(delta.shape, chol.shape[:-1]))
    for i in range(STATE_DIM):
        remainder = delta[..., i].copy()
        for j in range(i):
            remainder -= chol[..., i, j] * z[..., j]
        z[..., i] = remainder / chol[..., i, i]
    log_det = np.log(np.diagonal(chol, axis1=-2, axis2=-1)).sum(-1)
    return -0.5 * (z * z).sum(-1) - log_det - 0.5 * STATE_DIM * math.log(2 * math.pi)


def _log_gaussian_draws(noise: np.ndarray, chol: np.ndarray) -> np.ndarray:
    """log N(L z; 0, L L^T) of draws L z (..., 6) from standard normal z = `noise` and lower
    factors L (..., 6, 6): _log_gaussian's value without the substitution, which only
    returns z."""
    log_det = np.log(np.diagonal(chol, axis1=-2, axis2=-1)).sum(-1)
    return -0.5 * (noise * noise).sum(-1) - log_det - 0.5 * STATE_DIM * math.log(2 * math.pi)


def _inverse_symmetric_3x3(matrix: np.ndarray) -> np.ndarray:
    """Inverses of a batch of symmetric positive definite 3x3 matrices (..., 3, 3) by their
    cofactors: np.linalg.inv's values at a fraction of its cost on the filter's N per step."""
    a, b, c = matrix[..., 0, 0], matrix[..., 0, 1], matrix[..., 0, 2]
    d, e, f = matrix[..., 1, 1], matrix[..., 1, 2], matrix[..., 2, 2]
    cofactors = [d * f - e * e, c * e - b * f, b * e - c * d]
    cofactors += [cofactors[1], a * f - c * c, b * c - a * e]
    cofactors += [cofactors[2], cofactors[5], a * d - b * b]
    inverse = np.stack(cofactors, axis=-1).reshape(matrix.shape)
    inverse /= (a * cofactors[0] + b * cofactors[1] + c * cofactors[2])[..., None, None]
    return inverse


def _state_delta(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    delta = a - b
    delta[..., 3:] = wrap_angle(delta[..., 3:])
    return delta


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for arrays (..., 3): np.cross's values, several times faster on small batches
    (np.cross moves the axes and checks its arguments at every call)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _gauss_newton_step(
    transforms: np.ndarray,
    closest_C: np.ndarray,
    normals_C: np.ndarray,
    points: np.ndarray,
    weights: np.ndarray,
    damping: float = 1e-3,
) -> np.ndarray:
    """One damped Gauss-Newton step on the weighted squared distances for a batch of K poses.

    With closest model points c of the measurements y and the directions n from c to y
    (all (K, M, 3) in C; the face normal for a point on the surface) and weights (K, M),
    the distances n . (y - c) are
    linearized in a small motion of the object (a rotation w about the centroid mu of the
    closest points, a translation v) and the 6x6 normal equations solved. Levenberg-Marquardt
    damping (relative to the mean diagonal of each block) keeps the step small along motions
    a view leaves free: a solid of revolution spinning about its axis, a face sliding on
    itself.
    """
    w = weights / weights.sum(axis=1, keepdims=True)
    centre = np.einsum("km,kmi->ki", w, closest_C)
    lever = closest_C - centre[:, None]
    residual = np.einsum("kmi,kmi->km", normals_C, points - closest_C)
    jacobian = np.concatenate([_cross(lever, normals_C), normals_C], axis=-1)
    weighted = jacobian * w[..., None]
    hessian = np.swapaxes(weighted, 1, 2) @ jacobian
    diagonal = np.diagonal(hessian, axis1=1, axis2=2)
    blocks = np.repeat(diagonal.reshape(-1, 2, 3).mean(-1), 3, axis=1)
    hessian = hessian + (damping * blocks + 1e-12)[..., None] * np.eye(6)
    step = np.linalg.solve(hessian, np.einsum("kmj,km->kj", weighted, residual)[..., None])[..., 0]
    omega, velocity = step[:, :3], step[:, 3:]
    angle = np.linalg.norm(omega, axis=1, keepdims=True)
    axis = omega / np.maximum(angle, 1e-12)
    skew = np.zeros((len(step), 3, 3))
    skew[:, [2, 0, 1], [1, 2, 0]] = axis
    skew[:, [1, 2, 0], [2, 0, 1]] = -axis
    sin, cos = np.sin(angle)[..., None], np.cos(angle)[..., None]
    rotation = np.eye(3) + sin * skew + (1 - cos) * skew @ skew
    delta = np.tile(np.eye(4), (len(step), 1, 1))
    delta[:, :3, :3] = rotation
    delta[:, :3, 3] = centre + velocity - np.einsum("kij,kj->ki", rotation, centre)
    return delta @ transforms


CHOICE_BATCH = 4
"""How many candidates the refinement's choice poses at a time for the line-of-sight term
(see MemoryUnscentedParticleFilter._choose): the best by the fit usually settles it."""
MAX_SEEN_BINS = 1000
"""The most bins a side of :class:`SeenDepth`'s grid, so that a cloud of repeated points (a
median spacing of 0) gets a grid of bounded size."""


class SeenDepth:
    """What a depth view says of the space in front of it: the least range (m) from the
    viewpoint of the cloud's points in each bin of a grid over the view's tangent plane, the
    bins twice the points' median spacing there (at most MAX_SEEN_BINS a side). An object
    surface point nearer than that range in its bin would have hidden the points seen there;
    a bin without points (a fingertip's patch, the background) says nothing, and a point
    behind the least range (occluded, or a stray point behind the surface) costs nothing.
    The viewpoint must be finite and see every point on one side of it (each ray within 90
    degrees of the rays' mean, as a depth camera's field of view is), else ValueError."""

    def __init__(self, points_C: np.ndarray, viewpoint_C: np.ndarray) -> None:
        self.viewpoint = np.asarray(viewpoint_C, dtype=np.float64)
        if self.viewpoint.shape != (3,) or not np.all(np.isfinite(self.viewpoint)):
            raise ValueError(f"the viewpoint must be 3 finite numbers, got {viewpoint_C}")
        rays = points_C - self.viewpoint
        axis = rays.sum(axis=0)
        if not np.all(rays @ axis > 0.0):
            raise ValueError(
                "the viewpoint must see every cloud point on one side of it (each ray within "
                "90 degrees of the rays' mean); is it the camera's position in the cloud frame?"
            )
        axis /= np.linalg.norm(axis)
        helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
        first = np.cross(axis, helper)
        first /= np.linalg.norm(first)
        self.basis = np.stack([first, np.cross(axis, first), axis])
        plane, ranges = self._project(points_C)
        spacing = np.median(cKDTree(plane).query(plane, k=2)[0][:, 1])
        self.origin = plane.min(axis=0)
        extent = float(np.max(plane.max(axis=0) - self.origin))
        self.bin = max(2.0 * float(spacing), extent / MAX_SEEN_BINS, 1e-9)
        index = np.floor((plane - self.origin) / self.bin).astype(np.int64)
        self.least = np.full(tuple(index.max(axis=0) + 1), np.inf)
        np.minimum.at(self.least, (index[:, 0], index[:, 1]), ranges)

    def _project(self, points_C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tangent-plane coordinates (..., 2) and ranges (...) of points (..., 3) in C; a point
        behind the viewpoint gets coordinates far outside the grid."""
        local = (points_C - self.viewpoint) @ self.basis.T
        ahead = np.maximum(local[..., 2], 1e-9)
        plane = local[..., :2] / ahead[..., None]
        plane[local[..., 2] <= 0.0] = np.inf
        return plane, np.linalg.norm(local, axis=-1)

    def in_front(self, points_C: np.ndarray) -> np.ndarray:
        """How far (m, >= 0) each point (..., 3) lies in front of the least seen range of its
        bin, less twice the bin's width at the point's range (what a surface up to 63 degrees
        from square to the rays spans in range across a bin: the least range need not be at
        the point's own ray); 0 in a bin without points or outside the grid."""
        plane, ranges = self._project(points_C)
        index = np.floor((plane - self.origin) / self.bin)
        inside = np.all((index >= 0) & (index < self.least.shape), axis=-1)
        safe = np.where(inside[..., None], index, 0).astype(np.int64)
        least = np.where(inside, self.least[safe[..., 0], safe[..., 1]], np.inf)
        ahead = np.where(np.isfinite(least), least - ranges * (1.0 + 2.0 * self.bin), 0.0)
        return np.maximum(ahead, 0.0)


class MemoryUnscentedParticleFilter:
    """Localizes a mesh in a point cloud (and optional tactile contacts) with the MUPF."""

    def __init__(self, model: MeshDistanceModel, config: MupfConfig | None = None) -> None:
        self.model = model
        self.config = config or MupfConfig()
        self.config.validate()
        n = STATE_DIM
        c = self.config
        lam = c.alpha**2 * (n + c.kappa) - n
        self._spread = n + lam
        self._wm = np.full(2 * n + 1, 1.0 / (2 * self._spread))
        self._wm[0] = lam / self._spread
        self._wc = self._wm.copy()
        self._wc[0] += 1.0 - c.alpha**2 + c.beta
        self._process_noise = np.diag(c.process_noise)
        self._samples_O = surface_samples(model.mesh, c.hand_samples)
        self._samples_columns_O = np.ascontiguousarray(self._samples_O.T)
        """The samples coordinates first (3, S): R @ them is one product per pose, about ten
        times cheaper than the samples' rows times R^T, and the posed samples stay
        coordinates first, whose columns the hand's bounds test reads."""
        self._steps: MeshDistanceModel | DistanceGrid = model
        """What the filter's steps query: the grid when configured and the mesh is watertight
        (its sign needs an inside), else the exact model."""
        if c.grid_spacing is not None and model.mesh.is_watertight:
            self._steps = DistanceGrid(model, c.grid_spacing, c.grid_margin)

    def _to_object(self, states: np.ndarray, points: np.ndarray) -> np.ndarray:
        """p_O = R_CO^T (y - p_CO) for states (..., 6) and points (..., M, 3) -> (..., M, 3)."""
        rotation = euler_zyz_to_matrix(states[..., 3:])
        return (points - states[..., None, :3]) @ rotation

    def log_likelihood(
        self, states: np.ndarray, points: np.ndarray, variances: np.ndarray
    ) -> np.ndarray:
        """Sum of log proximity likelihoods (Eqs. 6-7, with the outlier mixture of
        `outlier_share`) of points (M, 3) for states (..., 6), on the exact distances."""
        return self._log_likelihood(self.model, states, points, variances)

    def _log_likelihood(
        self,
        model: MeshDistanceModel | DistanceGrid,
        states: np.ndarray,
        points: np.ndarray,
        variances: np.ndarray,
    ) -> np.ndarray:
        """:meth:`log_likelihood` on the distances of `model`."""
        if len(points) == 0:
            return np.zeros(states.shape[:-1])
        c = self.config
        distance = model.distances(self._to_object(states, points))
        return log_proximity(distance, variances, c.outlier_share, c.outlier_range)[0].sum(-1)

    def _predicted_measurements(self, sigma: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Closest points (N, S, 3) in C of the mesh posed at each sigma point (N, S, 6) to y.
        The rotations' cosines and sines are taken in float32, six times cheaper than in
        float64 and within 1e-7 of them: 1e-8 m at a 0.1 m lever, far below the grid's error."""
        columns = sigma.reshape(-1, STATE_DIM).T
        angles = columns[3:].astype(np.float32)
        cos, sin = np.cos(angles), np.sin(angles)
        p_O = rotate_zyz(cos, sin, y[:, None] - columns[:3], inverse=True)
        closest_O = self._steps.closest_points(p_O.T)
        closest_C = rotate_zyz(cos, sin, closest_O.T) + columns[:3]
        return closest_C.T.reshape(sigma.shape[:-1] + (3,))

    def _initial_particles(
        self, centre: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        c = self.config
        half = c.search_half_size if c.search_half_size is not None else self.model.diameter / 2
        states = np.empty((c.num_particles, STATE_DIM))
        states[:, :3] = centre + rng.uniform(-half, half, size=(c.num_particles, 3))
        states[:, 3:] = matrix_to_euler_zyz(random_rotations(c.num_particles, rng))
        covariances = np.tile(np.diag(c.initial_covariance), (c.num_particles, 1, 1))
        return states, covariances

    def localize(
        self,
        points_C: np.ndarray,
        rng: np.random.Generator,
        contacts_C: np.ndarray | None = None,
        hand_C: HandShapes | None = None,
        viewpoint_C: np.ndarray | None = None,
    ) -> MupfEstimate:
        """Estimate X_CO from finite cloud points (N >= 1, 3) and optional contacts (K, 3).

        Isolated points are dropped (unless fewer than MIN_POINTS would stay) and the rest
        down-sampled to L points; contacts, when given, are processed first with their own
        noise and stay in every memory window.
        `hand_C`, when given, is the space in C that the object held in the hand cannot
        take; the refinement keeps the object out of it (the free-space term).
        `viewpoint_C`, when given, is the position (3,) in C of the depth camera that saw
        the cloud; the refinement's choice then also counts object surface that a pose puts
        in front of what the camera saw (:class:`SeenDepth`, the line-of-sight term; a
        viewpoint that cannot have seen the cloud is a ValueError).
        """
        c = self.config
        if len(points_C) == 0:
            raise ValueError("the MUPF needs at least one cloud point")
        points_C = np.asarray(points_C, dtype=np.float64)
        kept = points_C[~isolated(points_C, c.isolation_neighbours, c.isolation_ratio)]
        kept = kept if len(kept) >= MIN_POINTS else points_C
        cloud = downsample(kept, c.num_measurements, rng)
        seen = None if viewpoint_C is None else SeenDepth(kept, viewpoint_C)
        contacts = np.zeros((0, 3)) if contacts_C is None else np.asarray(contacts_C, float)
        measurements = np.vstack([contacts, cloud])
        variances = np.concatenate(
            [np.full(len(contacts), c.contact_noise), np.full(len(cloud), c.measurement_noise)]
        )
        states, covariances = self._initial_particles(cloud.mean(axis=0), rng)
        log_weights = np.full(c.num_particles, -math.log(c.num_particles))
        log_memory = np.zeros(c.num_particles)
        for t, (y, r) in enumerate(zip(measurements, variances, strict=True)):
            corrected, corrected_cov, prior_root = self._unscented_correction(
                states, covariances, y, r
            )
            corrected_root = _sqrt_psd(corrected_cov)
            noise = rng.standard_normal((c.num_particles, STATE_DIM))
            step = (corrected_root @ noise[..., None])[..., 0]
            proposed = corrected + step
            proposed[:, 3:] = wrap_angle(proposed[:, 3:])
            recent = 0 if c.memory is None else max(0, t + 1 - c.memory)
            window = np.concatenate(
                [np.arange(min(recent, len(contacts))), np.arange(recent, t + 1)]
            )
            new_memory = self._log_likelihood(
                self._steps, proposed, measurements[window], variances[window]
            )
            log_prior = _log_gaussian(_state_delta(proposed, states), prior_root)
            log_proposal = _log_gaussian_draws(noise, corrected_root)
            wrapped = np.abs(step[:, 3:]).max(axis=1) >= math.pi
            if wrapped.any():
                log_proposal[wrapped] = _log_gaussian(
                    _state_delta(proposed[wrapped], corrected[wrapped]), corrected_root[wrapped]
                )
            previous = (states, log_weights, prior_root)
            log_weights = log_weights + new_memory - log_memory + log_prior - log_proposal
            log_weights -= np.logaddexp.reduce(log_weights)
            states, covariances, log_memory = proposed, corrected_cov, new_memory
            effective = np.exp(-np.logaddexp.reduce(2 * log_weights))
            if t + 1 < len(measurements) and effective < c.resample_threshold * c.num_particles:
                index = _systematic_resample(log_weights, rng)
                states, covariances, log_memory = (
                    a[index] for a in (states, covariances, log_memory)
                )
                log_weights = np.full(c.num_particles, -math.log(c.num_particles))
        order = np.argsort(-self._log_posterior(states, log_memory, *previous))
        best = self._refine(states[order], measurements, variances, hand_C, seen)
        best_ll = float(self.log_likelihood(best, measurements, variances))
        distance = self.model.distances(self._to_object(best, measurements))
        return MupfEstimate(
            X_CO=state_to_transform(best),
            state=best,
            log_likelihood=best_ll,
            mean_distance=float(distance.mean()),
            num_measurements=len(measurements),
        )

    def _unscented_correction(
        self, states: np.ndarray, covariances: np.ndarray, y: np.ndarray, r: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One prediction (Eq. 5) and unscented correction with measurement y for all particles
        at once: corrected means (N, 6), covariances (N, 6, 6), and the Cholesky factors of the
        predicted covariances (the transition density of the weights). The measurement noise
        r is divided by y's inlier probability under the outlier mixture (its distance from
        the predicted measurement against r), so that a point off the surface barely moves a
        particle."""
        predicted_cov = covariances + self._process_noise
        root = _sqrt_psd(self._spread * predicted_cov)
        offsets = np.concatenate(
            [
                np.zeros((len(states), 1, STATE_DIM)),
                np.swapaxes(root, 1, 2),
                -np.swapaxes(root, 1, 2),
            ],
            axis=1,
        )
        y_hat = self._predicted_measurements(states[:, None] + offsets, y)
        y_mean = self._wm @ y_hat
        dy = y_hat - y_mean[:, None]
        weighted_dy = self._wc[:, None] * dy
        c = self.config
        noise = np.full(len(states), r)
        if c.outlier_share > 0.0:
            inlier = log_proximity(
                np.linalg.norm(y - y_mean, axis=-1), r, c.outlier_share, c.outlier_range
            )[1]
            noise /= np.maximum(inlier, 1e-6)
        p_yy = np.swapaxes(weighted_dy, 1, 2) @ dy
        p_yy[:, [0, 1, 2], [0, 1, 2]] += noise[:, None]
        p_xy = np.swapaxes(offsets, 1, 2) @ weighted_dy
        gain = p_xy @ _inverse_symmetric_3x3(p_yy)
        corrected = states + (gain @ (y - y_mean)[..., None])[..., 0]
        corrected_cov = predicted_cov - p_xy @ np.swapaxes(gain, 1, 2)
        return corrected, corrected_cov, root / math.sqrt(self._spread)

    def _log_posterior(
        self,
        states: np.ndarray,
        log_memory: np.ndarray,
        previous_states: np.ndarray,
        previous_log_weights: np.ndarray,
        previous_roots: np.ndarray,
    ) -> np.ndarray:
        """log p_{L|L}(x^j) up to a constant (Eq. 8): Lambda_L(x^j) times the predicted prior
        sum_i w^i_{L-1} N(x^j; x^i_{L-1}, P^-_i)."""
        delta = _state_delta(states[:, None], previous_states[None])
        log_kernel = _log_gaussian(delta, np.broadcast_to(previous_roots, delta.shape + (6,)))
        return log_memory + np.logaddexp.reduce(log_kernel + previous_log_weights, axis=1)

    def _free_space(
        self, transforms: np.ndarray, hand_C: HandShapes
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The free-space measurements of K poses (4x4 X_CO): of the object's surface samples
        s in C, those inside the hand (at most S of them per pose, (K, S, 3), the rest of a
        row padding of weight 0), the hand's outward normals g at them, the points s - d g on
        the hand's surface (d < 0 the signed distance) and weights 1 / hand_noise inside, 0
        for the padding; as closest points, normals, measurements and weights of a
        Gauss-Newton step. The samples outside the hand, most of them, weigh 0 and are left
        out, so that the step's sums run over the measurements that count."""
        columns = np.empty((3, len(transforms), len(self._samples_O)))
        np.matmul(transforms[:, :3, :3], self._samples_columns_O, out=columns.transpose(1, 0, 2))
        columns += transforms[:, :3, 3].T[..., None]
        samples_C = columns.transpose(1, 2, 0)
        depth = hand_C.signed_distance(columns.reshape(3, -1).T, cap=0.0)
        inside = depth.reshape(samples_C.shape[:2]) < 0.0
        order = np.argsort(~inside, axis=1, kind="stable")[:, : inside.sum(axis=1).max(initial=0)]
        samples = np.take_along_axis(samples_C, order[..., None], axis=1)
        depth = np.take_along_axis(depth.reshape(inside.shape), order, axis=1)
        inside = depth < 0.0
        normals = np.zeros_like(samples)
        if inside.any():
            gradient = hand_C.gradient(samples[inside])
            normals[inside] = gradient / np.linalg.norm(gradient, axis=1, keepdims=True)
        surface = samples - depth[..., None] * normals
        return samples, normals, surface, inside / self.config.hand_noise

    def _hand_log_likelihood(self, states: np.ndarray, hand_C: HandShapes | None) -> np.ndarray:
        """The log likelihood (K,) of the free-space measurements of states (K, 6), up to a
        constant: -1/2 sum of squared depths inside the hand over hand_noise; 0 without hand."""
        if hand_C is None:
            return np.zeros(len(states))
        samples, _, surface, weights = self._free_space(state_to_transform(states), hand_C)
        return -0.5 * (weights * ((samples - surface) ** 2).sum(-1)).sum(-1)

    def _refine(
        self,
        ranked: np.ndarray,
        points: np.ndarray,
        variances: np.ndarray,
        hand_C: HandShapes | None = None,
        seen: SeenDepth | None = None,
    ) -> np.ndarray:
        """Ours: Gauss-Newton ICP on the distances (Eq. 7; the grid's, then the exact ones
        for the last refine_exact_iterations) from the best distinct particles, each also
        turned by the 24 rotations that permute the object's axes (the discrete modes a
        partial view leaves open: a bottle upside down, a box with two similar sides
        swapped); the best by the fit and the best by the fit and line of sight (see
        :meth:`_choose`) are each moved by +-refine_slide along their axes and refined again
        (a face that slid along the view's surface onto a nearby local minimum), and the best
        of all the candidates by both is the result. Without refinement, the MAP particle
        (Eq. 8)."""
        c = self.config
        if c.refine_candidates == 0:
            return ranked[0]
        _, first = np.unique(ranked, axis=0, return_index=True)
        starts = state_to_transform(ranked[np.sort(first)[: c.refine_candidates]])
        transforms = np.repeat(starts, len(AXIS_PERMUTATIONS), axis=0)
        transforms[:, :3, :3] = np.einsum(
            "kij,ajl->kail", starts[:, :3, :3], AXIS_PERMUTATIONS
        ).reshape(-1, 3, 3)
        refined = self._iterate(transforms, points, variances, hand_C)
        candidates = np.vstack([ranked[:1], _transform_to_state(refined)])
        distance, hand = self._evidence(candidates, points, hand_C)
        ahead: dict[int, np.ndarray] = {}
        by_fit, best = self._choose(candidates, distance, hand, variances, seen, ahead)
        if c.refine_slide > 0.0:
            chosen = state_to_transform(candidates[np.unique([by_fit, best])])
            axes = np.swapaxes(chosen[:, :3, :3], 1, 2)
            slides = np.repeat(chosen, 6, axis=0)
            slides[:, :3, 3] += c.refine_slide * np.concatenate([axes, -axes], 1).reshape(-1, 3)
            slid = _transform_to_state(self._iterate(slides, points, variances, hand_C))
            more_distance, more_hand = self._evidence(slid, points, hand_C)
            candidates = np.vstack([candidates, slid])
            distance = np.vstack([distance, more_distance])
            hand = np.concatenate([hand, more_hand])
            best = self._choose(candidates, distance, hand, variances, seen, ahead)[1]
        return candidates[best]

    def _iterate(
        self,
        transforms: np.ndarray,
        points: np.ndarray,
        variances: np.ndarray,
        hand_C: HandShapes | None,
    ) -> np.ndarray:
        """refine_iterations Gauss-Newton steps of the poses (K, 4, 4) on the points' robust
        weights and the free-space term; the poses (K' <= K, 4, 4) afterwards, K' the
        refine_keep most likely after refine_prune_after steps when pruning is on."""
        c = self.config
        for iteration in range(c.refine_iterations):
            rotation, position = transforms[:, :3, :3], transforms[:, :3, 3]
            p_O = (points[None] - position[:, None]) @ rotation
            exact = iteration >= c.refine_iterations - c.refine_exact_iterations
            source = self.model if exact else self._steps
            closest_O, normals_O = source.closest_points_and_normals(p_O)
            closest_C = closest_O @ np.swapaxes(rotation, 1, 2) + position[:, None]
            offset = points[None] - closest_C
            distance = np.linalg.norm(offset, axis=-1, keepdims=True)
            face_normals_C = normals_O @ np.swapaxes(rotation, 1, 2)
            normals_C = np.where(
                distance > 1e-7, offset / np.maximum(distance, 1e-7), face_normals_C
            )
            measured = np.broadcast_to(points, closest_C.shape)
            scale = np.maximum(c.refine_noise_floor, 1.4826 * np.median(distance[..., 0], axis=1))
            inlier = log_proximity(
                distance[..., 0], scale[:, None] ** 2, c.refine_outlier_share, c.outlier_range
            )[1]
            weights = inlier / variances
            rows = (closest_C, normals_C, measured, weights)
            free = None if hand_C is None else self._free_space(transforms, hand_C)
            keep_all = c.refine_keep is None or len(transforms) <= c.refine_keep
            if iteration == c.refine_prune_after and not keep_all:
                score = self._choice_score(distance[..., 0], variances)[0]
                if free is not None:
                    score -= 0.5 * (free[3] * ((free[0] - free[2]) ** 2).sum(-1)).sum(-1)
                keep = np.argsort(-score)[: c.refine_keep]
                transforms = transforms[keep]
                rows = tuple(a[keep] for a in rows)
                free = None if free is None else tuple(a[keep] for a in free)
            if free is not None:
                rows = tuple(
                    np.concatenate(pair, axis=1) for pair in zip(rows, free, strict=True)
                )
            transforms = _gauss_newton_step(transforms, *rows)
        return transforms

    def _choice_score(
        self, distance: np.ndarray, variances: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """The log likelihoods (K,) of K poses' measurement distances (K, M) (m) under the
        mixture of refine_outlier_share, and the noise scale (m) they are taken at: the view's
        own, max(choice_noise_floor, the least over the poses of 1.4826 median distance),
        each variance scaled from measurement_noise to its square. A common scale, so that
        poses compare, and the view's, since at the filter's 5 mm a pose that fits a view
        1 mm worse loses only about 1.5 nats over 100 points."""
        c = self.config
        scale = max(c.choice_noise_floor, float(np.min(1.4826 * np.median(distance, axis=1))))
        scaled = variances * (scale**2 / c.measurement_noise)
        score = log_proximity(distance, scaled, c.refine_outlier_share, c.outlier_range)[0]
        return score.sum(-1), scale

    def _evidence(
        self, candidates: np.ndarray, points: np.ndarray, hand_C: HandShapes | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The fit's evidence of the candidate states (K, 6): the measurements' exact
        distances (K, M) and the free-space log likelihood (K,) (0 without `hand_C`)."""
        distance = self.model.distances(self._to_object(candidates, points))
        return distance, self._hand_log_likelihood(candidates, hand_C)

    def _choose(
        self,
        candidates: np.ndarray,
        distance: np.ndarray,
        hand: np.ndarray,
        variances: np.ndarray,
        seen: SeenDepth | None,
        ahead: dict[int, np.ndarray],
    ) -> tuple[int, int]:
        """The indices of the candidates (K, 6) best by the fit (:meth:`_choice_score` of
        their `distance` plus the free-space term `hand`) and best by the fit and the
        line-of-sight term (the first of equals, as argmax). The line-of-sight term: each
        object surface sample more than 3 noise scales in front of the seen range of its bin
        (`seen`) is a measurement that far off (the same mixture and scale), the samples
        together weighing as much as the measurements. It is at most 0, so the candidates
        are taken in the order of their fit, CHOICE_BATCH at a time, until the next fit is
        below the best total: the others' samples are never posed. `ahead` keeps the
        candidates' depths in front of the seen range (m, (S,) by index) across calls."""
        c = self.config
        score, scale = self._choice_score(distance, variances)
        fit = score + hand
        order = np.argsort(-fit, kind="stable")
        if seen is None:
            return int(order[0]), int(order[0])
        floor = log_proximity(np.zeros(1), scale**2, c.refine_outlier_share, c.outlier_range)[0]
        best, best_total = int(order[0]), -np.inf
        for start in range(0, len(order), CHOICE_BATCH):
            batch = order[start : start + CHOICE_BATCH]
            batch = batch[fit[batch] >= best_total]
            if len(batch) == 0:
                break
            missing = [int(k) for k in batch if int(k) not in ahead]
            if missing:
                X_CO = state_to_transform(candidates[missing])
                samples_C = self._samples_O @ np.swapaxes(X_CO[:, :3, :3], 1, 2)
                depths = seen.in_front(samples_C + X_CO[:, None, :3, 3])
                ahead.update(zip(missing, depths, strict=True))
            beyond = np.maximum(np.stack([ahead[int(k)] for k in batch]) - 3 * scale, 0.0)
            cost = log_proximity(beyond, scale**2, c.refine_outlier_share, c.outlier_range)[0]
            total = fit[batch] + (cost - floor).sum(-1) * distance.shape[1] / beyond.shape[1]
            for k, value in zip(batch, total, strict=True):
                if value > best_total or (value == best_total and k < best):
                    best, best_total = int(k), float(value)
        return int(order[0]), best


def _transform_to_state(transforms: np.ndarray) -> np.ndarray:
    """States (K, 6) (Eq. 3) of 4x4 poses (K, 4, 4)."""
    return np.concatenate(
        [transforms[:, :3, 3], matrix_to_euler_zyz(transforms[:, :3, :3])], axis=1
    )


def _systematic_resample(log_weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices drawn by systematic resampling from normalized log weights."""
    count = len(log_weights)
    cumulative = np.cumsum(np.exp(log_weights))
    cumulative[-1] = 1.0
    return np.searchsorted(cumulative, (rng.random() + np.arange(count)) / count)
