"""The MUPF core: Euler angles, down-sampling, the distance model, pose recovery."""

from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.stats import multivariate_normal

from handover_drake.errors import UserInputError
from handover_drake.localization.config import MupfConfig
from handover_drake.localization.euler import (
    euler_zyz_to_matrix,
    matrix_to_euler_zyz,
    random_rotations,
    rotate_zyz,
)
from handover_drake.localization.model import (
    CORNERS,
    DistanceGrid,
    MeshDistanceModel,
    surface_samples,
)
from handover_drake.localization.mupf import (
    AXIS_PERMUTATIONS,
    MemoryUnscentedParticleFilter,
    SeenDepth,
    _cross,
    _gauss_newton_step,
    _inverse_symmetric_3x3,
    _log_gaussian,
    _log_gaussian_draws,
    downsample,
    isolated,
    log_proximity,
    split_finite,
    state_to_transform,
)
from handover_drake.localization.views import add_s, far_side_contacts, random_pose, render_view
from handover_drake.objects import load_object, registered_objects
from handover_drake.station.hands import HandConfig, behind_palm

DATA = Path(__file__).parent / "data"


def pose_errors(obj, X_est: np.ndarray, X_true: np.ndarray) -> tuple[float, float]:
    """(position error m, rotation error deg) of X_est against X_true up to the object's
    symmetry: the finite group, or for a solid of revolution the direction of its axis."""
    R = X_true[:3, :3].T @ X_est[:3, :3]
    position = float(np.linalg.norm(X_est[:3, 3] - X_true[:3, 3]))
    symmetry = obj.spec.symmetry
    if symmetry.continuous:
        axis = np.eye(3)[{"x": 0, "y": 1, "z": 2}[symmetry.axis]]
        cosine = axis @ R @ axis
        cosine = abs(cosine) if symmetry.flip else cosine
        return position, float(np.degrees(np.arccos(np.clip(cosine, -1, 1))))
    traces = np.einsum("kij,ij->k", obj.symmetry_rotations(), R)
    return position, float(np.degrees(np.arccos(np.clip((traces.max() - 1) / 2, -1, 1))))


class TestEuler:
    def test_round_trip(self):
        rotations = random_rotations(500, np.random.default_rng(0))
        back = euler_zyz_to_matrix(matrix_to_euler_zyz(rotations))
        np.testing.assert_allclose(back, rotations, atol=1e-9)

    def test_gimbal_lock(self):
        for theta in (0.0, np.pi):
            rotation = euler_zyz_to_matrix(np.array([0.7, theta, -0.2]))
            angles = matrix_to_euler_zyz(rotation)
            assert angles[2] == 0.0
            np.testing.assert_allclose(euler_zyz_to_matrix(angles), rotation, atol=1e-12)

    def test_random_rotations_are_rotations(self):
        rotations = random_rotations(100, np.random.default_rng(1))
        identity = np.broadcast_to(np.eye(3), rotations.shape)
        np.testing.assert_allclose(rotations @ rotations.transpose(0, 2, 1), identity, atol=1e-12)
        np.testing.assert_allclose(np.linalg.det(rotations), 1.0)


class TestDownsample:
    def test_picks_distinct_input_points(self):
        points = np.random.default_rng(0).uniform(size=(500, 3))
        chosen = downsample(points, 100, np.random.default_rng(1))
        assert chosen.shape == (100, 3)
        assert len(np.unique(chosen, axis=0)) == 100
        assert {tuple(p) for p in chosen} <= {tuple(p) for p in points}

    def test_fewer_points_than_requested_uses_all(self):
        points = np.random.default_rng(0).uniform(size=(12, 3))
        chosen = downsample(points, 100, np.random.default_rng(1))
        assert sorted(map(tuple, chosen)) == sorted(map(tuple, points))

    def test_seeded(self):
        points = np.random.default_rng(0).uniform(size=(300, 3))
        a = downsample(points, 50, np.random.default_rng(7))
        b = downsample(points, 50, np.random.default_rng(7))
        np.testing.assert_array_equal(a, b)


class TestSplitFinite:
    def test_drops_and_counts(self):
        points = np.ones((6, 3))
        points[1, 0] = np.nan
        points[4, 2] = np.inf
        finite, dropped = split_finite(points)
        assert dropped == 2
        np.testing.assert_array_equal(finite, np.ones((4, 3)))


