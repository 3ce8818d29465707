"""Nearest blob, acquisition and the filtering stage (paper Sec. 3.2) on synthetic clouds."""

import functools

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed

from handover_drake.errors import UserInputError
from handover_drake.perception.acquisition import acquire
from handover_drake.perception.blob import NOISE, blob_labels, nearest_blob, voxel_of_points
from handover_drake.perception.cloud_filter import filter_cloud, injected_error
from handover_drake.perception.config import (
    AcquisitionConfig,
    CloudFilterConfig,
    CoarseBox,
    CoarseFilterConfig,
    KinematicFilterConfig,
)
from handover_drake.perception.results import CloudResult
from handover_drake.perception.synthetic import HAND, hand_and_box_scene
from handover_drake.station.hand_shapes import HandShapes

X_WC = np.array([[0.0, 0.0, 1.0, 0.1], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.2], [0, 0, 0, 1]])
X_CH1 = np.array(
    [[1.0, 0.0, 0.0, 0.02], [0.0, 0.0, -1.0, -0.05], [0.0, 1.0, 0.0, 0.4], [0, 0, 0, 1]]
)


@functools.cache
def scene():
    """The hand touching (4 mm gap, below the blob radius) the box it holds."""
    return hand_and_box_scene(rng=np.random.default_rng(seed=0), gap=0.004)


def in_camera(points_H1: np.ndarray) -> np.ndarray:
    return points_H1 @ X_CH1[:3, :3].T + X_CH1[:3, 3]


def grid(centre: tuple[float, float, float], side: int, spacing: float) -> np.ndarray:
    u = (np.arange(side) - side / 2) * spacing
    x, y = np.meshgrid(u, u)
    return np.column_stack([x.ravel(), y.ravel(), np.zeros(side * side)]) + centre


def scene_result() -> CloudResult:
    s = scene()
    return CloudResult(ok=True, reason="", frame="H1", points=s.points, colors=s.colors)


class TestVoxelOfPoints:
    """The packed voxel numbering (issue 24's faster acquisition) is np.unique's by rows."""

    def test_same_numbering_as_unique_rows(self):
        points = np.random.default_rng(0).normal(scale=0.3, size=(20000, 3)) - [0.5, 0.0, 2.0]
        expected = np.unique(np.floor(points / 0.004).astype(np.int64), axis=0,
                             return_inverse=True)[1].reshape(-1)
        np.testing.assert_array_equal(voxel_of_points(points, 0.004), expected)

    def test_too_many_voxels_is_an_error(self):
        with pytest.raises(ValueError, match="too many to number"):
            voxel_of_points(np.array([[0.0, 0.0, 0.0], [1e4, 1e4, 1e4]]), 1e-3)


class TestBlob:
    config = AcquisitionConfig(voxel_size=0.004, cluster_radius=0.01, min_cluster_points=20)

    def test_separated_patches_are_separate_blobs(self):
        points = np.concatenate([grid((0, 0, 0.5), 10, 0.003), grid((0, 0, 0.6), 10, 0.003)])
        labels = blob_labels(points=points, config=self.config)
        assert len(set(labels[:100])) == len(set(labels[100:])) == 1
        assert labels[0] != labels[100]

    def test_small_blobs_are_noise(self):
        points = np.concatenate([grid((0, 0, 0.5), 10, 0.003), grid((0, 0, 0.3), 4, 0.003)])
        labels = blob_labels(points=points, config=self.config)
        np.testing.assert_array_equal(labels[100:], np.full(16, NOISE))
        assert np.all(labels[:100] != NOISE)

    def test_nearest_to_the_camera_or_to_a_reference(self):
        points = np.concatenate([grid((0, 0, 0.5), 10, 0.003), grid((0, 0, 0.6), 10, 0.003)])
        mask = nearest_blob(points=points, config=self.config)
        np.testing.assert_array_equal(mask, np.arange(200) < 100)
        mask = nearest_blob(points=points, config=self.config, reference=np.array([0, 0, 1.0]))
        np.testing.assert_array_equal(mask, np.arange(200) >= 100)

    def test_only_noise_gives_no_blob(self):
        mask = nearest_blob(points=grid((0, 0, 0.5), 3, 0.003), config=self.config)
        np.testing.assert_array_equal(mask, np.zeros(9, dtype=bool))
        assert nearest_blob(points=np.zeros((0, 3)), config=self.config).shape == (0,)


