"""Noise of the station: depth noise on the head camera (the scenario's noise.depth_std) and
the per-trial draws of the other NoiseConfig errors (calibration, encoders, object friction
and mass), applied by station.builder.build_station."""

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

NOISE_STREAM = 2017
"""Second word of the seed of the per-trial draws, keeping them apart from other seeded uses
of the scenario's seed."""


class DepthNoise(LeafSystem):
    """Adds zero-mean Gaussian noise of `std` metres to every finite depth pixel.

    The noise of an image is drawn from a generator seeded by `seed` and the
    image's time stamp in milliseconds, so a run is reproducible and the
    noise is independent between frames. Ports: "depth_image" in and out.
    """

    def __init__(self, camera: HeadCameraConfig, std: float, seed: int):
        super().__init__()
        self._std = std
        self._seed = seed
        blank = Value(ImageDepth32F(camera.width, camera.height))
        self.DeclareAbstractInputPort("depth_image", blank)
        self.DeclareAbstractOutputPort("depth_image", lambda: blank.Clone(), self._calc)

    def _calc(self, context: Context, output: Value) -> None:
        image = self.get_input_port().Eval(context)
        depth = np.array(image.data, copy=True)
        rng = np.random.default_rng([self._seed, int(round(context.get_time() * 1000))])
        finite = np.isfinite(depth)
        depth[finite] += rng.normal(0.0, self._std, size=int(finite.sum())).astype(np.float32)
        noisy = ImageDepth32F(image.width(), image.height())
        noisy.mutable_data[:] = depth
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


def draw_noise(noise: NoiseConfig, seed: int, joints: int) -> NoiseDraws:
    """The fixed errors of one trial, from `seed` (its own stream, `NOISE_STREAM`).

    The draws are made in a fixed order whatever the standard deviations, so
    changing one noise level leaves the others' draws of a seed unchanged.
    """
    rng = np.random.default_rng([seed, NOISE_STREAM])
    translation = rng.normal(0.0, 1.0, 3) * noise.calibration_translation_std
    rotation = rng.normal(0.0, 1.0, 3) * noise.calibration_rotation_std
    offsets = rng.normal(0.0, 1.0, joints) * noise.encoder_std
    friction, mass = 1.0 + rng.uniform(-1.0, 1.0, 2) * [
        noise.friction_variation, noise.mass_variation
    ]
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