class TestDistanceModel:
    def test_box_distances_and_closest_points(self):
        model = MeshDistanceModel(trimesh.creation.box(extents=(0.2, 0.1, 0.05)))
        points = np.array([[0.0, 0.0, 0.125], [0.3, 0.0, 0.0], [0.0, 0.0, 0.0]])
        np.testing.assert_allclose(model.distances(points), [0.1, 0.2, 0.025], atol=1e-6)
        np.testing.assert_allclose(
            model.closest_points(points[:2]), [[0, 0, 0.025], [0.1, 0, 0]], atol=1e-6
        )
        assert model.diameter == pytest.approx(np.linalg.norm([0.2, 0.1, 0.05]))

    def test_decimates_large_meshes(self):
        model = MeshDistanceModel(trimesh.creation.icosphere(subdivisions=4), max_faces=300)
        assert len(model.faces) <= 300
        assert model.distances(np.array([[0.0, 0.0, 2.0]]))[0] == pytest.approx(1.0, abs=0.02)


class TestDistanceGrid:
    """The grid's distances and closest points (localization.model.DistanceGrid) against the
    exact query, on a 0.2 x 0.1 x 0.05 m box centred at the origin, a 5 mm grid and a 22.5 mm
    margin: the faces lie between nodes, and so do the box's planes of symmetry."""

    HALF = np.array([0.1, 0.05, 0.025])
    SPACING = 0.005
    MARGIN = 0.0225
    BOUND = np.sqrt(3) / 2 * SPACING + 1e-6
    """The trilinear interpolant of a 1-Lipschitz function is within sqrt(3)/2 spacing of it;
    1e-6 m for the float32 values and queries."""

    @pytest.fixture
    def grid(self, tmp_path, monkeypatch):
        monkeypatch.setenv("HANDOVER_DRAKE_CACHE", str(tmp_path))
        model = MeshDistanceModel(trimesh.creation.box(extents=2 * self.HALF))
        return DistanceGrid(model, self.SPACING, self.MARGIN)

    def face(self, points: np.ndarray) -> np.ndarray:
        """The box's face (0-5) whose plane gives the signed distance at each point, -1 where
        no face alone does (beyond an edge or a corner, or two faces equally near)."""
        q = np.abs(points) - self.HALF
        axis = np.argmax(q, axis=-1)
        label = 2 * axis + (np.take_along_axis(points, axis[..., None], -1)[..., 0] > 0)
        top = np.sort(q, axis=-1)
        alone = np.where(top[..., 2] > 0, top[..., 1] < 0, top[..., 2] > top[..., 1])
        return np.where(alone, label, -1)

    def in_grid(self, count: int, seed: int) -> np.ndarray:
        """Points uniform over the box grown by 22 mm: inside and outside it, in the grid."""
        reach = self.HALF + 0.022
        return np.random.default_rng(seed).uniform(-reach, reach, size=(count, 3))

    def test_within_the_bound_everywhere(self, grid):
        points = self.in_grid(20000, 0)
        error = np.abs(grid.distances(points) - grid.model.distances(points))
        assert error.max() <= self.BOUND
        assert error.max() > 0.1 * self.SPACING  # edges and corners: not affine there
        signed, exact = grid.signed_distances(points), grid.model.signed_distances(points)
        assert np.all(np.abs(signed - exact) <= self.BOUND)
        clear = np.abs(exact) > self.BOUND
        inside = np.all(np.abs(points) < self.HALF, axis=1)
        np.testing.assert_array_equal(signed[clear] < 0, inside[clear])

    def test_exact_where_one_face_is_closest(self, grid):
        points = self.in_grid(20000, 1)
        cell = np.floor((points - grid.origin) / self.SPACING)
        corners = grid.origin + self.SPACING * (cell[:, None] + CORNERS)
        labels = self.face(corners)
        affine = (labels[:, 0] >= 0) & np.all(labels == labels[:, :1], axis=1)
        inside = np.all(np.abs(points) < self.HALF, axis=1)
        assert (affine & inside).sum() > 2000 and (affine & ~inside).sum() > 2000
        points, label = points[affine], labels[affine, 0]
        np.testing.assert_allclose(
            grid.distances(points), grid.model.distances(points), rtol=0, atol=1e-6)
        closest = points.copy()
        rows = np.arange(len(points))
        closest[rows, label // 2] = np.where(label % 2, 1, -1) * self.HALF[label // 2]
        np.testing.assert_allclose(grid.closest_points(points), closest, rtol=0, atol=1e-6)
        # Open3D's float32 closest points are themselves up to 6e-6 m off on this box.
        np.testing.assert_allclose(
            grid.closest_points(points), grid.model.closest_points(points), rtol=0, atol=1e-5)

    def test_the_exact_query_outside_the_grid(self, grid):
        direction = np.random.default_rng(2).normal(size=(500, 3))
        points = 0.3 * direction / np.linalg.norm(direction, axis=1, keepdims=True)
        np.testing.assert_array_equal(grid.distances(points), grid.model.distances(points))
        np.testing.assert_array_equal(
            grid.closest_points(points), grid.model.closest_points(points))
        assert np.isnan(grid.signed_distances(points)).all()

    def test_the_exact_query_near_the_medial_axis(self, grid):
        """Half-way between the two largest faces the gradient cancels: the closest point
        there is the exact query's, not the interpolant's (the mid-plane z = 0)."""
        points = np.array([[0.0013, 0.0007, 0.0], [-0.0421, 0.0, 0.0002]])
        np.testing.assert_allclose(
            grid.closest_points(points), grid.model.closest_points(points), rtol=0, atol=1e-6)

    def test_a_wider_spacing_above_the_node_budget(self, grid):
        coarse = DistanceGrid(grid.model, self.SPACING, self.MARGIN, max_nodes=4000)
        assert coarse.spacing > self.SPACING
        assert coarse.values.size == np.prod(coarse.shape) <= 4000
        points = self.in_grid(5000, 3)
        error = np.abs(coarse.distances(points) - grid.model.distances(points))
        assert error.max() <= np.sqrt(3) / 2 * coarse.spacing + 1e-6

    def test_built_once_per_mesh(self, grid, tmp_path, monkeypatch):
        def unexpected(points):
            raise AssertionError("the cached grid was computed again")

        monkeypatch.setattr(grid.model, "signed_distances", unexpected)
        again = DistanceGrid(grid.model, self.SPACING, self.MARGIN)
        np.testing.assert_array_equal(again.values, grid.values)
        assert len(list((tmp_path / "distance_grids").iterdir())) == 1

    def test_the_filter_uses_it_for_watertight_meshes(self, grid, tmp_path, monkeypatch):
        box = trimesh.creation.box(extents=2 * self.HALF)
        assert isinstance(MemoryUnscentedParticleFilter(
            MeshDistanceModel(box), MupfConfig(grid_spacing=self.SPACING))._steps, DistanceGrid)
        assert isinstance(MemoryUnscentedParticleFilter(
            MeshDistanceModel(box), MupfConfig(grid_spacing=None))._steps, MeshDistanceModel)
        open_box = trimesh.Trimesh(box.vertices, box.faces[2:])
        assert isinstance(MemoryUnscentedParticleFilter(
            MeshDistanceModel(open_box), MupfConfig(grid_spacing=self.SPACING))._steps,
            MeshDistanceModel)

    @pytest.mark.parametrize(
        "setting",
        [{"grid_spacing": 0.0}, {"grid_margin": -0.01}, {"refine_exact_iterations": -1}],
        ids=["spacing", "margin", "exact iterations"])
    def test_bad_settings(self, setting):
        with pytest.raises(UserInputError, match="localization.grid_spacing"):
            MupfConfig(**setting).validate()


@pytest.fixture(scope="module")
def filters():
    return {
        name: MemoryUnscentedParticleFilter(MeshDistanceModel(load_object(name).mesh))
        for name in registered_objects()
    }


class TestRecovery:
    @pytest.mark.parametrize("name", registered_objects())
    def test_clean_views_up_to_symmetry(self, name, filters):
        obj = load_object(name)
        for k in range(2):
            rng = np.random.default_rng(k)
            X_true = random_pose(rng)
            cloud = render_view(obj.mesh, X_true, rng, noise=0.0)
            estimate = filters[name].localize(cloud, np.random.default_rng(10 + k))
            position, angle = pose_errors(obj, estimate.X_CO, X_true)
            assert position < 0.003, (name, k, position)
            assert angle < 3.0, (name, k, angle)
            assert estimate.mean_distance < 0.001
            assert estimate.num_measurements == 100

    def test_same_seed_same_result(self, filters):
        obj = load_object("mustard_bottle")
        rng = np.random.default_rng(3)
        cloud = render_view(obj.mesh, random_pose(rng), rng)
        a = filters["mustard_bottle"].localize(cloud, np.random.default_rng(5))
        b = filters["mustard_bottle"].localize(cloud, np.random.default_rng(5))
        np.testing.assert_array_equal(a.X_CO, b.X_CO)
        assert a.log_likelihood == b.log_likelihood

    def test_few_points(self, filters):
        obj = load_object("sugar_box")
        rng = np.random.default_rng(4)
        X_true = random_pose(rng)
        cloud = render_view(obj.mesh, X_true, rng)[::40][:30]
        estimate = filters["sugar_box"].localize(cloud, np.random.default_rng(0))
        assert estimate.num_measurements == 30
        assert estimate.mean_distance < 0.005

    def test_empty_cloud_raises(self, filters):
        with pytest.raises(ValueError, match="at least one cloud point"):
            filters["sugar_box"].localize(np.zeros((0, 3)), np.random.default_rng(0))

    def test_add_s_is_zero_up_to_symmetry(self):
        obj = load_object("sugar_box")
        model = MeshDistanceModel(obj.mesh)
        samples = obj.mesh.sample(500, seed=0)
        X_true = random_pose(np.random.default_rng(0))
        X_turned = X_true.copy()
        X_turned[:3, :3] = X_true[:3, :3] @ obj.symmetry_rotations()[1]
        assert add_s(model, samples, X_turned, X_true) < 1e-6
        X_moved = X_true.copy()
        X_moved[:3, 3] += X_true[:3, 0] * 0.01
        assert add_s(model, samples, X_moved, X_true) > 0.002


def single_face_pose() -> np.ndarray:
    """The sugar box with its large face (normal -x) square to the camera: one face visible."""
    X_CO = np.eye(4)
    X_CO[:3, :3] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]
    X_CO[:3, 3] = [0.0, 0.0, 0.5]
    return X_CO


