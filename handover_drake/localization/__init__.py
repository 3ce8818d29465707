"""In-hand localization (paper Sec. 3.3): the Memory Unscented Particle Filter.

`mupf` is the numpy core, `model` the exact point-to-face distances of Eqs. 6-7,
`views` synthetic partial views and ADD-S for tests and the benchmark, `system`
the Drake LeafSystem `InHandLocalizer` (imported on its own, it needs pydrake).
"""

from handover_drake.localization.model import MeshDistanceModel
from handover_drake.localization.mupf import (
    MIN_POINTS,
    MemoryUnscentedParticleFilter,
    MupfConfig,
    MupfEstimate,
    downsample,
    split_finite,
)

__all__ = [
    "MIN_POINTS",
    "MemoryUnscentedParticleFilter",
    "MeshDistanceModel",
    "MupfConfig",
    "MupfEstimate",
    "downsample",
    "split_finite",
]
