"""The filters of paper Sec. 3.2 on synthetic clouds with known answers."""

import functools

import numpy as np
import pytest

from handover_drake.errors import UserInputError
from handover_drake.perception.color import saturation
from handover_drake.perception.config import (
    CoarseBox,
    CoarseFilterConfig,
    SaturationFilterConfig,
)
from handover_drake.perception.filters import (
    coarse_box_filter,
    kinematic_hand_filter,
    neighbourhood_mean,
    saturation_hand_filter,
    voxel_neighbourhood_mean,
)
from handover_drake.perception.synthetic import (
    BAND,
    HAND,
    OBJECT,
    TOY_HAND_GRASP,
    hand_and_box_scene,
    toy_hand,
)
from handover_drake.station.hand_shapes import (
    HandShapes,
    perturb_hand_shapes,
    random_rigid_error,
)


@functools.cache
def scene():
    return hand_and_box_scene(rng=np.random.default_rng(seed=0))


def grey(n: int) -> np.ndarray:
    return np.full((n, 3), 128, dtype=np.uint8)


class TestCoarseBoxFilter:
    box = CoarseBox(lower=[-1.0, -2.0, 0.0], upper=[1.0, 2.0, 0.5])

    def test_bounds_are_inclusive(self):
        points = np.array([[-1.0, -2.0, 0.0], [1.0, 2.0, 0.5], [0.0, 0.0, 0.25]])
        np.testing.assert_array_equal(coarse_box_filter(points_H=points, box=self.box), [1, 1, 1])

    def test_just_outside_each_face_is_dropped(self):
        lower, upper = np.array(self.box.lower), np.array(self.box.upper)
        points = []
        for axis in range(3):
            below, above = lower.copy(), upper.copy()
            below[axis] = np.nextafter(lower[axis], -np.inf)
            above[axis] = np.nextafter(upper[axis], np.inf)
            points += [below, above]
        keep = coarse_box_filter(points_H=np.array(points), box=self.box)
        np.testing.assert_array_equal(keep, np.zeros(6, dtype=bool))

    def test_default_boxes_are_the_originals(self):
        config = CoarseFilterConfig()
        assert config.box("right").lower == [-0.03, -0.28, 0.0]
        assert config.box("right").upper == [0.15, 0.08, 0.25]
        assert config.box("left").lower == [-0.10, -0.25, -0.25]
        assert config.box("left").upper == [0.15, 0.15, 0.02]

    def test_unknown_hand_is_user_error(self):
        with pytest.raises(UserInputError, match="first hand 'middle'"):
            CoarseFilterConfig().box("middle")

    def test_reversed_box_is_user_error(self):
        with pytest.raises(UserInputError, match="coarse.right: lower"):
            CoarseFilterConfig(right=CoarseBox(lower=[1, 0, 0], upper=[0, 1, 1])).validate()


class TestSaturation:
    def test_known_values(self):
        colors = np.array([[255, 0, 0], [10, 10, 10], [130, 100, 100], [0, 30, 60]], np.uint8)
        np.testing.assert_allclose(saturation(colors), [170.0, 0.0, 20.0, 40.0])

    def test_no_uint8_wraparound(self):
        colors = np.array([[0, 255, 255]], dtype=np.uint8)
        np.testing.assert_allclose(saturation(colors), [170.0])


class TestNeighbourhoodMean:
    def test_matches_brute_force(self):
        rng = np.random.default_rng(seed=1)
        points = rng.uniform(0.0, 0.1, size=(300, 3))
        values = rng.uniform(0.0, 100.0, size=300)
        counts, means = neighbourhood_mean(points=points, values=values, r=0.02)
        within = np.linalg.norm(points[:, None] - points[None], axis=2) <= 0.02
        np.testing.assert_array_equal(counts, within.sum(axis=1))
        np.testing.assert_allclose(means, (within * values).sum(axis=1) / within.sum(axis=1))

    def test_radius_is_inclusive_and_counts_the_point_itself(self):
        points = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0 + 1e-9, 0.0, 0.0]])
        counts, means = neighbourhood_mean(points=points, values=np.array([0.0, 3.0, 6.0]), r=0.5)
        np.testing.assert_array_equal(counts, [2, 2, 1])
        np.testing.assert_allclose(means, [1.5, 1.5, 6.0])

    def test_empty_cloud(self):
        counts, means = neighbourhood_mean(points=np.zeros((0, 3)), values=np.zeros(0), r=0.1)
        assert counts.shape == (0,) and means.shape == (0,)