class TestAcquire:
    config = AcquisitionConfig()

    def camera_cloud(self, extra: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = scene()
        wall = grid((0.0, 0.0, 1.0), 60, 0.005)
        invalid = np.array([[np.nan] * 3, [np.inf] * 3, [0.0, 0.0, 0.01], [0.0, 0.0, 3.0]])
        points = np.concatenate([in_camera(s.points), wall, invalid, extra])
        colors = np.concatenate([s.colors, np.full((len(points) - len(s.colors), 3), 90)])
        return points, colors.astype(np.uint8)

    def test_nearest_blob_in_the_first_hand_frame(self):
        points, colors = self.camera_cloud(extra=np.zeros((0, 3)))
        result = acquire(points, colors, X_WC=X_WC, X_WH1=X_WC @ X_CH1, config=self.config)
        assert result.ok and result.reason == "" and result.frame == "H1"
        np.testing.assert_allclose(result.points, scene().points, atol=1e-12)
        np.testing.assert_array_equal(result.colors, scene().colors)
        assert result.counts == {"valid": len(points) - 4, "blob": len(scene().points)}

    def test_indices_are_the_camera_rows(self):
        # Two invalid rows ahead of the cloud: every point keeps its row in the input.
        points, colors = self.camera_cloud(extra=np.zeros((0, 3)))
        points = np.concatenate([np.full((2, 3), np.nan), points])
        colors = np.concatenate([np.zeros((2, 3), np.uint8), colors])
        result = acquire(points, colors, X_WC=X_WC, X_WH1=X_WC @ X_CH1, config=self.config)
        np.testing.assert_array_equal(result.indices, 2 + np.arange(len(scene().points)))
        kept = result.subset(np.arange(len(result)) % 3 == 0)
        np.testing.assert_array_equal(kept.indices, result.indices[::3])

    def test_small_nearest_blob_is_refused_with_the_reason(self):
        near = grid((0.0, 0.0, 0.2), 10, 0.003)
        points, colors = self.camera_cloud(extra=near)
        result = acquire(points, colors, X_WC=X_WC, X_WH1=X_WC @ X_CH1, config=self.config)
        assert not result.ok
        assert result.reason == (
            "nearest blob has 100 points, fewer than min_blob_points = 1750; "
            "try another acquisition pose"
        )
        assert result.frame == "C" and len(result) == 100

    def test_nothing_valid(self):
        points = np.array([[np.nan] * 3, [0.0, 0.0, 9.0]])
        result = acquire(
            points, np.zeros((2, 3)), X_WC=np.eye(4), X_WH1=np.eye(4), config=self.config
        )
        assert not result.ok
        assert result.reason == "no valid point within [0.05, 1.5] m of the camera"
        assert result.counts == {"valid": 0}


class TestFilterCloud:
    everything = CoarseFilterConfig(right=CoarseBox(lower=[-1.0] * 3, upper=[1.0] * 3))

    def test_kinematic_removes_exactly_the_hand(self):
        # The box lies 4 mm above the palm: a 3 mm margin keeps all of it.
        kinematic = KinematicFilterConfig(margin=0.003)
        config = CloudFilterConfig(method="kinematic", coarse=self.everything, kinematic=kinematic)
        s = scene()
        result = filter_cloud(scene_result(), config, first_hand="right", shapes=s.hand)
        assert result.ok and result.reason == ""
        np.testing.assert_array_equal(result.points, s.points[s.labels != HAND])
        n = len(s.points)
        assert result.counts == {"input": n, "coarse": n, "hand": int(np.sum(s.labels != HAND))}

    def test_coarse_box_counts(self):
        half = CoarseFilterConfig(right=CoarseBox(lower=[-1.0, -1.0, 0.0], upper=[1.0] * 3))
        config = CloudFilterConfig(method="color", coarse=half)
        result = filter_cloud(scene_result(), config, first_hand="right")
        assert result.counts["coarse"] == int(np.sum(scene().points[:, 2] >= 0.0))
        assert np.all(result.points[:, 2] >= 0.0)

    def test_too_few_points_is_a_failure_with_the_points(self):
        config = CloudFilterConfig(method="color", coarse=self.everything, min_points=10**6)
        result = filter_cloud(scene_result(), config, first_hand="right")
        assert not result.ok and len(result) == result.counts["hand"] > 0
        assert result.reason.endswith("color hand filters, fewer than min_points = 1000000")

    def test_empty_cloud_is_a_failure(self):
        empty = CloudResult(ok=True, reason="", frame="H1")
        result = filter_cloud(empty, CloudFilterConfig(), first_hand="left")
        assert not result.ok and result.counts == {"input": 0, "coarse": 0, "hand": 0}

    def test_acquisition_failure_is_passed_on(self):
        failed = CloudResult(ok=False, reason="nearest blob has 3 points", counts={"valid": 3})
        result = filter_cloud(failed, CloudFilterConfig(), first_hand="right")
        assert not result.ok and result.reason == "acquisition failed: nearest blob has 3 points"
        assert result.counts == {"valid": 3}

    def test_kinematic_needs_shapes_in_the_cloud_frame(self):
        config = CloudFilterConfig(method="kinematic")
        result = filter_cloud(scene_result(), config, first_hand="right", shapes=None)
        assert result.reason == "kinematic filter needs hand shapes in frame H1, got None"
        world = HandShapes(frame="W")
        result = filter_cloud(scene_result(), config, first_hand="right", shapes=world)
        assert not result.ok and result.reason.endswith("got W")

    def test_injected_error_is_seeded_and_degrades(self):
        kinematic = KinematicFilterConfig(error_translation=0.02, error_seed=7)
        np.testing.assert_array_equal(injected_error(kinematic), injected_error(kinematic))
        assert np.linalg.norm(injected_error(kinematic)[:3, 3]) == pytest.approx(0.02)
        counts = []
        for error in (KinematicFilterConfig(), kinematic):
            config = CloudFilterConfig(method="kinematic", coarse=self.everything, kinematic=error)
            result = filter_cloud(scene_result(), config, first_hand="right", shapes=scene().hand)
            counts.append(result.counts["hand"])
        assert counts[1] > counts[0]


class TestConfig:
    def test_yaml_overrides_keep_the_other_defaults(self):
        config = yaml_load_typed(
            schema=CloudFilterConfig,
            data="""
            method: kinematic
            coarse:
              right: {lower: [-0.1, -0.1, -0.1], upper: [0.1, 0.1, 0.1]}
            saturation: {mu: 30.0}
            kinematic: {margin: 0.01, error_rotation: 0.05}
            """,
        )
        assert config.method == "kinematic" and config.min_points == 100
        assert config.coarse.right.upper == [0.1, 0.1, 0.1]
        assert config.coarse.left == CoarseFilterConfig().left
        assert (config.saturation.r, config.saturation.min_neighbours) == (0.032, 20)
        assert config.saturation.mu == 30.0
        assert config.kinematic == KinematicFilterConfig(margin=0.01, error_rotation=0.05)
        config.validate()

    def test_acquisition_yaml(self):
        config = yaml_load_typed(schema=AcquisitionConfig, data="min_blob_points: 500")
        assert config == AcquisitionConfig(min_blob_points=500)

    @pytest.mark.parametrize(
        ("config", "message"),
        [
            (CloudFilterConfig(method="depth"), "cloud_filter.method 'depth': unknown"),
            (CloudFilterConfig(min_points=0), "cloud_filter.min_points = 0: must be > 0"),
            (AcquisitionConfig(max_range=0.01), "acquisition.max_range = 0.01: must exceed"),
            (KinematicFilterConfig(margin=-1.0), "kinematic.margin = -1.0: must be >= 0"),
        ],
    )
    def test_bad_values_are_user_errors(self, config, message):
        with pytest.raises(UserInputError, match=message):
            config.validate()
