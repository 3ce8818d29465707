"""The refinement's wrong modes: the line-of-sight term of its choice and the slide starts."""

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from handover_drake.errors import UserInputError
from handover_drake.localization.config import MupfConfig
from handover_drake.localization.model import MeshDistanceModel, surface_samples
from handover_drake.localization.mupf import (
    MAX_SEEN_BINS,
    MemoryUnscentedParticleFilter,
    SeenDepth,
)
from handover_drake.localization.views import (
    add,
    add_residual_points,
    hide_patches,
    random_pose,
    render_view,
)


class TestSeenDepth:
    """The least seen range per bin of the view's tangent plane."""

    @pytest.fixture
    def seen(self) -> SeenDepth:
        # A wall 0.5 m ahead, sampled 2 mm apart, with a 2 cm hole at its centre.
        grid = np.stack(np.meshgrid(*[np.arange(-0.05, 0.05, 0.002)] * 2), -1).reshape(-1, 2)
        grid = grid[np.linalg.norm(grid, axis=1) > 0.02]
        return SeenDepth(np.c_[grid, np.full(len(grid), 0.5)], np.zeros(3))

    def test_in_front_behind_and_unseen(self, seen):
        points = np.array([
            [0.03, 0.03, 0.45],  # 5 cm in front of the wall
            [0.03, 0.03, 0.55],  # behind it: hidden, no evidence against
            [0.0, 0.0, 0.45],  # in front of the hole: nothing was seen there
            [0.2, 0.0, 0.45],  # beside the view
            [0.03, 0.03, -0.45],  # behind the camera
        ])
        ahead = seen.in_front(points)
        # The wall's range at (0.03, 0.03) less the point's and twice a bin (2 x 2 mm) there.
        expected = np.linalg.norm([0.03, 0.03, 0.5]) - np.linalg.norm(points[0]) * (
            1 + 2 * seen.bin
        )
        assert seen.bin == pytest.approx(2 * 0.002 / 0.5, rel=0.01)
        assert ahead[0] == pytest.approx(expected, abs=0.002)
        np.testing.assert_array_equal(ahead[1:], 0.0)

    @pytest.mark.parametrize(
        "viewpoint",
        [[0.0, 0.0, 0.5], [0.0, 0.0, -0.4], [0.0, 0.0, np.nan], [0.0, 0.0]],
        ids=["among the points", "between two walls", "NaN", "two numbers"],
    )
    def test_a_viewpoint_that_cannot_have_seen_the_points(self, viewpoint):
        # Walls at z = 0.5 m and (half as wide) at z = -0.5 m: from z = -0.4 m the rays to
        # the far wall point against those to the near one; at 0.5 m, every way.
        grid = np.stack(np.meshgrid(*[np.arange(-0.05, 0.05, 0.002)] * 2), -1).reshape(-1, 2)
        wall = np.c_[grid, np.full(len(grid), 0.5)]
        walls = np.vstack([wall, wall[: len(wall) // 2] * [1.0, 1.0, -1.0]])
        with pytest.raises(ValueError, match="the viewpoint must"):
            SeenDepth(walls if viewpoint[-1] == -0.4 else wall, viewpoint)

    def test_repeated_points_bound_the_grid(self):
        rng = np.random.default_rng(0)
        points = np.repeat(rng.uniform([-0.05, -0.05, 0.45], [0.05, 0.05, 0.55], (50, 3)), 5, 0)
        seen = SeenDepth(points, np.zeros(3))
        assert max(seen.least.shape) <= MAX_SEEN_BINS + 1
        assert np.isfinite(seen.least).sum() == 50

    def test_the_wall_itself_is_not_in_front(self, seen):
        rng = np.random.default_rng(0)
        on = np.c_[rng.uniform(0.025, 0.045, (200, 2)), np.full(200, 0.5)]
        np.testing.assert_array_equal(seen.in_front(on), 0.0)


def open_cup(sections: int, handle: bool = False) -> trimesh.Trimesh:
    """A cup (r 4 cm, h 9 cm, 5 mm wall, closed bottom; `sections` around), with a square
    handle of three bars on its +x side or without, centred on its bounding box."""
    wall = trimesh.creation.annulus(r_min=0.035, r_max=0.04, height=0.09, sections=sections)
    bottom = trimesh.creation.cylinder(
        0.0349, 0.006, sections=sections,
        transform=trimesh.transformations.translation_matrix([0, 0, -0.042]),
    )
    parts = [wall, bottom]
    if handle:
        box, move = trimesh.creation.box, trimesh.transformations.translation_matrix
        parts += [box([0.022, 0.012, 0.008], move([0.051, 0, z])) for z in (-0.026, 0.026)]
        parts += [box([0.008, 0.012, 0.044], move([0.058, 0, 0]))]
    cup = trimesh.util.concatenate(parts)
    cup.apply_translation(-cup.bounds.mean(axis=0))
    return cup


class TestLineOfSight:
    """A cup whose opening is tilted 45 degrees towards the camera: the view shows its inside,
    and the cup upside down fits the points as well (its inside surface is where the seen
    points are), but would have hidden them behind its bottom."""

    @pytest.mark.parametrize("seed", [0, 2])
    def test_the_view_tells_the_cup_upright(self, seed):
        cup = open_cup(32)
        mupf = MemoryUnscentedParticleFilter(MeshDistanceModel(cup))
        rng = np.random.default_rng(seed)
        angle = rng.uniform(0, 2 * np.pi)
        tilt = Rotation.from_rotvec(np.radians(45) * np.array([np.cos(angle), np.sin(angle), 0]))
        X_CO = np.eye(4)
        X_CO[:3, :3] = (tilt * Rotation.from_rotvec([np.pi, 0, 0])).as_matrix()
        X_CO[:3, 3] = [0, 0, 0.5]
        cloud = render_view(cup, X_CO, rng, noise=0.0015)
        vision = mupf.localize(cloud, np.random.default_rng(0)).X_CO
        sighted = mupf.localize(cloud, np.random.default_rng(0), viewpoint_C=np.zeros(3)).X_CO
        # By the distances alone, upside down; with the camera's position, upright.
        assert vision[:3, 2] @ X_CO[:3, 2] < -0.99
        assert sighted[:3, 2] @ X_CO[:3, 2] > 0.99
        assert np.linalg.norm(sighted[:3, 3] - X_CO[:3, 3]) < 0.004


class TestSlideStarts:
    """The refined pose moved by +-refine_slide along its axes and refined again: a mug with
    a handle, three fingertip patches hidden and 3 % residual hand points, whose first
    round of starts all end on a minimum several millimetres off along the view."""

    @pytest.mark.parametrize("seed", [14, 22])
    def test_the_slides_leave_the_minimum(self, seed):
        mug = open_cup(40, handle=True)
        model = MeshDistanceModel(mug)
        samples = surface_samples(mug)
        rng = np.random.default_rng(seed)
        X_CO = random_pose(rng)
        view = hide_patches(render_view(mug, X_CO, rng, noise=0.0005), rng)
        cloud = add_residual_points(view, 0.03, rng)
        errors = [
            add(samples, MemoryUnscentedParticleFilter(model, config).localize(
                cloud, np.random.default_rng(0), viewpoint_C=np.zeros(3)
            ).X_CO, X_CO)
            for config in (MupfConfig(), MupfConfig(refine_slide=0.0))
        ]
        assert errors[0] < 0.0015
        assert errors[1] > 0.005

    @pytest.mark.parametrize(
        "setting",
        [
            {"refine_outlier_share": 1.0},
            {"refine_outlier_share": -0.1},
            {"refine_slide": -0.001},
            {"choice_noise_floor": 0.0},
        ],
        ids=["share 1", "negative share", "negative slide", "no floor"],
    )
    def test_bad_settings(self, setting):
        with pytest.raises(UserInputError, match="localization.refine_outlier_share"):
            MemoryUnscentedParticleFilter(MeshDistanceModel(open_cup(8)), MupfConfig(**setting))
