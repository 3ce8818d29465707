"""The in-hand localization's configuration: the MUPF's knobs as a plain dataclass."""

import dataclasses
import math

from handover_drake.errors import UserInputError


@dataclasses.dataclass
class MupfConfig:
    """Parameters of the MUPF. Defaults are tuned (scripts/bench_localization.py);
    :meth:`paper` gives the original's values (reference facts, "MUPF").
    """

    num_particles: int = 80
    """N. The paper uses 1200; a search region centred on the cloud and the refinement need
    fewer, and the cost is linear in N."""
    num_measurements: int = 100
    """L, the cloud is down-sampled to L points (farthest-point sampling)."""
    memory: int | None = 15
    """m, the window of recent measurements in the weights; None: all so far (the paper's
    m = L). The cost of the weights is N m L distance queries; with farthest-point ordered
    measurements the 15 most recent still cover the whole visible surface."""
    process_noise: list[float] = dataclasses.field(
        default_factory=lambda: [1e-6, 1e-6, 1e-6, 1e-4, 1e-4, 1e-4]
    )
    """diag Q of the artificial noise of Eq. 5 (m^2, rad^2)."""
    measurement_noise: float = 2.5e-5
    """R = sigma_p^2 of the proximity likelihood, Eq. 7, and of the unscented correction
    (m^2); sigma_p = 5 mm. The paper's 2 cm cannot tell a bottle upside down from upright."""
    contact_noise: float = 1e-4
    """sigma_p^2 for tactile contact points (m^2); fingertip contacts are sharper than vision."""
    initial_covariance: list[float] = dataclasses.field(
        default_factory=lambda: [4e-4, 4e-4, 4e-4, 0.25, 0.25, 0.25]
    )
    """diag P0 of every particle's unscented filter (m^2, rad^2)."""
    alpha: float = 1.0
    """Unscented transform spread."""
    kappa: float = 2.0
    """Unscented transform secondary scaling."""
    beta: float = 30.0
    """Unscented transform prior-knowledge term (weights the central sigma point's covariance)."""
    resample_threshold: float = 0.05
    """Resample (systematic) when N_eff < N * resample_threshold; the paper's N / 20."""
    search_half_size: float | None = None
    """Half-size (m) of the initial position box around the cloud centroid; None: radius of
    the object. Orientations are uniform on SO(3)."""
    refine_candidates: int = 2
    """Ours: number of best distinct particles refined by ICP (each from 24 orientations)
    after the filter; 0 disables the refinement. From the MAP particle alone, one
    realistic-noise campaign cloud of the mustard bottle refined to 6.4 mm off (ADD-S)
    within refine_iterations; the second particle's starts reach the true pose."""
    refine_iterations: int = 10
    """Ours: Gauss-Newton iterations per refined start."""
    free_space: bool = True
    """Ours: in the handover pipeline, keep the object out of the first hand's palm and the
    space behind it (station.hands.behind_palm, given to :meth:`localize` as hand_C); False:
    vision alone."""
    tactile: bool = False
    """Ours: in the handover pipeline, also fuse the first hand's fingertip contacts (its
    TactileSensor's points in H1, localization.system.TouchedPoints) as measurements with
    contact_noise. Off by default: with it, the realistic-noise campaign's 80 trials of
    Table 3's cells with stabilization succeeded in 73, against 75 without, with the hand
    registration of commit 972b18e (README)."""
    hand_noise: float = 1e-6
    """Ours: sigma^2 (m^2) of the free-space measurements, one per object surface sample in
    the hand's space at its depth (sigma = 1 mm: the palm does not yield)."""
    hand_samples: int = 1500
    """Ours: object surface samples of the free-space term (evenly spread, about 6 mm apart
    on the mustard bottle)."""

    def validate(self) -> None:
        """Raise UserInputError unless the free-space term has a positive variance and samples."""
        if self.hand_noise <= 0.0 or self.hand_samples < 1:
            raise UserInputError(
                f"localization.hand_noise = {self.hand_noise}, hand_samples = "
                f"{self.hand_samples}: give a positive variance and at least one sample"
            )

    @classmethod
    def paper(cls) -> "MupfConfig":
        """The original implementation's parameters, without our refinement."""
        return cls(
            num_particles=1200,
            memory=None,
            measurement_noise=4e-4,
            process_noise=[1e-4, 1e-4, 1e-4, 1e-2, 1e-2, 1e-2],
            initial_covariance=[0.04, 0.04, 0.04, math.pi**2, (math.pi / 2) ** 2, math.pi**2],
            search_half_size=0.2,
            refine_candidates=0,
        )
