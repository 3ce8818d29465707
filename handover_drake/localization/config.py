"""The in-hand localization's configuration: the MUPF's knobs as a plain dataclass."""

import dataclasses
import math

from handover_drake.errors import UserInputError


@dataclasses.dataclass
class MupfConfig:
    """Parameters of the MUPF. Defaults are tuned (scripts/bench_localization.py);
    :meth:`paper` gives the original's values (docs/references.md#mupf-parameters-of-the-original).
    """

    num_particles: int = 80
    """N. The paper uses 1200; a search region centred on the cloud and the refinement need
    fewer, and the cost is linear in N; fewer still lose views of the hardest shapes
    (docs/decisions.md, "The localizer's CPU time")."""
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
    after the filter; 0 disables the refinement. Two, because the MAP particle alone can
    refine to a local minimum several mm off that the second one's starts avoid (see
    docs/decisions.md, "Two refinement starts in the localizer")."""
    refine_iterations: int = 10
    """Ours: Gauss-Newton iterations per refined start."""
    refine_exact_iterations: int = 3
    """Ours: the refinement's last iterations that take the exact closest points; the ones
    before take the distance grid's (grid_spacing), which are within a fraction of a
    millimetre of them; all of them are exact without a grid, or when this is at least
    refine_iterations. With three, the five captured pipeline looks' estimates stay within
    0.05 mm ADD-S of the exact query's (docs/results.md, "Time per look within 0.5 s")."""
    refine_prune_after: int = 3
    """Ours: after this many Gauss-Newton iterations only the refine_keep most likely starts
    (Eqs. 6-7 with the free-space term) go on; the remaining iterations cost in proportion
    to the starts."""
    refine_keep: int | None = None
    """Ours: the starts kept after refine_prune_after iterations; None: all. Off by default:
    an object without symmetry has one right start of the 48, and after 3 iterations it is
    not always among the most likely (scripts/bench_localization.py, docs/decisions.md)."""
    free_space: bool = True
    """Ours: in the handover pipeline, keep the object out of the first hand's palm and the
    space behind it (station.hands.behind_palm, given to :meth:`localize` as hand_C); False:
    vision alone."""
    tactile: bool = False
    """Ours: in the handover pipeline, also fuse the first hand's fingertip contacts (its
    TactileSensor's points in H1, localization.system.TouchedPoints) as measurements with
    contact_noise. Off by default: in the one campaign measured it did not raise the success
    rate (see docs/decisions.md, "Tactile fusion stays off")."""
    outlier_share: float = 0.0
    """Ours: epsilon, the prior share of measurements that are not on the object (residual
    hand points, mixed pixels). Each point's proximity likelihood is the mixture
    (1 - epsilon) N(d; 0, sigma^2) + epsilon / outlier_range, so that a point far from the
    surface at a pose costs that pose at most log(epsilon / outlier_range) instead of
    d^2 / (2 sigma^2); 0 (the default): the paper's pure Gaussian. :meth:`robust` gives the
    measured robust settings, not the default until a campaign shows they keep the
    handover's success (docs/decisions.md, "The outlier mixture is not the default yet")."""
    outlier_range: float = 0.05
    """Ours: the outliers' distances to the surface are taken uniform on [0, outlier_range]
    (m); the hand's points lie within a few centimetres of the object it holds."""
    refine_noise_floor: float = 0.001
    """Ours: the least noise scale (m) of the refinement's outlier weights. Per start and
    Gauss-Newton iteration the scale is max(floor, 1.4826 median distance) of the
    measurements (a median absolute deviation, unaffected by up to half outliers), and each
    measurement's weight 1 / sigma^2 is multiplied by its inlier probability under the
    mixture of `refine_outlier_share` at that scale: at the converged pose the filter's
    5 mm would keep points 15 mm off at nearly full weight."""
    refine_outlier_share: float = 0.1
    """Ours: epsilon of the refinement's outlier weights (see refine_noise_floor) and of its
    choice of the result (the same mixture, at the view's noise scale), whatever the
    filter's outlier_share: at that scale a residual hand point 15 mm off costs a pose
    up to a hundred nats under the Gaussian, and pulls the refined pose several millimetres
    (docs/decisions.md, "Wrong modes of the stress set")."""
    choice_noise_floor: float = 0.002
    """Ours: the least noise scale (m) at which the refinement's choice compares its
    candidates (the view's own scale above it, see MemoryUnscentedParticleFilter
    ._choice_score). At 1 mm the choice on a campaign cloud (realistic, not Gaussian,
    noise) took candidates about 0.2 mm further off (docs/decisions.md, "Wrong modes of
    the stress set")."""
    refine_slide: float = 0.005
    """Ours: the best refined pose by the fit, and the best with the line-of-sight term when
    the camera's position is given, are each also moved by +- this (m) along each of their
    axes, refined again and compared with all the others by the same score; 0 disables it.
    A face can slide along the visible surface onto a local minimum a few millimetres off
    that no start of the first round leaves."""
    isolation_neighbours: int = 0
    """Ours: k of the isolation gate before the down-sampling; 0 (the default) disables it.
    A point whose k-th nearest cloud neighbour is more than isolation_ratio times the cloud's median
    k-th neighbour distance lies off any sampled surface and is dropped: farthest-point
    sampling would pick such points first and multiply their share several times."""
    isolation_ratio: float = 3.0
    """Ours: the ratio of the isolation gate (see isolation_neighbours)."""
    hand_noise: float = 1e-6
    """Ours: sigma^2 (m^2) of the free-space measurements, one per object surface sample in
    the hand's space at its depth (sigma = 1 mm: the palm does not yield)."""
    hand_samples: int = 1500
    """Ours: object surface samples of the free-space term (evenly spread; about 6 mm apart on
    a 19 cm object)."""
    grid_spacing: float | None = 0.0015
    """Ours: the filter's steps (unscented corrections, memory windows) read the distances
    and closest points from the mesh's signed distance on a grid this far apart (m;
    localization.model.DistanceGrid, within sqrt(3)/2 of it of the exact distance, far
    below sigma_p), five to ten times cheaper than the exact query; None, or a mesh that is
    not watertight: the exact query. So do the refinement's first iterations (see
    refine_exact_iterations); the choice of the result always uses the exact query."""
    grid_margin: float = 0.02
    """Ours: how far (m) the grid reaches beyond the mesh's bounding box; points farther out
    get the exact query (a few per cent of the filter's, in the pipeline's looks)."""

    def validate(self) -> None:
        """Raise UserInputError unless the free-space term has a positive variance and samples,
        the distance grid a positive spacing and a margin of at least 0, and the refinement
        no negative number of exact iterations, an outlier share in [0, 1), a slide of at
        least 0 and a positive floor of the choice's noise scale."""
        if (
            not 0.0 <= self.refine_outlier_share < 1.0
            or not self.refine_slide >= 0.0
            or not self.choice_noise_floor > 0.0
        ):
            raise UserInputError(
                f"localization.refine_outlier_share = {self.refine_outlier_share}, "
                f"refine_slide = {self.refine_slide}, choice_noise_floor = "
                f"{self.choice_noise_floor}: give a share in [0, 1), a slide (m) of at least 0"
                " and a positive floor (m)"
            )
        if self.hand_noise <= 0.0 or self.hand_samples < 1:
            raise UserInputError(
                f"localization.hand_noise = {self.hand_noise}, hand_samples = "
                f"{self.hand_samples}: give a positive variance and at least one sample"
            )
        if (
            (self.grid_spacing is not None and not self.grid_spacing > 0.0)
            or not self.grid_margin >= 0.0
            or self.refine_exact_iterations < 0
        ):
            raise UserInputError(
                f"localization.grid_spacing = {self.grid_spacing}, grid_margin = "
                f"{self.grid_margin}, refine_exact_iterations = {self.refine_exact_iterations}:"
                " give a positive spacing (or null for the exact query), a margin and a"
                " number of exact iterations of at least 0"
            )

    @classmethod
    def robust(cls) -> "MupfConfig":
        """Our outlier-robust settings (scripts/bench_localization.py): the mixture with a
        10 % outlier share and the isolation gate over 8 neighbours."""
        return cls(outlier_share=0.1, isolation_neighbours=8)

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