class TestVoxelNeighbourhoodMean:
    def test_one_point_per_voxel_is_the_exact_search(self):
        rng = np.random.default_rng(seed=1)
        points = rng.uniform(0.0, 0.1, size=(300, 3))
        values = rng.uniform(0.0, 100.0, size=300)
        exact = neighbourhood_mean(points=points, values=values, r=0.02)
        voxel = voxel_neighbourhood_mean(points=points, values=values, r=0.02, voxel_size=1e-6)
        np.testing.assert_array_equal(voxel[0], exact[0])
        np.testing.assert_allclose(voxel[1], exact[1])

    def test_a_voxel_counts_all_its_points_at_their_centroid(self):
        # Voxels of 1 cm: 3 points, centroid x = 0.006 (values 0, 3, 6); 1 point at x = 0.026.
        points = np.array([[0.004, 0, 0], [0.005, 0, 0], [0.006, 0, 0], [0.025, 0, 0]]) + 0.001
        values = np.array([0.0, 3.0, 6.0, 10.0])
        counts, means = voxel_neighbourhood_mean(points, values, r=0.0199, voxel_size=0.01)
        np.testing.assert_array_equal(counts, [3, 3, 3, 1])
        np.testing.assert_allclose(means, [3.0, 3.0, 3.0, 10.0])
        counts, means = voxel_neighbourhood_mean(points, values, r=0.021, voxel_size=0.01)
        np.testing.assert_array_equal(counts, [4, 4, 4, 4])
        np.testing.assert_allclose(means, [4.75] * 4)

    def test_empty_cloud(self):
        counts, means = voxel_neighbourhood_mean(np.zeros((0, 3)), np.zeros(0), 0.1, 0.004)
        assert counts.shape == (0,) and means.shape == (0,)


class TestSaturationHandFilter:
    config = SaturationFilterConfig(r=0.032, min_neighbours=20, mu=25.0)

    @staticmethod
    def tight_cluster(n: int, centre: float) -> np.ndarray:
        return np.column_stack([np.linspace(centre, centre + 0.01, n), np.zeros(n), np.zeros(n)])

    def test_defaults(self):
        assert SaturationFilterConfig() == self.config
        assert self.config.voxel_size == 0.004

    def test_voxel_grid_agrees_with_the_exact_search_on_the_scene(self):
        s = scene()
        exact = SaturationFilterConfig(voxel_size=0.0)
        keep_exact = saturation_hand_filter(points=s.points, colors=s.colors, config=exact)
        keep = saturation_hand_filter(points=s.points, colors=s.colors, config=self.config)
        assert (keep == keep_exact).mean() > 0.99

    def test_threshold_is_strict(self):
        # Half the points at S = 20, half at S = 30: every neighbourhood mean is exactly 25.
        points = self.tight_cluster(n=40, centre=0.0)
        colors = np.array([[130, 100, 100], [145, 100, 100]] * 20, dtype=np.uint8)
        keep = saturation_hand_filter(points=points, colors=colors, config=self.config)
        np.testing.assert_array_equal(keep, np.zeros(40, dtype=bool))
        lower = SaturationFilterConfig(r=0.032, min_neighbours=20, mu=24.99)
        keep = saturation_hand_filter(points=points, colors=colors, config=lower)
        np.testing.assert_array_equal(keep, np.ones(40, dtype=bool))

    def test_neighbour_count_includes_the_point(self):
        # A cluster of 20 points (each has 19 others + itself) passes, one of 19 does not.
        points = np.concatenate([self.tight_cluster(20, 0.0), self.tight_cluster(19, 1.0)])
        colors = np.tile(np.array([[255, 0, 0]], dtype=np.uint8), (39, 1))
        keep = saturation_hand_filter(points=points, colors=colors, config=self.config)
        np.testing.assert_array_equal(keep, [True] * 20 + [False] * 19)

    def test_grey_hand_dropped_red_object_kept(self):
        points = np.concatenate([self.tight_cluster(30, 0.0), self.tight_cluster(30, 1.0)])
        colors = np.concatenate([grey(30), np.tile([[200, 40, 40]], (30, 1)).astype(np.uint8)])
        keep = saturation_hand_filter(points=points, colors=colors, config=self.config)
        np.testing.assert_array_equal(keep, [False] * 30 + [True] * 30)

    def test_grey_object_parts_are_lost(self):
        s = scene()
        keep = saturation_hand_filter(points=s.points, colors=s.colors, config=self.config)
        assert keep[s.labels == OBJECT].all()
        assert keep[s.labels == HAND].mean() < 0.15
        assert keep[s.labels == BAND].mean() < 0.3


