"""Gaussian mixture model of stable grasps trained by demonstration (paper Sec. 3.1, Fig. 2).

A demonstration is a row [L1, L2, L3, alpha_o, theta_np...]: the contact
triangle's edge lengths L (controllers.triangle_edges) [m], the object
position alpha_o (Fig. 3) [rad] and the non-proximal joint angles [rad] of a
stable grasp. The mixture is fitted on the joint distribution; at run time
Gaussian mixture regression gives E[alpha_o, theta_np | L], the set-point of
the high-level controller and the non-proximal joint targets.

Regression extrapolates linearly for triangles unlike any demonstration (a
grasp of another shape, or one that is slipping), and can then ask for
distal angles far outside anything demonstrated (-1 rad, fingers flung
open: docs/decisions.md, "The GMM's predictions are clamped"). Each prediction is therefore
clamped to the mixture's envelope: per output, the range of the component
means +- ENVELOPE_SIGMAS standard deviations.

Models are saved as plain YAML (models/grasp/*.yaml) in SI units.
"""

import dataclasses
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from handover_drake.errors import UserInputError, load_yaml_file
from handover_drake.objects import MODELS_DIR

DEFAULT_GMM = MODELS_DIR / "grasp" / "grasp_gmm.yaml"
"""The GMM fitted by scripts/collect_grasp_demonstrations.py."""

INPUTS = 3
ENVELOPE_SIGMAS = 2.0


@dataclasses.dataclass
class GraspGMMParameters:
    """The saved form of a GraspGMM: mixture weights, means and full covariances.

    Each mean has 3 + 1 + n entries in the order [L1, L2, L3, alpha_o, theta_np...].
    """

    weights: list[float] = dataclasses.field(default_factory=list)
    means: list[list[float]] = dataclasses.field(default_factory=list)
    covariances: list[list[list[float]]] = dataclasses.field(default_factory=list)


class GraspGMM:
    """Mixture over [L, alpha_o, theta_np] with regression on L."""

    def __init__(self, parameters: GraspGMMParameters):
        self.weights = np.asarray(parameters.weights, dtype=float)
        self.means = np.asarray(parameters.means, dtype=float)
        self.covariances = np.asarray(parameters.covariances, dtype=float)
        k = self.weights.size
        if (k == 0 or self.means.ndim != 2 or self.means.shape[0] != k
                or self.means.shape[1] <= INPUTS
                or self.covariances.shape != (k, self.means.shape[1], self.means.shape[1])):
            raise UserInputError(
                f"GraspGMM parameters: {k} weights need {k} means of length > {INPUTS} and "
                f"{k} square covariances of the same size; got means {self.means.shape}, "
                f"covariances {self.covariances.shape}; refit with GraspGMM.fit")
        x, y = slice(0, INPUTS), slice(INPUTS, None)
        self._inv_xx = np.linalg.inv(self.covariances[:, x, x])
        self._gain = self.covariances[:, y, x] @ self._inv_xx
        self._log_norm = np.log(self.weights) - 0.5 * (
            np.linalg.slogdet(self.covariances[:, x, x])[1] + INPUTS * np.log(2.0 * np.pi))
        spread = ENVELOPE_SIGMAS * np.sqrt(np.diagonal(self.covariances[:, y, y], axis1=1,
                                                       axis2=2))
        self.envelope = (
            (self.means[:, y] - spread).min(axis=0), (self.means[:, y] + spread).max(axis=0)
        )
        """Per output [alpha_o, theta_np...]: (lowest, highest) value a prediction may take."""

    @property
    def n_outputs(self) -> int:
        """1 + the number of non-proximal joints."""
        return self.means.shape[1] - INPUTS

    @classmethod
    def fit(cls, demonstrations: np.ndarray, n_components: int = 2, seed: int = 0) -> "GraspGMM":
        """Fits the mixture (scikit-learn, full covariances) on rows [L1, L2, L3, alpha_o, ...].

        Columns are standardized for the fit and the components mapped back,
        so the parameters are in SI units.
        """
        from sklearn.mixture import GaussianMixture  # heavy; only fitting needs it

        data = np.asarray(demonstrations, dtype=float)
        if data.ndim != 2 or data.shape[1] <= INPUTS or data.shape[0] < 2 * n_components:
            raise UserInputError(
                f"demonstrations: need a 2-D array of at least {2 * n_components} rows "
                f"[L1, L2, L3, alpha_o, theta_np...]; got shape {data.shape}")
        if not np.all(np.isfinite(data)):
            raise UserInputError("demonstrations: contain nan or inf; drop those rows")
        center, scale = data.mean(axis=0), data.std(axis=0)
        scale[scale == 0.0] = 1.0
        mixture = GaussianMixture(n_components=n_components, covariance_type="full",
                                  random_state=seed, n_init=3)
        mixture.fit((data - center) / scale)
        return cls(GraspGMMParameters(
            weights=mixture.weights_.tolist(),
            means=(mixture.means_ * scale + center).tolist(),
            covariances=(mixture.covariances_ * np.outer(scale, scale)).tolist(),
        ))

    def responsibilities(self, edges: np.ndarray) -> np.ndarray:
        """h_k(L): posterior weight of each component given the edge lengths."""
        d = self._check(edges) - self.means[:, :INPUTS]
        log_p = self._log_norm - 0.5 * np.einsum("ki,kij,kj->k", d, self._inv_xx, d)
        h = np.exp(log_p - log_p.max())
        return h / h.sum()

    def predict(self, edges: np.ndarray) -> tuple[float, np.ndarray]:
        """Gaussian mixture regression: (alpha_o target [rad], non-proximal targets [rad]).

        E[y | L] = sum_k h_k(L) (mu_y,k + S_yx,k S_xx,k^-1 (L - mu_x,k)), clamped to
        the envelope.
        """
        d = self._check(edges) - self.means[:, :INPUTS]
        conditional = self.means[:, INPUTS:] + np.einsum("kij,kj->ki", self._gain, d)
        y = np.clip(self.responsibilities(edges) @ conditional, *self.envelope)
        return float(y[0]), y[1:]

    def parameters(self) -> GraspGMMParameters:
        return GraspGMMParameters(self.weights.tolist(), self.means.tolist(),
                                  self.covariances.tolist())

    def save(self, path: Path) -> None:
        """Writes the parameters as YAML."""
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(yaml_dump_typed(self.parameters()))

    @classmethod
    def load(cls, path: Path) -> "GraspGMM":
        """Reads a model written by save."""
        if not Path(path).is_file():
            raise UserInputError(f"grasp model {path}: no such file; give a YAML written by "
                                 "GraspGMM.save (see models/grasp/)")
        return cls(load_yaml_file(GraspGMMParameters, Path(path)))

    @staticmethod
    def _check(edges: np.ndarray) -> np.ndarray:
        e = np.asarray(edges, dtype=float)
        if e.shape != (INPUTS,):
            raise ValueError(f"edges: need the 3 triangle edge lengths L; got shape {e.shape}")
        return e
