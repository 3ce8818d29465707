"""HandShapes' culled signed distances against the straightforward formula (issue 24)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handover_drake.perception.config import HandRegistrationConfig
from handover_drake.perception.filters import kinematic_hand_filter
from handover_drake.perception.registration import huber_step, register_hand
from handover_drake.perception.synthetic import TOY_HAND_GRASP, hand_and_box_scene, toy_hand
from handover_drake.station.hand_shapes import HandShapes
from handover_drake.station.hands import HandConfig, behind_palm

TOLERANCE = 1e-12
"""How far (m) the culled distances may be from the plain formula's."""


def plain_distance(shapes: HandShapes, points: np.ndarray) -> np.ndarray:
    """Every point to every part, exactly, then the least: the formula without any cull."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    least = np.full(len(points), np.inf)
    for X, h in zip(shapes.box_poses, shapes.box_half_extents, strict=True):
        q = np.abs((points - X[:3, 3]) @ X[:3, :3]) - h
        least = np.minimum(least, np.linalg.norm(np.maximum(q, 0.0), axis=1)
                           + np.minimum(q.max(axis=1), 0.0))
    for a, b, r in zip(shapes.capsule_starts, shapes.capsule_ends, shapes.capsule_radii,
                       strict=True):
        length2 = (b - a) @ (b - a)
        t = np.clip((points - a) @ (b - a) / (length2 if length2 > 0 else 1.0), 0.0, 1.0)
        least = np.minimum(least, np.linalg.norm(points - a - t[:, None] * (b - a), axis=1) - r)
    for c, r in zip(shapes.sphere_centers, shapes.sphere_radii, strict=True):
        least = np.minimum(least, np.linalg.norm(points - c, axis=1) - r)
    return least


def plain_gradient(shapes: HandShapes, points: np.ndarray, step: float = 1e-4) -> np.ndarray:
    steps = step * np.eye(3)
    return np.column_stack([
        (plain_distance(shapes, points + s) - plain_distance(shapes, points - s)) / (2 * step)
        for s in steps])


def random_shapes(rng: np.random.Generator) -> HandShapes:
    """Three rotated boxes, five capsules (one degenerate) and three spheres, overlapping,
    about 1 m from the origin (a frame that is not the hand's)."""
    poses = np.tile(np.eye(4), (3, 1, 1))
    poses[:, :3, :3] = Rotation.random(3, random_state=rng).as_matrix()
    poses[:, :3, 3] = rng.uniform(-0.05, 0.05, (3, 3)) + 1.0
    starts = rng.uniform(-0.05, 0.05, (5, 3)) + 1.0
    ends = starts + rng.uniform(-0.03, 0.03, (5, 3))
    ends[0] = starts[0]
    return HandShapes(
        box_poses=poses, box_half_extents=rng.uniform(0.002, 0.04, (3, 3)),
        capsule_starts=starts, capsule_ends=ends, capsule_radii=rng.uniform(0.003, 0.01, 5),
        sphere_centers=rng.uniform(-0.05, 0.05, (3, 3)) + 1.0,
        sphere_radii=rng.uniform(0.003, 0.01, 3))


def points_about_every_part(shapes: HandShapes, rng: np.random.Generator) -> np.ndarray:
    """Points inside, within 1 mm of the surface of, and far (to 1 m) from every part."""
    centres = np.concatenate([shapes.box_poses[:, :3, 3],
                              0.5 * (shapes.capsule_starts + shapes.capsule_ends),
                              shapes.sphere_centers])
    directions = rng.normal(size=(len(centres), 300, 3))
    directions /= np.linalg.norm(directions, axis=2, keepdims=True)
    radii = np.concatenate([rng.uniform(0.0, 0.04, (len(centres), 150)),
                            np.exp(rng.uniform(np.log(0.04), 0.0, (len(centres), 150)))], axis=1)
    around = (centres[:, None] + radii[..., None] * directions).reshape(-1, 3)
    # onto the union's surface along the gradient, then up to 1 mm off it either way
    near = around[:1500] - (plain_distance(shapes, around[:1500])
                            + rng.uniform(-0.001, 0.001, 1500))[:, None] * \
        plain_gradient(shapes, around[:1500])
    return np.concatenate([around, near])


def plain_register(points: np.ndarray, shapes: HandShapes,
                   config: HandRegistrationConfig) -> tuple[np.ndarray, int]:
    """The registration's (shift, inliers) as first written: plain distances, and each fit
    from each start on its own, one after the other."""
    def fit(points, t, bands, max_points):
        fitted = points[np.abs(plain_distance(shapes, points + t)) < bands[0]]
        fitted = fitted[:: max(1, -(-len(fitted) // max_points))]
        for band in bands:
            for _ in range(config.iterations):
                moved = fitted + t
                distance = plain_distance(shapes, moved)
                near = np.abs(distance) < band
                if near.sum() < 3:
                    break
                t = t - huber_step(plain_gradient(shapes, moved[near]), distance[near],
                                   config.huber, config.damping)
        return t, int((np.abs(plain_distance(shapes, points + t)) < config.bands[-1]).sum())

    def rank(fit):
        return np.linalg.norm(fit[0]) <= config.max_shift, fit[1]

    points = points[np.abs(plain_distance(shapes, points)) < config.bands[0] + config.max_shift]
    axis = config.bands[0] * np.arange(-config.start_reach, config.start_reach + 1)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    sample = points[:: max(1, -(-len(points) // config.screen_sample))]
    chosen: list[np.ndarray] = []
    for t, _ in sorted((fit(sample, t, config.bands[: config.screen_bands],
                            config.screen_points) for t in grid), key=rank, reverse=True):
        if len(chosen) < config.refine and all(
                np.linalg.norm(t - u) > config.bands[-1] for u in chosen):
            chosen.append(t)
    return max((fit(points, t, config.bands[config.screen_bands - 1:], config.max_points)
                for t in chosen), key=rank)


@pytest.fixture(scope="module")
def case() -> tuple[HandShapes, np.ndarray]:
    rng = np.random.default_rng(seed=24)
    shapes = random_shapes(rng)
    return shapes, points_about_every_part(shapes, rng)


class TestCulledSignedDistance:
    def test_a_cap_at_zero_leaves_out_the_points_outside_the_bounds(self):
        shapes = HandShapes.union([
            behind_palm(HandConfig(), "left", 0.2),
            HandShapes(frame="H", capsule_starts=[[0.05, 0.0, 0.0]],
                       capsule_ends=[[0.08, 0.02, 0.01]], capsule_radii=[0.006],
                       sphere_centers=[[-0.06, 0.01, 0.03]], sphere_radii=[0.007]),
        ])
        points = np.random.default_rng(7).uniform(-0.12, 0.22, size=(20000, 3))
        bounds = shapes.bounds
        expected = np.minimum(shapes.signed_distance(points), 0.0)
        assert (expected < 0).sum() > 300
        outside = ~((points >= bounds[0]) & (points <= bounds[1])).all(axis=1)
        assert outside.sum() > 1000 and not (expected[outside] < 0).any()
        np.testing.assert_array_equal(shapes.signed_distance(points, cap=0.0), expected)
        lower, upper = HandShapes().bounds
        assert (lower == np.inf).all() and (upper == -np.inf).all()

    def test_the_points_span_inside_near_and_far(self, case):
        shapes, points = case
        distance = plain_distance(shapes, points)
        assert (distance < -0.002).sum() > 300
        assert (np.abs(distance) < 0.001).sum() > 1000
        assert (distance > 0.2).sum() > 300

    def test_same_distances_as_the_plain_formula(self, case):
        shapes, points = case
        np.testing.assert_allclose(shapes.signed_distance(points), plain_distance(shapes, points),
                                   rtol=0.0, atol=TOLERANCE)

    @pytest.mark.parametrize("cap", [-0.005, 0.0, 0.002, 0.015, 0.3])
    def test_a_cap_gives_the_capped_plain_distance(self, case, cap):
        shapes, points = case
        np.testing.assert_allclose(shapes.signed_distance(points, cap=cap),
                                   np.minimum(plain_distance(shapes, points), cap),
                                   rtol=0.0, atol=TOLERANCE)

    def test_same_gradients_as_the_plain_central_differences(self, case):
        """The probes' culls are chosen at the point: the distances at points 0.1 mm off it
        are the plain ones too (differences of 1e-12 m distances over 2e-4 m)."""
        shapes, points = case
        np.testing.assert_allclose(shapes.gradient(points), plain_gradient(shapes, points),
                                   rtol=0.0, atol=TOLERANCE / 1e-4)

    def test_each_kind_alone_and_none(self):
        rng = np.random.default_rng(seed=5)
        shapes = random_shapes(rng)
        points = points_about_every_part(shapes, rng)
        for kind in (dict(box_poses=shapes.box_poses, box_half_extents=shapes.box_half_extents),
                     dict(capsule_starts=shapes.capsule_starts, capsule_ends=shapes.capsule_ends,
                          capsule_radii=shapes.capsule_radii),
                     dict(sphere_centers=shapes.sphere_centers, sphere_radii=shapes.sphere_radii)):
            alone = HandShapes(**kind)
            np.testing.assert_allclose(alone.signed_distance(points),
                                       plain_distance(alone, points), rtol=0.0, atol=TOLERANCE)
        assert HandShapes().signed_distance(points[:2], cap=0.01).tolist() == [0.01, 0.01]

    def test_a_single_part_is_measured_directly(self, case):
        shapes, points = case
        palm = HandShapes(box_poses=shapes.box_poses[:1],
                          box_half_extents=shapes.box_half_extents[:1])
        np.testing.assert_allclose(palm.signed_distance(points, cap=0.004),
                                   np.minimum(plain_distance(palm, points), 0.004),
                                   rtol=0.0, atol=TOLERANCE)
        np.testing.assert_allclose(palm.gradient(points), plain_gradient(palm, points),
                                   rtol=0.0, atol=TOLERANCE / 1e-4)

    def test_a_nan_point_stays_nan(self, case):
        shapes, _ = case
        distance = shapes.signed_distance(np.array([[np.nan, 1.0, 1.0], [1.0, 1.0, 1.0]]))
        assert np.isnan(distance[0]) and np.isfinite(distance[1])


class TestSameFitAsThePlainFormula:
    def test_the_registration_is_the_plain_formula_s(self):
        """The toy hand holding a box, 1.5 mm noise, moved 2 cm (beyond the first band, so
        the screening's grid decides): the same shift and inliers as the plain fits."""
        rng = np.random.default_rng(seed=3)
        scene = hand_and_box_scene(rng=rng, gap=0.004)
        points = scene.points + rng.normal(0.0, 0.0015, scene.points.shape) \
            - np.array([0.012, -0.009, 0.013])
        shapes, config = toy_hand(TOY_HAND_GRASP), HandRegistrationConfig()
        fast = register_hand(points, shapes, config)
        shift, inliers = plain_register(points, shapes, config)
        assert fast.ok and fast.inliers == inliers
        np.testing.assert_allclose(fast.shift, shift, rtol=0.0, atol=TOLERANCE)

    def test_the_kinematic_filter_is_the_plain_formula_s(self, case):
        shapes, points = case
        for margin in (0.0, 0.005, 0.02):
            kept = kinematic_hand_filter(points, shapes, margin)
            assert kept.tolist() == (plain_distance(shapes, points) > margin).tolist()
