"""The stable-grasp GMM (paper Sec. 3.1): fit, Gaussian mixture regression on L, save/load."""

from pathlib import Path

import numpy as np
import pytest

from handover_drake.errors import UserInputError
from handover_drake.grasp.gmm import GraspGMM, GraspGMMParameters

NOISE = 0.005


def truth(edges: np.ndarray) -> np.ndarray:
    """A known smooth map L -> [alpha_o, two non-proximal joints], different per object size."""
    L1, L2, L3 = edges.T
    large = (edges.mean(axis=1) > 0.05).astype(float)
    alpha = 1.3 + 4.0 * (L1 - L3) + 0.2 * large
    return np.column_stack([alpha, 0.4 + 5.0 * L2 - 0.1 * large, 0.2 + 3.0 * L1 - 2.0 * L3])


def demonstrations(count: int, seed: int, noise: float = NOISE) -> np.ndarray:
    """Grasps of small (edges about 3 cm) and large (about 7 cm) objects."""
    rng = np.random.default_rng(seed)
    size = np.where(rng.random(count) < 0.5, 0.03, 0.07)
    edges = size[:, None] + rng.uniform(-0.006, 0.006, (count, 3))
    return np.column_stack([edges, truth(edges) + rng.normal(0.0, noise, (count, 3))])


@pytest.fixture(scope="module")
def two_sizes() -> GraspGMM:
    """Two components fitted to 400 grasps of the two object sizes."""
    return GraspGMM.fit(demonstrations=demonstrations(count=400, seed=1), n_components=2,
                        seed=0)


@pytest.fixture(scope="module")
def default_fit() -> GraspGMM:
    """The default fit of 200 grasps."""
    return GraspGMM.fit(demonstrations=demonstrations(count=200, seed=1))


def raw_regression(model: GraspGMM, edges: np.ndarray) -> np.ndarray:
    """The mixture's conditional mean of [alpha_o, theta] at `edges`, before any clamping."""
    d = edges - model.means[:, :3]
    return model.responsibilities(edges) @ (
        model.means[:, 3:] + np.einsum("kij,kj->ki", model._gain, d))


class TestGraspGMMRegression:
    def test_held_out_conditional_mean(self, two_sizes):
        model = two_sizes
        assert model.n_outputs == 3
        held_out = demonstrations(count=100, seed=2, noise=0.0)
        predictions = np.array([np.concatenate([[a], theta]) for a, theta in
                                (model.predict(edges=row[:3]) for row in held_out)])
        rms = np.sqrt(np.mean((predictions - held_out[:, 3:]) ** 2, axis=0))
        np.testing.assert_array_less(rms, 2.0 * NOISE)

    def test_extrapolation_is_clamped_to_the_envelope(self, two_sizes):
        """Far outside the demonstrations the regression line runs away; the prediction
        stays within the mixture's 2-sigma envelope, and inside it is left alone."""
        model = two_sizes
        low, high = model.envelope
        far = np.array([0.30, 0.01, 0.01])  # L1 ten times the largest demonstrated
        raw = raw_regression(model, far)
        assert np.any((raw < low) | (raw > high))
        alpha, theta = model.predict(edges=far)
        y = np.concatenate([[alpha], theta])
        np.testing.assert_array_equal(y, np.clip(raw, low, high))
        inside = demonstrations(count=1, seed=5, noise=0.0)[0, :3]
        raw = raw_regression(model, inside)
        assert np.all((raw >= low) & (raw <= high))
        alpha, theta = model.predict(edges=inside)
        np.testing.assert_allclose(np.concatenate([[alpha], theta]), raw, rtol=0, atol=0)

    def test_responsibilities(self, default_fit):
        h = default_fit.responsibilities(edges=np.full(3, 0.03))
        assert h.sum() == pytest.approx(1.0, abs=1e-12)
        assert h.max() > 0.999

    def test_fit_is_seeded(self):
        data = demonstrations(count=200, seed=1)
        a = GraspGMM.fit(demonstrations=data, seed=5).parameters()
        b = GraspGMM.fit(demonstrations=data, seed=5).parameters()
        assert a == b


class TestGraspGMMFile:
    def test_save_load_round_trip(self, default_fit, tmp_path):
        model = default_fit
        path = tmp_path / "grasp" / "model.yaml"
        model.save(path=path)
        text = path.read_text()
        loaded = GraspGMM.load(path=path)
        assert "weights:" in text
        edges = np.array([0.031, 0.028, 0.033])
        alpha, theta = model.predict(edges=edges)
        alpha_loaded, theta_loaded = loaded.predict(edges=edges)
        assert alpha == pytest.approx(alpha_loaded, abs=1e-12)
        np.testing.assert_allclose(theta, theta_loaded, atol=1e-12)

    def test_missing_file(self):
        with pytest.raises(UserInputError, match="no such file"):
            GraspGMM.load(path=Path("/nonexistent/model.yaml"))


class TestGraspGMMValidation:
    @pytest.mark.parametrize("shape", [(50, 3), (3, 5)], ids=["no outputs", "too few rows"])
    def test_bad_demonstrations(self, shape):
        with pytest.raises(UserInputError, match="demonstrations"):
            GraspGMM.fit(demonstrations=np.zeros(shape))

    def test_nan_demonstration(self):
        data = demonstrations(count=50, seed=1)
        data[4, 2] = np.nan
        with pytest.raises(UserInputError, match="nan"):
            GraspGMM.fit(demonstrations=data)

    def test_bad_parameters(self):
        with pytest.raises(UserInputError, match="GraspGMM parameters"):
            GraspGMM(GraspGMMParameters(weights=[1.0], means=[[0.0, 0.0, 0.0, 1.0]],
                                        covariances=[np.eye(3).tolist()]))

    def test_bad_edges(self):
        model = GraspGMM.fit(demonstrations=demonstrations(count=50, seed=1))
        with pytest.raises(ValueError, match="edges"):
            model.predict(edges=np.zeros(2))