class TestHandShapes:
    def test_box_signed_distance(self):
        X = np.eye(4)
        X[:3, 3] = [1.0, 0.0, 0.0]
        X[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # 90 deg about z
        shapes = HandShapes(box_poses=X[None], box_half_extents=np.array([[0.2, 0.1, 0.1]]))
        points = np.array([[1.0, 0.0, 0.0], [1.0, 0.5, 0.0], [1.3, 0.0, 0.0], [1.2, 0.3, 0.1]])
        np.testing.assert_allclose(
            shapes.signed_distance(points), [-0.1, 0.3, 0.2, np.hypot(0.1, 0.1)], atol=1e-12
        )

    def test_capsule_and_sphere_signed_distance(self):
        shapes = HandShapes(
            capsule_starts=np.array([[0.0, 0.0, 0.0]]),
            capsule_ends=np.array([[1.0, 0.0, 0.0]]),
            capsule_radii=np.array([0.1]),
            sphere_centers=np.array([[5.0, 0.0, 0.0]]),
            sphere_radii=np.array([0.5]),
        )
        points = np.array([[0.5, 0.3, 0.0], [-0.4, 0.0, 0.0], [0.5, 0.0, 0.0], [6.0, 0.0, 0.0]])
        np.testing.assert_allclose(shapes.signed_distance(points), [0.2, 0.3, -0.1, 0.5])

    def test_degenerate_capsule_is_a_sphere(self):
        shapes = HandShapes(
            capsule_starts=np.zeros((1, 3)), capsule_ends=np.zeros((1, 3)), capsule_radii=[0.1]
        )
        np.testing.assert_allclose(shapes.signed_distance(np.array([[0.0, 0.3, 0.4]])), [0.4])

    def test_no_shape_is_infinitely_far(self):
        assert HandShapes().signed_distance(np.zeros((2, 3))).tolist() == [np.inf, np.inf]

    def test_gradient_is_the_outward_normal_of_the_nearest_face(self):
        shapes = HandShapes(box_poses=np.eye(4)[None], box_half_extents=[[0.2, 0.1, 0.05]])
        points = np.array([[0.0, 0.0, 0.04], [0.0, -0.09, 0.0], [0.5, 0.0, 0.0]])
        np.testing.assert_allclose(
            shapes.gradient(points), [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]],
            atol=1e-9,
        )

    def test_penetration_is_the_deepest_point_inside(self):
        shapes = HandShapes(box_poses=np.eye(4)[None], box_half_extents=[[0.2, 0.1, 0.05]])
        points = np.array([[0.0, 0.0, 0.04], [0.0, 0.0, 0.02], [0.5, 0.0, 0.0]])
        assert shapes.penetration(points) == pytest.approx(0.03)
        assert shapes.penetration(points[2:]) == 0.0

    def test_transformed_moves_distances_with_the_points(self):
        rng = np.random.default_rng(seed=2)
        X_AF = random_rigid_error(translation=0.3, rotation=1.0, rng=rng)
        hand = toy_hand(TOY_HAND_GRASP)
        points_F = rng.uniform(-0.1, 0.1, size=(200, 3))
        points_A = points_F @ X_AF[:3, :3].T + X_AF[:3, 3]
        np.testing.assert_allclose(
            hand.transformed(X_AF, frame="A").signed_distance(points_A),
            hand.signed_distance(points_F),
            atol=1e-12,
        )

    def test_union(self):
        hand = toy_hand(TOY_HAND_GRASP)
        both = HandShapes.union([hand, hand])
        assert len(both) == 2 * len(hand) == 2 * (1 + 6 + 3)
        assert both.frame == "H1"
        with pytest.raises(ValueError, match="different frames"):
            HandShapes.union([hand, HandShapes(frame="W")])