class TestTactileFusion:
    def test_contacts_count_as_measurements(self, filters):
        obj = load_object("sugar_box")
        rng = np.random.default_rng(0)
        X_true = single_face_pose()
        cloud = render_view(obj.mesh, X_true, rng)
        normals = obj.mesh.face_normals @ X_true[:3, :3].T
        assert np.sum(normals[:, 2] < -0.1) == 2  # the two triangles of one face
        contacts = far_side_contacts(obj.mesh, X_true, rng)
        estimate = filters["sugar_box"].localize(cloud, np.random.default_rng(1), contacts)
        assert estimate.num_measurements == 103
        position, angle = pose_errors(obj, estimate.X_CO, X_true)
        assert position < 0.005
        assert angle < 5.0

    def test_proximity_likelihood(self, filters):
        mupf = filters["sugar_box"]
        state = np.zeros(6)
        point = np.array([[0.019 + 0.001, 0.0, 0.0]])  # 1 mm off the +x face
        gaussian = -0.5 * (1.0 + np.log(2 * np.pi * 1e-6))  # the paper's Eq. 7, the default
        assert mupf.log_likelihood(state, point, np.array([1e-6])) == pytest.approx(
            gaussian, rel=1e-4)
        c = MupfConfig.robust()
        robust = MemoryUnscentedParticleFilter(
            MeshDistanceModel(load_object("sugar_box").mesh), c)
        expected = np.logaddexp(gaussian + np.log1p(-c.outlier_share),
                                np.log(c.outlier_share / c.outlier_range))
        assert robust.log_likelihood(state, point, np.array([1e-6])) == pytest.approx(
            expected, rel=1e-4)
        far = point + [0.009, 0.0, 0.0]  # 10 mm off: a sharp contact noise punishes it more
        assert mupf.log_likelihood(state, far, np.array([1e-6])) < mupf.log_likelihood(
            state, far, np.array([1e-4])
        )


