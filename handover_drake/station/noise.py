"""Noise of the station: the depth image's errors on the head camera (Gaussian, stereo-like
noise and warp growing with depth squared, holes at depth edges) and the per-trial draws of
the other NoiseConfig errors (calibration, encoders and arm joints, object friction and
mass), applied by station.builder.build_station."""

import dataclasses
import re
from pathlib import Path

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.common.value import Value
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Context, DiagramBuilder, InputPort, LeafSystem, OutputPort
from pydrake.systems.primitives import Adder, ConstantVectorSource
from pydrake.systems.sensors import ImageDepth32F

from handover_drake.station.config import HeadCameraConfig, NoiseConfig
from handover_drake.station.icub import arm_joints

NOISE_STREAM = 2017
"""Second word of the seed of the per-trial draws, keeping them apart from other seeded uses
of the scenario's seed."""


def has_depth_noise(noise: NoiseConfig) -> bool:
    """True when any error of the depth image is on."""
    return (noise.depth_std > 0 or noise.depth_std_per_z2 > 0 or noise.depth_warp_per_z2 > 0
            or noise.depth_hole_jump > 0)


def gaussian_field(shape: tuple[int, int], length: float, rng: np.random.Generator) -> np.ndarray:
    """A zero-mean, unit-variance Gaussian random field on a pixel grid whose correlation
    between pixels r apart is exp(-r^2 / (2 length^2)) (length in px): white noise blurred by a
    Gaussian of standard deviation length / sqrt(2) through the FFT, on a grid padded by three
    lengths so that the FFT's wrap-around stays out of the image."""
    pad = int(np.ceil(3.0 * length))
    rows, cols = shape[0] + 2 * pad, shape[1] + 2 * pad
    white = rng.standard_normal((rows, cols))
    sigma = length / np.sqrt(2.0)
    k_r = np.exp(-2.0 * np.pi**2 * sigma**2 * np.fft.fftfreq(rows) ** 2)
    k_c = np.exp(-2.0 * np.pi**2 * sigma**2 * np.fft.fftfreq(cols) ** 2)
    field = np.fft.irfft2(np.fft.rfft2(white) * np.outer(k_r, k_c[:cols // 2 + 1]),
                          s=(rows, cols))
    # Parseval: the variance of blurred unit white noise is the mean squared kernel spectrum.
    field /= np.sqrt(np.mean(k_r**2) * np.mean(k_c**2))
    return field[pad:pad + shape[0], pad:pad + shape[1]]


def depth_edge_holes(depth: np.ndarray, jump: float, radius: float) -> np.ndarray:
    """The pixels of a rows x cols depth image that a stereo matcher leaves without depth: both
    pixels of every horizontally or vertically adjacent pair whose depths differ by more than
    `jump` (m; a missing depth, +inf, differs from every finite one) and the pixels within
    `radius` px of them."""
    z = np.where(np.isfinite(depth), depth, np.inf)
    with np.errstate(invalid="ignore"):
        across = np.abs(np.diff(z, axis=1)) > jump
        down = np.abs(np.diff(z, axis=0)) > jump
    edge = np.zeros(depth.shape, dtype=bool)
    edge[:, :-1] |= across
    edge[:, 1:] |= across
    edge[:-1, :] |= down
    edge[1:, :] |= down
    r = int(np.floor(radius))
    if r == 0:
        return edge
    # Chebyshev dilation: a (2r+1)-square maximum filter, rows then columns.
    padded = np.pad(edge, r)
    rows = np.zeros((padded.shape[0], edge.shape[1]), dtype=bool)
    for k in range(2 * r + 1):
        rows |= padded[:, k:k + edge.shape[1]]
    holes = np.zeros(edge.shape, dtype=bool)
    for k in range(2 * r + 1):
        holes |= rows[k:k + edge.shape[0], :]
    return holes


def noisy_depth(depth: np.ndarray, noise: NoiseConfig, rng: np.random.Generator) -> np.ndarray:
    """A depth image (m, +inf where there is none) with the depth errors of `noise`: Gaussian
    noise of depth_std, independent noise of depth_std_per_z2 z^2 and a warp of
    depth_warp_per_z2 z^2 per pixel (z the true depth), then +inf in the holes at edges.

    The draws are made in that order, each only when its level is positive, so a profile with
    depth_std alone draws what it always did."""
    out = np.array(depth, dtype=np.float32, copy=True)
    finite = np.isfinite(out)
    z = out[finite].astype(float)
    if noise.depth_std > 0:
        out[finite] += rng.normal(0.0, noise.depth_std, size=int(finite.sum())).astype(np.float32)
    error = np.zeros_like(z)
    if noise.depth_std_per_z2 > 0:
        error += noise.depth_std_per_z2 * z**2 * rng.standard_normal(z.size)
    if noise.depth_warp_per_z2 > 0:
        warp = gaussian_field(out.shape[:2], noise.depth_warp_length, rng).reshape(out.shape)
        error += noise.depth_warp_per_z2 * z**2 * warp[finite]
    out[finite] += error.astype(np.float32)
    if noise.depth_hole_jump > 0:
        holes = depth_edge_holes(np.reshape(depth, out.shape[:2]), noise.depth_hole_jump,
                                 noise.depth_hole_radius)
        out[holes.reshape(out.shape)] = np.inf
    return out


class DepthNoise(LeafSystem):
    """Adds the depth errors of a NoiseConfig (:func:`noisy_depth`) to the depth image.

    The noise of an image is drawn from a generator seeded by `seed` and the
    image's time stamp in milliseconds, so a run is reproducible and the
    noise is independent between frames. Ports: "depth_image" in and out.
    """

    def __init__(self, camera: HeadCameraConfig, noise: NoiseConfig, seed: int):
        super().__init__()
        self._noise = noise
        self._seed = seed
        blank = Value(ImageDepth32F(camera.width, camera.height))
        self.DeclareAbstractInputPort("depth_image", blank)
        self.DeclareAbstractOutputPort("depth_image", lambda: blank.Clone(), self._calc)

    def _calc(self, context: Context, output: Value) -> None:
        image = self.get_input_port().Eval(context)
        rng = np.random.default_rng([self._seed, int(round(context.get_time() * 1000))])
        noisy = ImageDepth32F(image.width(), image.height())
        noisy.mutable_data[:] = noisy_depth(image.data, self._noise, rng)
        output.set_value(noisy)


@dataclasses.dataclass(frozen=True)
class NoiseDraws:
    """The per-trial draws of a NoiseConfig (identity and zeros when it is all zero).

    X_CCb: the camera frame perception believes (Cb) in the true camera frame C.
    encoder_offsets: encoder reading minus true angle, per controlled joint (rad).
    friction_scale, mass_scale: factors on the object's friction and mass.
    """

    X_CCb: RigidTransform = dataclasses.field(default_factory=RigidTransform)
    encoder_offsets: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    friction_scale: float = 1.0
    mass_scale: float = 1.0

    @property
    def varies_object(self) -> bool:
        return self.friction_scale != 1.0 or self.mass_scale != 1.0


def draw_noise(noise: NoiseConfig, seed: int, joints: list[str]) -> NoiseDraws:
    """The fixed errors of one trial, from `seed` (its own stream, `NOISE_STREAM`); `joints`
    names the controlled joints, in the order of the encoder offsets.

    The draws are made in a fixed order whatever the standard deviations, so
    changing one noise level leaves the others' draws of a seed unchanged.
    """
    rng = np.random.default_rng([seed, NOISE_STREAM])
    translation = rng.normal(0.0, 1.0, 3) * noise.calibration_translation_std
    rotation = rng.normal(0.0, 1.0, 3) * noise.calibration_rotation_std
    offsets = rng.normal(0.0, 1.0, len(joints)) * noise.encoder_std
    friction, mass = 1.0 + rng.uniform(-1.0, 1.0, 2) * [
        noise.friction_variation, noise.mass_variation
    ]
    arms = np.isin(joints, [*arm_joints("left"), *arm_joints("right")])
    offsets = offsets + rng.normal(0.0, 1.0, len(joints)) * arms * noise.arm_joint_offset_std
    angle = float(np.linalg.norm(rotation))
    R = RotationMatrix(AngleAxis(angle, rotation / angle)) if angle > 0 else RotationMatrix()
    return NoiseDraws(RigidTransform(R, translation), offsets, float(friction), float(mass))


def believed_to_true(X_WC: RigidTransform, X_CCb: RigidTransform) -> RigidTransform:
    """The map taking where perception puts a point (through the camera it believes, X_WC
    X_CCb) to where the point truly is: X_WC X_CCb^-1 X_WC^-1, all in the world."""
    return X_WC @ X_CCb.inverse() @ X_WC.inverse()


def varied_object_sdf(sdf: Path, friction_scale: float, mass_scale: float) -> str:
    """The text of an object SDF (written by objects.write_sdf) with its friction and its mass
    and inertia scaled, mesh URIs made absolute so that it parses from a string."""
    text = sdf.read_text()

    def scale(tags: str, factor: float):
        def replace(match: re.Match) -> str:
            return f"<{match[1]}>{float(match[2]) * factor:.9g}</{match[1]}>"
        return lambda s: re.sub(rf"<({tags})>([^<]+)</\1>", replace, s)

    text = scale("mass|ixx|ixy|ixz|iyy|iyz|izz", mass_scale)(text)
    text = scale("drake:mu_dynamic|drake:mu_static", friction_scale)(text)
    def absolute(match: re.Match) -> str:
        return f"<uri>{(sdf.parent / match[1]).resolve().as_uri()}</uri>"

    return re.sub(r"<uri>([^<]+)</uri>", absolute, text)


def encoder_offset_systems(
    builder: DiagramBuilder, offsets: np.ndarray, size: int, name: str
) -> tuple[InputPort, OutputPort]:
    """An Adder adding the constant [offsets; zeros] (padded to `size`) to its free input:
    returns that input and the sum."""
    source = builder.AddSystem(
        ConstantVectorSource(np.concatenate([offsets, np.zeros(size - len(offsets))]))
    )
    source.set_name(f"{name}.encoder_offsets")
    adder = builder.AddSystem(Adder(2, size))
    adder.set_name(f"{name}.encoder_error")
    builder.Connect(source.get_output_port(), adder.get_input_port(1))
    return adder.get_input_port(0), adder.get_output_port()
