"""Statistics of the icub noise profile, on synthetic depth images and on the draws alone."""

import dataclasses

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from handover_drake.errors import UserInputError
from handover_drake.scenario import load_scenario
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.config import NoiseConfig
from handover_drake.station.icub import (
    IcubConfig,
    add_icub,
    arm_joints,
    controlled_joints,
    hand_frame,
)
from handover_drake.station.noise import (
    depth_edge_holes,
    draw_noise,
    gaussian_field,
    noisy_depth,
)

ICUB = "handover_drake/experiments/icub.scenario.yaml"
SHAPE = (240, 320)


@pytest.fixture(scope="module")
def icub_noise() -> NoiseConfig:
    return load_scenario(ICUB).noise


def test_profile_figures(icub_noise):
    """One disparity pixel is 8 mm at 0.35 m (f b = 15.3 px m); 0.5 px of it is 0.033 z^2."""
    focal_baseline = 0.35**2 / 0.008
    assert icub_noise.depth_std_per_z2 == pytest.approx(0.5 / focal_baseline, rel=0.02)
    assert icub_noise.depth_warp_per_z2 == pytest.approx(0.5 / focal_baseline, rel=0.02)


def test_pixel_noise_grows_with_depth_squared():
    noise = NoiseConfig(depth_std_per_z2=0.033)
    rng = np.random.default_rng(1)
    stds = []
    for z in (0.25, 0.35, 0.5, 0.8):
        error = noisy_depth(np.full(SHAPE, z, np.float32), noise, rng) - np.float32(z)
        assert abs(error.mean()) < 1e-3 * z**2
        stds.append(error.std())
    # 76800 samples a depth: the standard deviation is within 1 % of c z^2 (its own s.e. 0.26 %).
    np.testing.assert_allclose(stds, 0.033 * np.array([0.25, 0.35, 0.5, 0.8]) ** 2, rtol=0.01)
    assert stds[1] == pytest.approx(0.004, abs=0.0001)


def test_noise_follows_each_pixels_own_depth():
    """A ramp of depths 0.3..0.6 m: the error of each column scales with that column's z^2."""
    z = np.tile(np.linspace(0.3, 0.6, SHAPE[1], dtype=np.float32), (SHAPE[0], 1))
    rng = np.random.default_rng(2)
    error = np.stack([noisy_depth(z, NoiseConfig(depth_std_per_z2=0.05), rng) - z
                      for _ in range(20)])
    near, far = error[:, :, :20].std(), error[:, :, -20:].std()
    assert far / near == pytest.approx((z[0, -10] / z[0, 10]) ** 2, rel=0.05)


@pytest.mark.parametrize("length", [4.0, 8.0])
def test_warp_correlation_length(length):
    """The unit field's correlation at lags length, 2 length: exp(-1/2), exp(-2)."""
    rng = np.random.default_rng(3)
    fields = [gaussian_field((200, 300), length, rng) for _ in range(20)]
    lag = int(length)

    def correlation(shift: int) -> float:
        return float(np.mean([np.mean(f[:, :-shift] * f[:, shift:]) for f in fields]
                             + [np.mean(f[:-shift] * f[shift:]) for f in fields]))

    assert np.mean([f.var() for f in fields]) == pytest.approx(1.0, abs=0.05)
    assert correlation(lag) == pytest.approx(np.exp(-0.5), abs=0.05)
    assert correlation(2 * lag) == pytest.approx(np.exp(-2.0), abs=0.05)
    assert abs(correlation(5 * lag)) < 0.03


def test_warp_is_smooth_and_scales_with_depth_squared():
    noise = NoiseConfig(depth_warp_per_z2=0.033, depth_warp_length=40.0)
    rng = np.random.default_rng(4)
    errors = np.stack([noisy_depth(np.full(SHAPE, 0.5, np.float32), noise, rng) - 0.5
                       for _ in range(30)])
    assert errors.std() == pytest.approx(0.033 * 0.25, rel=0.1)
    step = np.diff(errors, axis=2).std()
    # Neighbours differ by sqrt(2 (1 - exp(-1/(2 40^2)))) = 1/40 of the warp's std.
    assert step == pytest.approx(errors.std() / 40.0, rel=0.1)


def test_holes_at_depth_edges_only():
    """A box at 0.35 m before a wall at 0.6 m, sky (+inf) above: holes 2 px around both
    outlines (4-neighbour edges, square dilation) and nowhere else; a 5 mm step is no edge."""
    depth = np.full(SHAPE, 0.6, np.float32)
    depth[:40] = np.inf
    depth[100:150, 120:200] = 0.35
    depth[200:, 160:] += 0.005
    holes = depth_edge_holes(depth, jump=0.02, radius=2.0)
    expected = np.zeros(SHAPE, dtype=bool)
    expected[97:153, 117:203] = True
    expected[103:147, 123:197] = False
    expected[37:43] = True
    for corner in [(97, 117), (97, 202), (152, 117), (152, 202)]:
        expected[corner] = False  # 3 px (Chebyshev) from the nearest outline pixel
    np.testing.assert_array_equal(holes, expected)
    noisy = noisy_depth(depth, NoiseConfig(depth_hole_jump=0.02, depth_hole_radius=2.0),
                        np.random.default_rng(0))
    assert np.all(np.isinf(noisy[holes]))
    np.testing.assert_array_equal(noisy[~holes], depth[~holes])


