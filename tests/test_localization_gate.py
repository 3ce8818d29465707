"""The likelihood gate: a limit relative to the cloud's own noise, on stereo-like views."""

import math

import numpy as np
import pytest

from handover_drake.errors import UserInputError
from handover_drake.handover.config import PerceptionGate
from handover_drake.localization.gate import cloud_noise, judge
from handover_drake.localization.model import MeshDistanceModel, surface_samples
from handover_drake.localization.mupf import MemoryUnscentedParticleFilter
from handover_drake.localization.views import add_s, random_pose, render_stereo_view
from handover_drake.objects import load_object
from handover_drake.scenario import load_scenario

ABSOLUTE = 0.006
"""The gate's absolute limit (m), PerceptionGate.max_mean_distance's default."""
RATIO = 2.0
"""PerceptionGate.noise_ratio's default."""
ICUB = "handover_drake/experiments/icub.scenario.yaml"


def plane_view(sigma: float, width: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """Points (width^2, 3) of the plane z = 0.4 + 0.3 x seen from the origin on a square
    grid of rays, each moved along its ray by N(0, sigma^2), and their pixels."""
    rng = np.random.default_rng(5)
    u, v = np.meshgrid(*2 * [np.linspace(-0.1, 0.1, width)])
    directions = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], axis=1)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    t = 0.4 / (directions[:, 2] - 0.3 * directions[:, 0])  # the ray's hit on the plane
    t += sigma * rng.standard_normal(len(t))
    return directions * t[:, None], np.arange(width * width)


class TestCloudNoise:
    def test_the_noise_along_the_rays_of_a_tilted_plane(self):
        points, pixels = plane_view(0.004)
        assert cloud_noise(points, pixels, 40) == pytest.approx(0.004, rel=0.1)

    def test_isolated_pixels_give_no_scale(self):
        points, pixels = plane_view(0.004)
        assert cloud_noise(points[::2], pixels[::2], 40) == 0.0


@pytest.fixture(scope="module")
def stereo_case():
    """The sugar box 0.45 m ahead of a stereo-like camera with the icub profile's independent
    depth error (0.033 z^2, about 6.7 mm there), localized given the camera's position."""
    noise_per_z2 = load_scenario(ICUB).noise.depth_std_per_z2
    mesh = load_object("sugar_box").mesh
    model = MeshDistanceModel(mesh)
    rng = np.random.default_rng(1)
    X_CO = random_pose(rng, distance=0.45, spread=0.0)
    points, pixels, width = render_stereo_view(mesh, X_CO, rng, noise_per_z2, spacing=0.003)
    found = MemoryUnscentedParticleFilter(model).localize(
        points, np.random.default_rng(0), viewpoint_C=np.zeros(3))
    return model, surface_samples(mesh), X_CO, points, pixels, width, found


class TestGateOnAStereoView:
    def test_the_estimate_is_within_3_mm(self, stereo_case):
        model, samples, X_CO, *_, found = stereo_case
        assert add_s(model, samples, found.X_CO, X_CO) < 0.003

    def test_the_right_estimate_is_accepted_at_the_clouds_noise(self, stereo_case):
        model, _, _, points, pixels, width, found = stereo_case
        verdict = judge(found.mean_distance, points, found.X_CO, model, ABSOLUTE, RATIO,
                        pixels, width)
        assert verdict.ok, verdict.reason
        assert verdict.noise > ABSOLUTE / RATIO
        assert verdict.limit == pytest.approx(RATIO * verdict.noise)

    def test_a_pose_3_cm_along_the_ray_is_rejected(self, stereo_case):
        model, samples, X_CO, points, pixels, width, found = stereo_case
        wrong = X_CO.copy()
        wrong[:3, 3] += 0.03 * X_CO[:3, 3] / np.linalg.norm(X_CO[:3, 3])
        assert add_s(model, samples, wrong, X_CO) > 0.01
        verdict = judge(found.mean_distance, points, wrong, model, ABSOLUTE, RATIO, pixels,
                        width)
        assert not verdict.ok
        assert verdict.reason.startswith("estimate does not fit the cloud")

    def test_without_pixels_the_limit_is_the_absolute_one(self, stereo_case):
        model, _, _, points, _, _, found = stereo_case
        verdict = judge(found.mean_distance, points, found.X_CO, model, ABSOLUTE, RATIO)
        assert verdict.limit == ABSOLUTE
        assert verdict.noise == 0.0


class TestGateOnAQuietView:
    def test_a_quiet_clouds_limit_stays_the_absolute_one(self):
        points, pixels = plane_view(0.0005)
        verdict = judge(0.001, points, np.eye(4), None, ABSOLUTE, RATIO, pixels, 40)
        assert verdict.ok
        assert verdict.limit == ABSOLUTE
        assert verdict.noise == pytest.approx(0.0005, rel=0.1)

    def test_a_mean_distance_over_the_limit_is_rejected(self):
        points, pixels = plane_view(0.0005)
        verdict = judge(0.007, points, np.eye(4), None, ABSOLUTE, RATIO, pixels, 40)
        assert not verdict.ok
        assert verdict.reason == "low localization likelihood: mean distance 7.0 mm > 6.0 mm"


class TestGateConfig:
    """PerceptionGate's values are checked with the scenario: a bad one is a one-line error."""

    def test_the_defaults_are_the_tests_limits(self):
        PerceptionGate().validate()
        assert (PerceptionGate().max_mean_distance, PerceptionGate().noise_ratio) == (
            ABSOLUTE, RATIO)

    @pytest.mark.parametrize("ratio", [-1.0, math.inf, math.nan])
    def test_a_negative_or_infinite_ratio_names_the_field(self, ratio):
        with pytest.raises(UserInputError, match=r"^perception_gate.noise_ratio = .*: must be"):
            PerceptionGate(noise_ratio=ratio).validate()

    @pytest.mark.parametrize("limit", [0.0, math.inf])
    def test_a_limit_of_zero_or_infinity_names_the_field(self, limit):
        with pytest.raises(UserInputError,
                           match=r"^perception_gate.max_mean_distance = .*: must be"):
            PerceptionGate(max_mean_distance=limit).validate()

    def test_the_scenario_checks_its_gate(self):
        with pytest.raises(UserInputError, match=r"^perception_gate.noise_ratio = inf"):
            load_scenario(perception_gate=PerceptionGate(noise_ratio=math.inf))