@pytest.fixture(scope="module")
def mupf():
    return MemoryUnscentedParticleFilter(MeshDistanceModel(load_object("mustard_bottle").mesh))


class TestFreeSpace:
    """The hand's free space (station.hands.behind_palm) in the refinement and its choice."""

    def test_cloud_biased_into_the_palm(self, mupf, held_bottle):
        scene = held_bottle(bias=0.006)
        samples = surface_samples(scene.obj.mesh)
        for seed in range(2):
            vision = mupf.localize(scene.cloud_H1, np.random.default_rng(seed))
            assert scene.penetration(vision.X_CO, samples) > 0.004
            fused = mupf.localize(
                scene.cloud_H1, np.random.default_rng(seed), hand_C=scene.free_space
            )
            assert scene.penetration(fused.X_CO, samples) < 0.0005
            position, angle = pose_errors(scene.obj, fused.X_CO, scene.X_H1O)
            assert position < 0.0015
            assert angle < 2.0

    def test_no_effect_on_a_pose_out_of_the_free_space(self, mupf, held_bottle):
        scene = held_bottle(bias=0.0)
        vision = mupf.localize(scene.cloud_H1, np.random.default_rng(0))
        fused = mupf.localize(scene.cloud_H1, np.random.default_rng(0), hand_C=scene.free_space)
        # The bottle stands on the palm: the two estimates differ by a touch of the face, and
        # by the spin about its axis that the view leaves nearly free.
        np.testing.assert_allclose(fused.X_CO[:3, 3], vision.X_CO[:3, 3], atol=3e-4)
        assert fused.X_CO[:3, 2] @ vision.X_CO[:3, 2] > np.cos(np.radians(0.5))

    @pytest.mark.parametrize(
        "setting", [{"hand_noise": 0.0}, {"hand_samples": 0}], ids=["noise", "samples"]
    )
    def test_bad_settings(self, setting):
        mesh = load_object("sugar_box").mesh
        with pytest.raises(UserInputError, match="localization.hand_noise"):
            MemoryUnscentedParticleFilter(MeshDistanceModel(mesh), MupfConfig(**setting))


