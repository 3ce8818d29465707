"""What an iCub fingertip reports, from the true contact force and point (paper Sec. 3.1).

Two modes:

- "exact": the true contact force, its magnitude and point;
- "taxels": 12 taxels on the fingertip hemisphere. Each responds to the
  normal component of the contact force, weighted by the proximity of the
  contact point to the taxel (a Gaussian in the angle between the taxel
  normal and the contact direction). As in the paper, the fingertip force is
  the magnitude of the response-weighted sum of the taxel normals, scaled by
  a calibration gain that makes a press on the pad centre read exactly; the
  contact point is where that sum pierces the fingertip sphere.

Both modes can add seeded Gaussian noise (on the taxel responses, or on the
magnitude in "exact" mode), quantize to a step, and drop a fingertip's whole
reading with a probability. Fingers are ordered (thumb, index, middle).
"""

import dataclasses
import math

import numpy as np

from handover_drake.grasp.config import MODES, TactileConfig

TAXEL_COUNT = 12


@dataclasses.dataclass(frozen=True)
class TactileReading:
    """Per fingertip (rows in finger order): force on the fingertip [N], its magnitude,
    contact point [m] (zeros when not in contact) and contact flag. Immutable (its arrays
    are never changed in place), so copies share it."""

    forces: np.ndarray
    magnitudes: np.ndarray
    points: np.ndarray
    in_contact: np.ndarray

    def __deepcopy__(self, memo: dict) -> "TactileReading":
        return self


def _rotation_from_z(axis: np.ndarray) -> np.ndarray:
    """A rotation matrix taking +z onto the unit vector `axis`."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def hemisphere_normals() -> np.ndarray:
    """12 unit normals about +z: a ring of 4 at 25 deg and a ring of 8 at 65 deg from the pole."""
    rows = []
    for count, polar, phase in ((4, 25.0, 0.0), (8, 65.0, math.pi / 8)):
        for k in range(count):
            azimuth = phase + 2.0 * math.pi * k / count
            theta = math.radians(polar)
            rows.append([math.sin(theta) * math.cos(azimuth),
                         math.sin(theta) * math.sin(azimuth), math.cos(theta)])
    return np.array(rows)


class FingertipTaxels:
    """The 12-taxel model of one fingertip, in the fingertip body frame."""

    def __init__(self, config: TactileConfig):
        self.config = config
        self.center = np.asarray(config.center, dtype=float)
        self.normals = hemisphere_normals() @ _rotation_from_z(
            np.asarray(config.pad_axis, dtype=float)).T
        pole = self.normals.mean(axis=0)
        pole /= np.linalg.norm(pole)
        self.gain = 1.0
        press = self.responses(-pole, self.center + config.radius * pole)
        self.gain = 1.0 / self.estimate(press)[1]

    def responses(self, force: np.ndarray, point: np.ndarray) -> np.ndarray:
        """Taxel responses [N] to `force` on the fingertip applied at `point` (body frame)."""
        offset = np.asarray(point, dtype=float) - self.center
        distance = np.linalg.norm(offset)
        if distance == 0.0:
            return np.zeros(TAXEL_COUNT)
        direction = offset / distance
        normal_force = max(0.0, -float(np.dot(force, direction)))
        angles = np.arccos(np.clip(self.normals @ direction, -1.0, 1.0))
        return normal_force * np.exp(-0.5 * (angles / self.config.kernel_width) ** 2)

    def estimate(self, responses: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
        """Force vector on the fingertip, its magnitude and the contact point (body frame)."""
        total = self.gain * (np.asarray(responses) @ self.normals)
        magnitude = float(np.linalg.norm(total))
        if magnitude == 0.0:
            return np.zeros(3), 0.0, np.zeros(3)
        direction = total / magnitude
        return -total, magnitude, self.center + self.config.radius * direction


def _perturb(values: np.ndarray, config: TactileConfig, rng: np.random.Generator | None):
    """Noise (clipped at zero) then quantization."""
    out = np.array(values, dtype=float)
    if config.noise_std > 0.0:
        out = np.maximum(0.0, out + rng.normal(0.0, config.noise_std, out.shape))
    if config.quantization > 0.0:
        out = np.round(out / config.quantization) * config.quantization
    return out


def sense(
    forces_W: np.ndarray,
    points_W: np.ndarray,
    config: TactileConfig,
    rng: np.random.Generator | None = None,
    X_WF: list[tuple[np.ndarray, np.ndarray]] | None = None,
) -> TactileReading:
    """The fingertips' reading from the true forces on them and contact points (3x3 each, frame W).

    `X_WF` gives each fingertip's pose as (R_WF, p_WF), needed in "taxels"
    mode. `rng` is needed when noise or dropout is on. Outputs are in frame W.
    """
    if config.mode not in MODES:
        raise ValueError(f"TactileConfig.mode: got {config.mode!r}; use one of {MODES}")
    forces_W = np.asarray(forces_W, dtype=float).reshape(3, 3)
    points_W = np.asarray(points_W, dtype=float).reshape(3, 3)
    if config.noisy and rng is None:
        raise ValueError("sense: noise or dropout is on; pass rng=np.random.default_rng(seed)")
    forces, points = forces_W.copy(), points_W.copy()
    if config.mode == "exact":
        true = np.linalg.norm(forces_W, axis=1)
        magnitudes = _perturb(true, config, rng)
        scale = np.divide(magnitudes, true, out=np.zeros(3), where=true > 0.0)
        forces = forces_W * scale[:, None]
    else:
        if X_WF is None:
            raise ValueError("sense: mode 'taxels' needs the fingertip poses X_WF")
        taxels = FingertipTaxels(config)
        magnitudes = np.zeros(3)
        for i, (R_WF, p_WF) in enumerate(X_WF):
            R_WF = np.asarray(R_WF)
            r = taxels.responses(R_WF.T @ forces_W[i], R_WF.T @ (points_W[i] - p_WF))
            f_F, magnitudes[i], p_F = taxels.estimate(_perturb(r, config, rng))
            forces[i], points[i] = R_WF @ f_F, R_WF @ p_F + p_WF
    if config.dropout > 0.0:
        lost = rng.random(3) < config.dropout
        forces[lost], magnitudes[lost] = 0.0, 0.0
    in_contact = magnitudes > config.contact_threshold
    points[~in_contact] = 0.0
    return TactileReading(forces, magnitudes, points, in_contact)
