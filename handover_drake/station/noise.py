"""Depth noise on the head camera (the scenario's noise.depth_std)."""

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import Context, LeafSystem
from pydrake.systems.sensors import ImageDepth32F

from handover_drake.station.camera import CameraConfig


class DepthNoise(LeafSystem):
    """Adds zero-mean Gaussian noise of `std` metres to every finite depth pixel.

    The noise of an image is drawn from a generator seeded by `seed` and the
    image's time stamp in milliseconds, so a run is reproducible and the
    noise is independent between frames. Ports: "depth_image" in and out.
    """

    def __init__(self, camera: CameraConfig, std: float, seed: int):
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
