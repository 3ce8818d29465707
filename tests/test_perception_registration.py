"""The hand registration: the calibration error read off the first hand's own geometry."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handover_drake.apps.cloud import registration_case
from handover_drake.errors import UserInputError
from handover_drake.experiments.campaign import REALISTIC_SCENARIO
from handover_drake.perception.registration import (
    HandRegistrationConfig,
    register_cloud,
    register_hand,
)
from handover_drake.perception.results import CloudResult
from handover_drake.perception.synthetic import (
    HAND,
    HAND_RGB,
    OBJECT_RGB,
    TOY_HAND_GRASP,
    hand_and_box_scene,
    sample_surface,
    toy_hand,
)
from handover_drake.scenario import NoiseConfig, load_scenario

WIDE = HandRegistrationConfig(start_reach=3, max_shift=0.08)
"""The icub profile's reach (experiments/icub.scenario.yaml)."""

OFFSET = np.array([0.006, -0.004, 0.007])
"""How far the simulated calibration error moves the cloud off the hand (m)."""


def shifted_scene():
    """The toy hand holding a box 4 mm above its palm, every point moved by -OFFSET."""
    scene = hand_and_box_scene(rng=np.random.default_rng(seed=0), gap=0.004)
    return scene, scene.points - OFFSET


class TestRegisterHand:
    def test_recovers_the_offset_despite_the_held_box(self):
        scene, points = shifted_scene()
        fit = register_hand(points, scene.hand, HandRegistrationConfig())
        assert fit.ok, fit.reason
        assert np.linalg.norm(fit.shift - OFFSET) < 3e-4
        assert fit.inliers >= HandRegistrationConfig().min_points

    def test_an_offset_beyond_the_first_band_is_recovered(self):
        """25.6 mm, beyond the 15 mm first band: one fit from 0 stopped 15 mm off; the fits
        from the start grid reach it."""
        scene = hand_and_box_scene(rng=np.random.default_rng(seed=0), gap=0.004)
        offset = np.array([0.020, -0.012, 0.010])
        fit = register_hand(scene.points - offset, scene.hand, HandRegistrationConfig())
        assert fit.ok, fit.reason
        assert np.linalg.norm(fit.shift - offset) < 3e-4

    def test_too_few_hand_points_leave_the_cloud(self):
        scene, points = shifted_scene()
        config = HandRegistrationConfig(min_points=10**6)
        fit = register_hand(points, scene.hand, config)
        assert not fit.ok
        np.testing.assert_array_equal(fit.shift, np.zeros(3))
        assert "fewer than registration.min_points = 1000000" in fit.reason

    def test_a_shift_beyond_max_shift_is_refused(self):
        scene, points = shifted_scene()
        fit = register_hand(points, scene.hand, HandRegistrationConfig(max_shift=0.005))
        assert not fit.ok
        np.testing.assert_array_equal(fit.shift, np.zeros(3))
        assert "more than registration.max_shift = 5 mm" in fit.reason


class TestRegisterCloud:
    def test_every_point_moves_by_the_shift(self):
        scene, points = shifted_scene()
        cloud = CloudResult(ok=True, reason="", frame="H1", points=points, colors=scene.colors)
        registered = register_cloud(cloud, scene.hand, HandRegistrationConfig())
        np.testing.assert_allclose(registered.points, points + registered.hand_shift)
        assert registered.registration_note == ""
        assert registered.counts["registration"] >= HandRegistrationConfig().min_points
        np.testing.assert_array_equal(registered.indices, cloud.indices)

    def test_only_grey_points_are_fitted(self):
        """A red copy of the hand's points 8 mm off pulls the fit of every point, not that of
        the grey ones (max_saturation 25: the red's saturation is 107)."""
        scene, points = shifted_scene()
        hand = scene.labels == HAND
        red = np.tile(np.array(OBJECT_RGB, dtype=np.uint8), (hand.sum(), 1))
        cloud = CloudResult(
            ok=True, reason="", frame="H1",
            points=np.concatenate([points, points[hand] + np.array([0.0, 0.0, 0.008])]),
            colors=np.concatenate([scene.colors, red]))
        grey = register_cloud(cloud, scene.hand, HandRegistrationConfig())
        assert np.linalg.norm(grey.hand_shift - OFFSET) < 3e-4
        every = register_cloud(cloud, scene.hand, HandRegistrationConfig(max_saturation=170.0))
        assert np.linalg.norm(every.hand_shift - OFFSET) > 1e-3

    def test_disabled_or_failed_clouds_pass_unchanged(self):
        scene, points = shifted_scene()
        cloud = CloudResult(ok=True, reason="", frame="H1", points=points, colors=scene.colors)
        off = HandRegistrationConfig(enabled=False)
        assert register_cloud(cloud, scene.hand, off) is cloud
        failed = CloudResult(reason="no blob")
        assert register_cloud(failed, scene.hand, HandRegistrationConfig()) is failed

    @pytest.mark.parametrize(("field", "value"), [
        ("bands", []), ("bands", [0.01, 0.0]), ("iterations", 0), ("max_shift", -1.0),
        ("max_saturation", 0.0), ("start_reach", 0), ("screen_bands", 0), ("screen_bands", 5),
        ("screen_points", 0), ("screen_sample", 0), ("refine", 0),
    ])
    def test_bad_config_names_the_field(self, field, value):
        config = dataclasses.replace(HandRegistrationConfig(), **{field: value})
        with pytest.raises(UserInputError, match=f"registration.{field}"):
            config.validate()