class TestKinematicHandFilter:
    def test_margin_is_inclusive(self):
        shapes = HandShapes(sphere_centers=np.zeros((1, 3)), sphere_radii=np.array([0.5]))
        points = np.array([[0.75, 0.0, 0.0], [np.nextafter(0.75, 1.0), 0.0, 0.0]])
        keep = kinematic_hand_filter(points=points, shapes=shapes, margin=0.25)
        np.testing.assert_array_equal(keep, [False, True])

    def test_keeps_grey_object_parts_the_color_filter_drops(self):
        s = scene()
        keep = kinematic_hand_filter(points=s.points, shapes=s.hand, margin=0.005)
        np.testing.assert_array_equal(keep, s.labels != HAND)
        colour = saturation_hand_filter(s.points, s.colors, SaturationFilterConfig())
        assert keep[s.labels == BAND].sum() > 3 * colour[s.labels == BAND].sum()


class TestInjectedKinematicError:
    margin = 0.005

    def removal(self, shapes: HandShapes) -> tuple[float, float]:
        """(fraction of hand points removed, fraction of object points kept)."""
        s = scene()
        keep = kinematic_hand_filter(points=s.points, shapes=shapes, margin=self.margin)
        return float(np.mean(~keep[s.labels == HAND])), float(np.mean(keep[s.labels != HAND]))

    def test_error_magnitudes_are_exact_and_seeded(self):
        error = random_rigid_error(translation=0.01, rotation=0.2, rng=np.random.default_rng(3))
        assert np.linalg.norm(error[:3, 3]) == pytest.approx(0.01)
        assert np.arccos((np.trace(error[:3, :3]) - 1) / 2) == pytest.approx(0.2)
        again = random_rigid_error(translation=0.01, rotation=0.2, rng=np.random.default_rng(3))
        np.testing.assert_array_equal(error, again)

    def test_translation_within_margin_is_tolerated(self):
        # Signed distance is 1-Lipschitz: a shift of at most the margin still removes the hand.
        for seed in range(3):
            moved = perturb_hand_shapes(
                scene().hand, translation=self.margin, rotation=0.0, rng=np.random.default_rng(seed)
            )
            assert self.removal(moved) == (1.0, 1.0)

    def test_pose_error_sweep_degrades_gracefully(self):
        sweep = [
            self.removal(perturb_hand_shapes(scene().hand, t, 0.0, np.random.default_rng(4)))
            for t in (0.0, 0.005, 0.01, 0.02, 0.04)
        ]
        removed, kept = np.array(sweep).T
        assert removed[0] == removed[1] == kept[0] == kept[1] == 1.0
        assert np.all(np.diff(removed) <= 0) and removed[-1] < 0.5
        assert np.all(kept > 0.5)

    def test_joint_angle_error_sweep(self):
        # The tendon elasticity of the paper, as joint offsets of +-delta on every finger joint.
        signs = np.random.default_rng(5).choice([-1.0, 1.0], size=TOY_HAND_GRASP.shape)
        sweep = [
            self.removal(toy_hand(TOY_HAND_GRASP + np.radians(delta) * signs))
            for delta in (0.0, 2.0, 10.0, 30.0)
        ]
        removed, kept = np.array(sweep).T
        assert removed[0] == removed[1] == kept[0] == kept[1] == 1.0
        assert np.all(np.diff(removed[1:]) < 0) and 0.5 < removed[-1] < 0.95