def test_zero_noise_leaves_the_image():
    depth = np.full((*SHAPE, 1), 0.4, np.float32)
    np.testing.assert_array_equal(noisy_depth(depth, NoiseConfig(), np.random.default_rng()),
                                  depth)


def test_depth_std_alone_draws_as_before():
    """A profile with depth_std only: the pixels get exactly rng.normal(0, std) in order."""
    depth = np.full((*SHAPE, 1), 0.4, np.float32)
    depth[:10] = np.inf
    out = noisy_depth(depth, NoiseConfig(depth_std=0.002), np.random.default_rng(7))
    finite = np.isfinite(depth)
    expected = depth[finite] + np.random.default_rng(7).normal(
        0.0, 0.002, int(finite.sum())).astype(np.float32)
    np.testing.assert_array_equal(out[finite], expected)


def test_calibration_error_magnitudes(icub_noise):
    """Per-axis Gaussian errors: the translation's and angle's magnitudes are Maxwell
    distributed, mean 2 sqrt(2 / pi) sigma and median 1.538 sigma."""
    draws = [draw_noise(icub_noise, seed, controlled_joints()).X_CCb for seed in range(3000)]
    t = np.array([np.linalg.norm(X.translation()) for X in draws])
    angle = np.array([X.rotation().ToAngleAxis().angle() for X in draws])
    for values, sigma in ((t, icub_noise.calibration_translation_std),
                          (angle, icub_noise.calibration_rotation_std)):
        assert values.mean() == pytest.approx(2 * np.sqrt(2 / np.pi) * sigma, rel=0.03)
        assert np.median(values) == pytest.approx(1.5382 * sigma, rel=0.04)
    # Centimetres and degrees: a median 34 mm and 4.4 deg.
    assert np.median(t) == pytest.approx(0.034, abs=0.002)
    assert np.degrees(np.median(angle)) == pytest.approx(4.4, abs=0.3)


def test_new_fields_leave_the_old_draws(icub_noise):
    """Turning the arm offsets on keeps the calibration, friction and mass draws of a seed."""
    joints = controlled_joints()
    without = dataclasses.replace(icub_noise, arm_joint_offset_std=0.0)
    a, b = draw_noise(icub_noise, 5, joints), draw_noise(without, 5, joints)
    assert a.X_CCb.IsExactlyEqualTo(b.X_CCb)
    assert (a.friction_scale, a.mass_scale) == (b.friction_scale, b.mass_scale)
    arm = np.isin(joints, [*arm_joints("left"), *arm_joints("right")])
    np.testing.assert_array_equal(a.encoder_offsets[~arm], b.encoder_offsets[~arm])
    assert np.abs(a.encoder_offsets[arm] - b.encoder_offsets[arm]).std() == pytest.approx(
        0.02, rel=0.5)


def test_each_hand_is_off_by_about_a_centimetre(icub_noise):
    """Encoder reading minus true angles at the home postures: the hand frame's position error
    has an RMS of 0.9-1.1 cm for both arms in both roles (200 seeds)."""
    plant = MultibodyPlant(0.0)
    icub = add_icub(plant, IcubConfig())
    plant.Finalize()
    context = plant.CreateDefaultContext()
    joints = controlled_joints()
    offsets = np.array([draw_noise(icub_noise, seed, joints).encoder_offsets
                        for seed in range(200)])

    def p_WH(side: str, q: np.ndarray) -> np.ndarray:
        for name, angle in zip(arm_joints(side), q, strict=True):
            plant.GetJointByName(name, icub).set_angle(context, float(angle))
        return plant.GetFrameByName(hand_frame(side), icub).CalcPoseInWorld(context).translation()

    for side in ("left", "right"):
        columns = [joints.index(name) for name in arm_joints(side)]
        for q_home in map(np.asarray, HOME_ARM.values()):
            read = p_WH(side, q_home)
            errors = [np.linalg.norm(read - p_WH(side, q_home - d)) for d in offsets[:, columns]]
            assert np.sqrt(np.mean(np.square(errors))) == pytest.approx(0.01, abs=0.0015)


def test_warp_needs_a_length(tmp_path):
    path = tmp_path / "s.scenario.yaml"
    path.write_text("noise:\n  depth_warp_per_z2: 0.03\n")
    with pytest.raises(UserInputError, match="depth_warp_length must be positive"):
        load_scenario(path)