class TestRefinementStarts:
    """The refinement from the best distinct particles (MupfConfig.refine_candidates)."""

    # A campaign trial's cloud in H1 (the mustard bottle held from below by the left hand,
    # realistic noise, seed 333692299, the localizer's rng seed) and the true X_H1O.
    CLOUD = DATA / "mustard_bottle_bottom_333692299.cloud_H1.npy"
    X_H1O = np.array([
        [0.999037, -0.043163, -0.007916, -0.000758],
        [-0.041616, -0.989118, 0.141119, 0.003023],
        [-0.013921, -0.140654, -0.989961, -0.111773],
        [0.0, 0.0, 0.0, 1.0],
    ])

    def localize(self, config: MupfConfig) -> tuple[float, float]:
        """(ADD-S, mean distance) in m of the trial's estimate under config."""
        obj = load_object("mustard_bottle")
        model = MeshDistanceModel(obj.mesh)
        found = MemoryUnscentedParticleFilter(model, config).localize(
            np.load(self.CLOUD), np.random.default_rng(333692299),
            hand_C=behind_palm(HandConfig(), "left", obj.diameter),
        )
        return add_s(model, surface_samples(obj.mesh), found.X_CO, self.X_H1O), (
            found.mean_distance)

    def test_the_default_two_starts_find_it(self):
        assert MupfConfig().refine_candidates == 2
        error, mean_distance = self.localize(MupfConfig())
        assert error < 0.0025
        assert mean_distance < 0.0035


class TestOutliers:
    """The outlier mixture of the proximity likelihood, the refinement's weights and the
    isolation gate before the down-sampling."""

    def test_inlier_probability(self):
        distance = np.array([0.0, 0.003, 0.006, 0.015])
        log_value, inlier = log_proximity(distance, 0.0015**2, 0.1, 0.05)
        # Even at 2 sigma nearly an inlier, past 4 sigma nearly an outlier.
        assert inlier[0] > 0.99 and 0.9 < inlier[1] < 0.95
        assert 0.03 < inlier[2] < 0.05
        assert inlier[3] < 1e-19
        # A point far off costs a pose no more than the outlier floor log(share / range).
        assert log_value[3] == pytest.approx(np.log(0.1 / 0.05), rel=1e-9)
        np.testing.assert_array_equal(log_proximity(distance, 1e-6, 0.0, 0.05)[1], 1.0)

    def test_isolated_points(self):
        rng = np.random.default_rng(0)
        grid = np.stack(np.meshgrid(*[np.arange(0, 0.06, 0.002)] * 2), -1).reshape(-1, 2)
        surface = np.c_[grid, np.zeros(len(grid))]
        stray = rng.uniform([0, 0, 0.01], [0.06, 0.06, 0.03], size=(20, 3))
        mask = isolated(np.vstack([surface, stray]), 8, 3.0)
        assert not mask[: len(surface)].any()
        assert mask[len(surface):].all()

    def test_fingertip_points_in_front_of_a_box(self):
        """Two fingertip-sized patches of the view repeated 12 mm towards the camera (6 % of
        the cloud, as dense as the surface): counted at full weight (no mixture, no isolation
        gate, a Gaussian refinement) they pull the box about 1 mm off; the robust settings,
        and the defaults' robust refinement alone, keep it within 0.5 mm."""
        mesh = trimesh.creation.box([0.12, 0.08, 0.03])
        model = MeshDistanceModel(mesh)
        samples = surface_samples(mesh)
        rng = np.random.default_rng(0)
        X_true = random_pose(rng)
        view = render_view(mesh, X_true, rng, noise=0.001)
        centres = view[rng.choice(len(view), 2, replace=False)]
        patches = np.vstack([view[np.linalg.norm(view - c, axis=1) < 0.012] for c in centres])
        fingers = patches * (1.0 - 0.012 / np.linalg.norm(patches, axis=1, keepdims=True))
        cloud = np.vstack([view, fingers])
        assert 0.05 < len(fingers) / len(cloud) < 0.07
        errors = [
            add_s(model, samples, found.X_CO, X_true)
            for config in (MupfConfig.robust(), MupfConfig(), MupfConfig(refine_outlier_share=0.0))
            for found in [
                MemoryUnscentedParticleFilter(model, config).localize(
                    cloud, np.random.default_rng(0)
                )
            ]
        ]
        assert errors[0] < 0.0005
        assert errors[1] < 0.0005
        assert errors[2] > 0.0009


