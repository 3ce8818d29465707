"""The fingertip sensor model (paper Sec. 3.1: force = |sum of taxel normals x response|)."""

import dataclasses
import math

import numpy as np
import pytest

from handover_drake.grasp.tactile import (
    TAXEL_COUNT,
    FingertipTaxels,
    TactileConfig,
    hemisphere_normals,
    sense,
)

RADIUS = 0.007


def press(angle: float, magnitude: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """A normal press at `angle` from the pad centre (+z): (force on the fingertip, point)."""
    d = np.array([math.sin(angle), 0.0, math.cos(angle)])
    return -magnitude * d, RADIUS * d


def identity_poses():
    return [(np.eye(3), np.zeros(3))] * 3


def three(force, point):
    return np.array([force] * 3), np.array([point] * 3)


class TestTaxelModel:
    def test_normals(self):
        n = hemisphere_normals()
        assert n.shape == (TAXEL_COUNT, 3)
        np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-15)
        assert np.all(n[:, 2] > 0.0)

    def test_pad_centre_press_reads_exactly(self):
        taxels = FingertipTaxels(config=TactileConfig())
        force, point = press(angle=0.0, magnitude=2.0)
        f, magnitude, p = taxels.estimate(responses=taxels.responses(force=force, point=point))
        assert magnitude == pytest.approx(2.0, abs=1e-12)
        np.testing.assert_allclose(f, force, atol=1e-12)
        np.testing.assert_allclose(p, point, atol=1e-15)

    @pytest.mark.parametrize("degrees", [10.0, 20.0, 30.0])
    def test_off_centre_press_within_tolerance(self, degrees):
        """Off the pad centre the taxels read low, by less than 10 %, and place the contact
        within 5 deg of the true point."""
        taxels = FingertipTaxels(config=TactileConfig())
        force, point = press(angle=math.radians(degrees))
        _, magnitude, p = taxels.estimate(responses=taxels.responses(force=force, point=point))
        assert 1.8 < magnitude < 2.0
        angle = math.acos(np.dot(p, point) / RADIUS**2)
        assert angle < math.radians(5.0)

    def test_pulling_force_gives_no_response(self):
        taxels = FingertipTaxels(config=TactileConfig())
        force, point = press(angle=0.0)
        np.testing.assert_array_equal(taxels.responses(force=-force, point=point), 0.0)

    def test_rotated_pad_axis_and_pose(self):
        config = TactileConfig(mode="taxels", pad_axis=[1.0, 0.0, 0.0])
        R_WF = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        p_WF = np.array([0.1, 0.2, 0.3])
        # The pad (+x of F) faces +y of W.
        forces, points = three([0.0, -1.5, 0.0], p_WF + [0.0, RADIUS, 0.0])
        r = sense(forces_W=forces, points_W=points, config=config, X_WF=[(R_WF, p_WF)] * 3)
        np.testing.assert_allclose(r.magnitudes, 1.5, rtol=1e-12)
        np.testing.assert_allclose(r.forces, forces, atol=1e-12)
        np.testing.assert_allclose(r.points, points, atol=1e-12)


class TestSense:
    def test_exact(self):
        forces = np.array([[0.0, 0.0, -3.0], [1.0, 2.0, 2.0], [0.0, 0.0, 0.0]])
        points = np.array([[0.0, 0.0, 0.01], [0.02, 0.0, 0.0], [0.5, 0.5, 0.5]])
        r = sense(forces_W=forces, points_W=points, config=TactileConfig())
        np.testing.assert_allclose(r.magnitudes, [3.0, 3.0, 0.0], atol=1e-15)
        np.testing.assert_array_equal(r.in_contact, [True, True, False])
        np.testing.assert_allclose(r.forces, forces)
        np.testing.assert_array_equal(r.points[2], 0.0)
        np.testing.assert_allclose(r.points[:2], points[:2])

    def test_taxels_match_exact_for_normal_press(self):
        forces, points = three(*press(angle=0.0, magnitude=2.5))
        r = sense(forces_W=forces, points_W=points, config=TactileConfig(mode="taxels"),
                  X_WF=identity_poses())
        np.testing.assert_allclose(r.magnitudes, 2.5, rtol=1e-12)

    def test_noise_is_seeded(self):
        config = TactileConfig(mode="taxels", noise_std=0.05)
        forces, points = three(*press(angle=0.0))

        def read(seed):
            return sense(forces_W=forces, points_W=points, config=config,
                         rng=np.random.default_rng(seed), X_WF=identity_poses()).magnitudes

        np.testing.assert_array_equal(read(seed=3), read(seed=3))
        assert not np.array_equal(read(seed=3), read(seed=4))
        np.testing.assert_allclose(read(seed=3), 2.0, atol=0.3)
        with pytest.raises(ValueError, match="noise or dropout is on; pass rng"):
            sense(forces_W=forces, points_W=points, config=config, X_WF=identity_poses())

    @pytest.mark.parametrize("mode", ["exact", "taxels"])
    def test_dropout_zeroes(self, mode):
        forces, points = three(*press(angle=0.0))
        config = TactileConfig(mode=mode, dropout=1.0)
        r = sense(forces_W=forces, points_W=points, config=config,
                  rng=np.random.default_rng(0), X_WF=identity_poses())
        np.testing.assert_array_equal(r.magnitudes, 0.0)
        np.testing.assert_array_equal(r.forces, 0.0)
        np.testing.assert_array_equal(r.points, 0.0)
        np.testing.assert_array_equal(r.in_contact, False)

    def test_quantization_steps(self):
        config = TactileConfig(quantization=0.25)
        forces = np.array([[0.0, 0.0, 1.1], [0.0, 0.0, 1.2], [0.0, 0.0, 0.1]])
        r = sense(forces_W=forces, points_W=np.zeros((3, 3)), config=config)
        np.testing.assert_allclose(r.magnitudes, [1.0, 1.25, 0.0], atol=1e-15)
        np.testing.assert_allclose(np.linalg.norm(r.forces, axis=1), r.magnitudes, atol=1e-15)
        taxel_config = dataclasses.replace(config, mode="taxels")
        taxels = FingertipTaxels(config=taxel_config)
        force, point = press(angle=0.3)
        raw = taxels.responses(force=force, point=point)
        quantized = np.round(raw / 0.25) * 0.25
        r = sense(*three(force, point), config=taxel_config, X_WF=identity_poses())
        expected = taxels.estimate(responses=quantized)[1]
        assert r.magnitudes[0] == pytest.approx(expected, abs=1e-12)
        assert r.magnitudes[0] != pytest.approx(taxels.estimate(responses=raw)[1], abs=1e-6)

    def test_unknown_mode(self):
        with pytest.raises(ValueError, match="TactileConfig.mode: got 'skin'"):
            sense(forces_W=np.zeros((3, 3)), points_W=np.zeros((3, 3)),
                  config=TactileConfig(mode="skin"))