def rigid_error() -> np.ndarray:
    """A rigid calibration error of the cloud (4x4): 5 deg about a tilted axis through a
    point 0.35 m ahead of the hand (the camera's), then 40 mm."""
    R = Rotation.from_rotvec(np.radians(5.0) * np.array([1.0, 1.0, 0.5]) / 1.5).as_matrix()
    c = np.array([0.0, -0.1, 0.35])
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, c - R @ c + np.array([0.03, -0.02, 0.02])
    return X


class TestRegisterCloudRigid:
    """A centimetre calibration error with a rotation (the icub profile's): the rotation
    fit puts the hand back and the object's points with it."""

    @staticmethod
    def registered(rotation: bool) -> tuple[np.ndarray, np.ndarray, CloudResult]:
        hand = toy_hand(TOY_HAND_GRASP)
        truth = sample_surface(hand, 0.005, np.random.default_rng(3))
        X_E = rigid_error()
        points = truth @ X_E[:3, :3].T + X_E[:3, 3]
        cloud = CloudResult(ok=True, reason="", frame="H1", points=points,
                            colors=np.tile(np.array(HAND_RGB, dtype=np.uint8), (len(points), 1)))
        config = dataclasses.replace(WIDE, rotation=rotation)
        return truth, points, register_cloud(cloud, hand, config)

    def test_the_points_return_to_the_hand(self):
        truth, points, registered = self.registered(rotation=True)
        assert registered.registration_note == ""
        np.testing.assert_allclose(
            registered.points, points @ registered.hand_rotation.T + registered.hand_shift)
        assert np.max(np.linalg.norm(registered.points - truth, axis=1)) < 0.001
        angle = np.degrees(Rotation.from_matrix(registered.hand_rotation).magnitude())
        assert abs(angle - 5.0) < 0.3

    def test_a_point_10_cm_from_the_hand_returns_too(self):
        """Where the held object's points are: the inverse error applied to them."""
        _, _, registered = self.registered(rotation=True)
        X_E = rigid_error()
        p = np.array([0.0, 0.0, 0.1])
        seen = X_E[:3, :3] @ p + X_E[:3, 3]
        back = registered.hand_rotation @ seen + registered.hand_shift
        assert np.linalg.norm(back - p) < 0.0015

    def test_a_translation_alone_leaves_the_lever_arm(self):
        truth, _, registered = self.registered(rotation=False)
        np.testing.assert_array_equal(registered.hand_rotation, np.eye(3))
        assert np.max(np.linalg.norm(registered.points - truth, axis=1)) > 0.003


class TestOnStation:
    @staticmethod
    def residual(seed: int, gaze: bool, translation_std: float, rotation_std: float) -> float:
        """How far (m) the registration's shift is from where the drawn calibration error
        moved the first hand's origin, the sugar box held, the head at home or gazing."""
        scenario = load_scenario(object="sugar_box", seed=seed)
        scenario.noise = NoiseConfig(calibration_translation_std=translation_std,
                                     calibration_rotation_std=rotation_std)
        case = registration_case(scenario, gaze)
        registered = register_cloud(case.cloud, case.shapes, scenario.perception.registration)
        assert registered.registration_note == ""
        assert np.linalg.norm(case.seen_at) > 0.005  # the error is worth correcting
        return float(np.linalg.norm(case.seen_at - registered.hand_shift))

    def test_the_shift_undoes_the_camera_calibration_error(self):
        """With a camera-to-arm calibration error only, the cloud's hand lands on the
        kinematic hand: the shift is where the error moved the hand's origin, to 1 mm."""
        assert self.residual(seed=4, gaze=False, translation_std=0.005,
                             rotation_std=0.0087) < 0.001

    @pytest.mark.parametrize("seed", [17, 26])
    def test_no_alias_at_the_gaze_posture(self, seed):
        """The realistic calibration error of these draws, the head gazing: ranking the
        grid's shifts by their points near the surfaces before any fit left the fit 33 mm
        off (the +x alias, one finger's pitch); the screening fits do not."""
        realistic = load_scenario(REALISTIC_SCENARIO).noise
        assert self.residual(
            seed=seed, gaze=True, translation_std=realistic.calibration_translation_std,
            rotation_std=realistic.calibration_rotation_std) < 0.002