class TestLookFastPaths:
    """The look's fast paths (issue 24) give what the direct computations give."""

    @staticmethod
    def slow_downsample(points: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
        """Farthest-point sampling on distances, one new array per point (the old code)."""
        chosen = [int(rng.integers(len(points)))]
        nearest = np.linalg.norm(points - points[chosen[0]], axis=1)
        for _ in range(1, count):
            chosen.append(int(np.argmax(nearest)))
            nearest = np.minimum(nearest, np.linalg.norm(points - points[chosen[-1]], axis=1))
        return points[chosen]

    def test_downsample_picks_what_distances_pick(self):
        points = np.random.default_rng(3).normal(size=(2000, 3))
        np.testing.assert_array_equal(
            downsample(points, 100, np.random.default_rng(4)),
            self.slow_downsample(points, 100, np.random.default_rng(4)),
        )

    def test_log_gaussian_by_forward_substitution(self):
        rng = np.random.default_rng(9)
        factors = rng.normal(size=(4, 6, 6))
        covariances = factors @ np.swapaxes(factors, 1, 2) + 0.1 * np.eye(6)
        deltas = rng.normal(size=(3, 4, 6))
        expected = [[multivariate_normal(np.zeros(6), c).logpdf(d)
                     for d, c in zip(row, covariances, strict=True)] for row in deltas]
        np.testing.assert_allclose(
            _log_gaussian(deltas, np.linalg.cholesky(covariances)), expected, rtol=1e-12)

    def test_cross_and_batched_transforms(self):
        a, b = np.random.default_rng(5).normal(size=(2, 7, 11, 3))
        np.testing.assert_allclose(_cross(a, b), np.cross(a, b), rtol=0, atol=1e-15)
        states = np.random.default_rng(6).normal(size=(5, 6))
        np.testing.assert_array_equal(
            state_to_transform(states), np.stack([state_to_transform(s) for s in states]))

    def test_free_space_rows_step_as_all_samples_do(self, mupf, held_bottle):
        """Only the samples inside the hand go into the Gauss-Newton step: the same step (and
        likelihood) as with every sample at weight 0 outside, on 24 refinement starts."""
        scene = held_bottle(bias=0.006)
        rng = np.random.default_rng(8)
        starts = np.repeat(scene.X_H1O[None], len(AXIS_PERMUTATIONS), axis=0)
        starts[:, :3, :3] = starts[:, :3, :3] @ AXIS_PERMUTATIONS
        starts[:, :3, 3] += rng.normal(scale=0.01, size=(len(starts), 3))
        hand = scene.free_space
        samples = mupf._samples_O @ np.swapaxes(starts[:, :3, :3], 1, 2) + starts[:, None, :3, 3]
        flat = samples.reshape(-1, 3)
        depth = np.minimum(hand.signed_distance(flat), 0.0)
        inside = depth < 0
        normals = np.zeros_like(flat)
        gradient = hand.gradient(flat[inside])
        normals[inside] = gradient / np.linalg.norm(gradient, axis=1, keepdims=True)
        full = (samples, normals.reshape(samples.shape),
                (flat - depth[:, None] * normals).reshape(samples.shape),
                (inside / mupf.config.hand_noise).reshape(samples.shape[:2]))
        touching = full[3].any(axis=1)
        assert 2 <= touching.sum() < len(starts)
        starts, full = starts[touching], tuple(a[touching] for a in full)
        rows = mupf._free_space(starts, hand)
        assert rows[0].shape[1] < samples.shape[1] / 2
        np.testing.assert_allclose(_gauss_newton_step(starts, *rows),
                                   _gauss_newton_step(starts, *full), rtol=0, atol=1e-12)
        def log_likelihood(r):
            return -0.5 * (r[3] * ((r[0] - r[2]) ** 2).sum(-1)).sum(-1)
        np.testing.assert_allclose(log_likelihood(rows), log_likelihood(full), rtol=1e-12)

    def test_planar_rotations_are_the_matrices(self):
        rng = np.random.default_rng(10)
        angles, vectors = rng.uniform(-4, 4, (3, 50)), rng.normal(size=(3, 50))
        rotations = euler_zyz_to_matrix(angles.T)
        cos, sin = np.cos(angles), np.sin(angles)
        np.testing.assert_allclose(rotate_zyz(cos, sin, vectors),
                                   np.einsum("kij,jk->ik", rotations, vectors), atol=1e-15)
        np.testing.assert_allclose(rotate_zyz(cos, sin, vectors, inverse=True),
                                   np.einsum("kji,jk->ik", rotations, vectors), atol=1e-15)

    def test_inverse_and_density_of_draws(self):
        rng = np.random.default_rng(11)
        factors = rng.normal(size=(40, 3, 5))
        matrices = factors @ np.swapaxes(factors, 1, 2) + 1e-3 * np.eye(3)
        np.testing.assert_allclose(_inverse_symmetric_3x3(matrices), np.linalg.inv(matrices),
                                   rtol=1e-9, atol=0)
        factors = rng.normal(size=(40, 6, 8))
        roots = np.linalg.cholesky(factors @ np.swapaxes(factors, 1, 2))
        noise = rng.normal(size=(40, 6))
        np.testing.assert_allclose(_log_gaussian_draws(noise, roots),
                                   _log_gaussian((roots @ noise[..., None])[..., 0], roots),
                                   rtol=1e-12)

    def test_the_choice_poses_few_and_picks_the_argmax(self, monkeypatch):
        """The refinement's choice picks what the line-of-sight term on every candidate picks,
        posing the samples of only some of them (the term is at most 0)."""
        box = trimesh.creation.box([0.1, 0.06, 0.04])
        mupf = MemoryUnscentedParticleFilter(MeshDistanceModel(box))
        rng = np.random.default_rng(12)
        X_CO = random_pose(rng)
        cloud = render_view(box, X_CO, rng)
        seen = SeenDepth(cloud, np.zeros(3))
        true = np.r_[X_CO[:3, 3], matrix_to_euler_zyz(X_CO[:3, :3])]
        candidates = true + rng.normal(scale=[0.01] * 3 + [0.3] * 3, size=(40, 6))
        variances = np.full(len(cloud), mupf.config.measurement_noise)
        distance, hand = mupf._evidence(candidates, cloud, None)
        posed = []
        in_front = SeenDepth.in_front
        monkeypatch.setattr(
            SeenDepth, "in_front", lambda self, p: posed.append(len(p)) or in_front(self, p))
        by_fit, best = mupf._choose(candidates, distance, hand, variances, seen, {})
        score, scale = mupf._choice_score(distance, variances)
        transforms = state_to_transform(candidates)
        ahead = in_front(seen, mupf._samples_O @ np.swapaxes(transforms[:, :3, :3], 1, 2)
                         + transforms[:, None, :3, 3])
        c = mupf.config
        cost = log_proximity(np.maximum(ahead - 3 * scale, 0.0), scale**2,
                             c.refine_outlier_share, c.outlier_range)[0]
        cost -= log_proximity(np.zeros(1), scale**2, c.refine_outlier_share, c.outlier_range)[0]
        sight = cost.sum(-1) * len(cloud) / ahead.shape[1]
        assert (by_fit, best) == (np.argmax(score), np.argmax(score + sight))
        assert sum(posed) < len(candidates) / 2
