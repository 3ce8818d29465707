"""Precision grasps X_OH synthesized from an object's mesh alone (docs/references.md,
"Grasp synthesis from a mesh").

For our three-finger pinch (thumb against index and middle, :mod:`..station.hands`):
1. surface points p1 are drawn by area, each with its outward normal n1; a ray inward
   along -n1 finds the first exit p2 (normal n2). The pair is kept when the width
   |p2 - p1| is within the open hand's aperture less the avoidance margin on each side
   and n2 lies within the friction cone (half-angle atan mu) about the pinch axis -n1;
2. each pair is used both ways (thumb at p1 or at p2) and with `rolls` palm normals
   about the pinch axis, evenly spaced from the one toward the centre of mass; two rays
   beside the paired fingers' contact, one per finger, parallel to the axis, must find a
   patch no deeper than `flat_depth` from it;
3. each of these is placed at two depths: *palm*, the object's lowest point along the
   palm normal n over the palm's face (rays cast along n; a seed with nothing over the
   palm has no palm depth) at PALM_GAP plus the final pose's back-off from the palm (as
   :func:`..candidates.contact_pose` and :func:`..candidates.final_pose` place a palm
   grasp), and *fingertip*, the contact midpoint at the height where the closing
   fingertips meet a slab of the pair's width;
4. the open hand (:func:`..avoidance.hand_boxes`, the station's open posture) must keep off
   the object along the straight approach of `approach_z` along n and at the final pose;
   closed at its touching angles (first contact of each fingertip sphere with the mesh),
   the palm and proximal links must keep off it, each contact normal must lie in the
   friction cone about the pinch axis, the two paired contacts within `flat_depth` of each
   other along it, and the segments from the thumb's contact to each paired finger's must
   stay inside the object (no pinch across a gap, such as a handle and the body);
5. the grip must hold the weight: the rule of
   :func:`..grasp.controllers.required_grip_strength` with the centre of mass's distance
   from the pinch axis (a palm grasp: 0, the palm takes the moment, as the pose selection
   counts it) within `max_grip`;
6. grasps within `duplicate_distance` and `duplicate_angle` of an image of a kept one
   under the object's symmetry group are merged, and every kept grasp is returned with
   all its images (the candidate file's closure rule, :func:`..candidates.check_candidates`).

The result is a :class:`..candidates.CandidateSet` (no positions) plus per-candidate
touching angles, moment arms and contacts. Mesh queries (rays, signed distances,
closest points) use Open3D's RaycastingScene, imported when a query is first made.
"""

import dataclasses
import time

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from handover_drake.errors import UserInputError
from handover_drake.grasp.config import MAX_FIRST_GRIP
from handover_drake.grasp.controllers import required_grip_strength
from handover_drake.grasp.wiring import grip_shortfall
from handover_drake.objects import ObjectModel
from handover_drake.pose_selection.avoidance import (
    Boxes,
    hand_boxes,
)
from handover_drake.pose_selection.candidates import (
    POSE_TOLERANCE,
    R_O_H2,
    Candidate,
    CandidateConfig,
    CandidateSet,
    back_off_n,
)
from handover_drake.pose_selection.config import AvoidanceConfig
from handover_drake.pose_selection.kinematics import rotation_vectors
from handover_drake.station.hands import FINGERS, HandConfig, HandDirections
from handover_drake.station.mesh_queries import MeshQueries
from handover_drake.station.placement import (
    CONTACT_DEPTH,
    PALM_GAP,
    PALM_RAYS,
    fingertip_centers,
    palm_face_grid,
)

TOUCH_SAMPLES = 461
"""Proximal angles from joint_lower to joint_upper searched for first contact (the grid of
:func:`..station.placement.touching_angles`)."""
TOUCH_STRIDE = 10
"""The coarse pass takes every TOUCH_STRIDE-th angle, then the fine angles before it."""
SEGMENT_SAMPLES = 9
"""Points inside each thumb-to-finger contact segment tested for lying in the object."""
INSIDE_TOLERANCE = 0.001
"""m: a segment point this far outside the mesh still counts as inside (faceted surfaces)."""


@dataclasses.dataclass
class SynthesisConfig:
    """How grasps are sampled and filtered (SI units, rad).

    samples: surface points seeding pairs; rolls: palm normals per pair; min_width: the
    thinnest pair kept; flat_depth: how much deeper than the contact the paired fingers'
    patch may be (4.5 mm, the three-finger planner of docs/references.md); duplicates:
    closer than duplicate_distance and duplicate_angle (about a fingertip's width; 8 rolls
    are 45 deg apart); surface_points: object points the hand's boxes are tested against
    (plus as many mesh vertices at most); max_candidates: the most grasps returned, whole
    symmetry orbits; seed: of the sampling Generator.
    """

    samples: int = 300
    rolls: int = 8
    min_width: float = 0.004
    flat_depth: float = 0.0045
    duplicate_distance: float = 0.02
    duplicate_angle: float = np.radians(8.0)
    surface_points: int = 800
    max_grip: float = MAX_FIRST_GRIP
    """N: the most grip strength a pinch may need (the first hand's automatic cap,
    :data:`..grasp.config.MAX_FIRST_GRIP`)."""
    max_candidates: int = 400
    seed: int = 0


@dataclasses.dataclass
class SynthesisResult:
    """Synthesized grasps of one hand and how many seeds each stage kept.

    proximal (N, 3): touching angles per candidate (FINGERS order); moment_arm and
    finger_spread (N,) as :func:`..station.placement.pinch_geometry` (m); contacts_O
    (N, 3, 3): the contact points in O (thumb, index, middle); counts: stage name ->
    seeds left after it, in order, "seeds" first; seconds: wall time.
    """

    candidates: CandidateSet
    proximal: np.ndarray
    moment_arm: np.ndarray
    finger_spread: np.ndarray
    contacts_O: np.ndarray
    counts: dict[str, int]
    seconds: float


def open_aperture(hand: HandConfig, side: str, avoidance: AvoidanceConfig) -> float:
    """Gap (m) along f between the thumb's and the paired fingers' fingertip spheres in the
    open posture (avoidance.second_proximal, second_distal): the widest object they span."""
    d = HandDirections.of(side)
    tips = np.array([
        fingertip_centers(hand, side, finger, np.array([avoidance.second_proximal]),
                          avoidance.second_distal)[0] for finger in FINGERS
    ])
    f = tips @ d.f
    return float(min(f[1], f[2]) - f[0] - 2.0 * hand.fingertip_radius)


def max_pinch_width(hand: HandConfig, side: str, avoidance: AvoidanceConfig) -> float:
    """The widest pair (m) a pinch is synthesized for: the open aperture less the avoidance
    margin on each side (the open fingers must pass the object's sides on the approach)."""
    return open_aperture(hand, side, avoidance) - 2.0 * avoidance.margin


def touch_grid(hand: HandConfig, side: str, distal: float) -> tuple[np.ndarray, np.ndarray]:
    """The proximal angles searched for first contact (TOUCH_SAMPLES,) and the fingertip
    sphere centres in H at each, per finger: (3, TOUCH_SAMPLES, 3)."""
    angles = np.linspace(hand.joint_lower, hand.joint_upper, TOUCH_SAMPLES)
    return angles, np.stack([fingertip_centers(hand, side, finger, angles, distal)
                             for finger in FINGERS])


def touching_indices(
    queries: MeshQueries, hand: HandConfig, centers_H: np.ndarray, X_OH: np.ndarray
) -> np.ndarray:
    """Index into :func:`touch_grid` of the first angle at which each finger's fingertip
    sphere reaches the mesh, for poses X_OH (S, 4, 4): (S, 3), -1 where a finger reaches
    it at no coarse angle.

    The rule of :func:`..station.placement.touching_angles` on the same angle grid, coarse
    pass then the fine angles before the first coarse reach, vectorized over poses."""
    R, p = X_OH[:, :3, :3], X_OH[:, None, None, :3, 3]
    radius = hand.fingertip_radius - CONTACT_DEPTH
    coarse = np.arange(0, TOUCH_SAMPLES, TOUCH_STRIDE)
    points = np.einsum("sij,faj->sfai", R, centers_H[:, coarse]) + p
    reach = queries.signed_distance(points) <= radius  # (S, 3, C)
    any_reach = reach.any(axis=2)
    first = coarse[np.argmax(reach, axis=2)]  # (S, 3)
    fine = np.maximum(first - TOUCH_STRIDE + 1, 0)[..., None] + np.arange(TOUCH_STRIDE)
    fine = np.minimum(fine, first[..., None])  # (S, 3, stride), ends at first
    finger = np.arange(3)[None, :, None]
    points = np.einsum("sij,sfaj->sfai", R, centers_H[finger, fine]) + p
    reach_fine = queries.signed_distance(points) <= radius
    index = np.take_along_axis(fine, np.argmax(reach_fine, axis=2)[..., None], axis=2)[..., 0]
    return np.where(any_reach, index, -1)


def _slab_height(hand: HandConfig, side: str, width: np.ndarray, distal: float) -> np.ndarray:
    """n (m, in H) at which the closing thumb and paired fingers meet a slab `width` wide
    centred between them, averaged over the three fingers: (W,)."""
    d = HandDirections.of(side)
    angles = np.linspace(hand.joint_lower, hand.joint_upper, TOUCH_SAMPLES)
    center_f = 0.5 * (hand.thumb_base_f + hand.finger_base_f)
    heights = []
    for finger in FINGERS:
        tips = fingertip_centers(hand, side, finger, angles, distal)
        sign = -1.0 if finger == "thumb" else 1.0
        gap = sign * (tips @ d.f - center_f) - hand.fingertip_radius  # half-gap at each angle
        # The first angle whose half-gap is at most width / 2 (the gap shrinks as it closes).
        inside = gap[None, :] <= 0.5 * width[:, None]
        k = np.argmax(inside, axis=1)
        heights.append((tips @ d.n)[k])
    return np.mean(heights, axis=0)


def _lowest_over_palm(queries: MeshQueries, hand: HandConfig, side: str, R_OH: np.ndarray,
                      centre: np.ndarray, center_f: float, lowest: np.ndarray) -> np.ndarray:
    """Per seed, the object's lowest point along the palm normal n (O's projection on R_OH n,
    m) over the palm's face, with the pinch centre `centre` (S, 3) at center_f along f: the
    first hits of PALM_RAYS x PALM_RAYS rays cast along n from below the whole object
    (`lowest`, (S,)) across the face, so that a long object's end beside the palm does not
    hold the rest off it; nan when no ray meets the object (nothing lies over the palm)."""
    d = HandDirections.of(side)
    f, t = palm_face_grid(hand, PALM_RAYS)
    f_O, t_O, n_O = (R_OH @ v for v in (d.f, d.t, d.n))
    below = lowest - np.einsum("si,si->s", n_O, centre) - 0.01
    origins = (centre[:, None] + (f - center_f)[None, :, None] * f_O[:, None]
               + t[None, :, None] * t_O[:, None] + below[:, None, None] * n_O[:, None])
    distance, _ = queries.cast(origins, np.broadcast_to(n_O[:, None], origins.shape))
    first = np.min(distance, axis=1)
    return np.where(np.isfinite(first), lowest - 0.01 + first, np.nan)


def _sample_surface(mesh, count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Points drawn uniformly by area and their faces' outward normals: (count, 3) each."""
    area = np.asarray(mesh.area_faces, dtype=float)
    face = rng.choice(len(area), size=count, p=area / area.sum())
    u, v = rng.random((2, count))
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    triangles = np.asarray(mesh.triangles)[face]
    points = (triangles[:, 0] + u[:, None] * (triangles[:, 1] - triangles[:, 0])
              + v[:, None] * (triangles[:, 2] - triangles[:, 0]))
    return points, np.asarray(mesh.face_normals, dtype=float)[face]


def _perpendicular_basis(axis: np.ndarray, toward: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (S, 3) completing each unit axis (S, 3) to a right-handed basis, the
    first along `toward` (S, 3) less its part along the axis where that is at least 1 mm
    long, else along the coordinate axis least aligned with it."""
    helper = np.eye(3)[np.argmin(np.abs(axis), axis=1)]
    across = toward - axis * np.einsum("si,si->s", toward, axis)[:, None]
    b1 = np.where(np.linalg.norm(across, axis=1, keepdims=True) >= 1e-3, across,
                  np.cross(axis, helper))
    b1 /= np.linalg.norm(b1, axis=1, keepdims=True)
    return b1, np.cross(axis, b1)


def antipodal_pairs(
    queries: MeshQueries, mesh, mu: float, samples: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs (p1, p2, width) with p2 the first exit of the ray from p1 along -n1 and n2
    within the friction cone about -n1: (K, 3), (K, 3), (K,)."""
    p1, n1 = _sample_surface(mesh, samples, rng)
    inset = 1e-5
    t, n2 = queries.cast(p1 - inset * n1, -n1)
    hit = np.isfinite(t)
    p2 = p1 - (t + inset)[:, None] * n1
    cone = (np.einsum("ij,ij->i", n2, -n1) >= np.cos(np.arctan(mu))) & hit
    return p1[cone], p2[cone], (t + inset)[cone]


def _sweep_hits(points_H: np.ndarray, boxes: Boxes, direction: np.ndarray,
                length: float) -> np.ndarray:
    """Whether any point (S, P, 3) of a pose, moved along the unit H axis `direction` by
    0..length, enters any box (B): (S,). A fixed point's path in the frame of a hand that
    advances by `length` along -direction to the pose (the slab test on each box's three
    axes), tested only for points within the boxes' bounds across `direction`."""
    corners = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
    box_corners = boxes.centers[:, None] + np.einsum("bij,bcj->bci", boxes.rotations,
                                                     corners[None] * boxes.half[:, None])
    lower, upper = box_corners.min(axis=(0, 1)), box_corners.max(axis=(0, 1))
    lower = lower - length * np.clip(direction, 0.0, None)
    upper = upper - length * np.clip(direction, None, 0.0)
    pose, point = np.nonzero(np.all((points_H >= lower) & (points_H <= upper), axis=-1))
    q = (points_H[pose, point][:, None] - boxes.centers[None]) [:, :, None] @ boxes.rotations[None]
    q = q[:, :, 0]  # (N, B, 3): each candidate point in each box's axes
    d = (direction @ boxes.rotations)[None]  # (1, B, 3)
    h = boxes.half[None]
    parallel = np.abs(d) < 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-h - q) / d, (h - q) / d
    inside = np.abs(q) <= h
    lo = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    hi = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    enter, leave = lo.max(axis=-1), hi.min(axis=-1)
    hit = np.any((enter <= leave) & (leave >= 0.0) & (enter <= length), axis=1)
    return np.bincount(pose[hit], minlength=len(points_H)) > 0


def _points_in_boxes(points_H: np.ndarray, boxes: Boxes) -> np.ndarray:
    """Whether any point (S, P, 3) lies in any of its pose's boxes (S, B, ...): (S,)."""
    q = (points_H[:, None] - boxes.centers[:, :, None]) @ boxes.rotations  # (S, B, P, 3)
    return np.any(np.all(np.abs(q) <= boxes.half[:, :, None], axis=-1), axis=(1, 2))


def _in_hand(X_OH: np.ndarray, points_O: np.ndarray) -> np.ndarray:
    """points_O (P, 3) in each hand frame of X_OH (S, 4, 4): (S, P, 3)."""
    return (points_O[None] - X_OH[:, None, :3, 3]) @ X_OH[:, :3, :3]


def _orbit_distance(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation distance (m) and rotation angle (rad) between poses X (..., 4, 4) and Y."""
    distance = np.linalg.norm(X[..., :3, 3] - Y[..., :3, 3], axis=-1)
    R = np.swapaxes(X[..., :3, :3], -1, -2) @ Y[..., :3, :3]
    angle = np.linalg.norm(rotation_vectors(R.reshape(-1, 3, 3)), axis=1)
    return distance, angle.reshape(R.shape[:-2])


def _symmetry_transforms(model: ObjectModel) -> np.ndarray:
    """The symmetry group as homogeneous transforms (K, 4, 4), identity first."""
    rotations = model.symmetry_rotations()
    T = np.tile(np.eye(4), (len(rotations), 1, 1))
    T[:, :3, :3] = rotations
    return T


def _coarse_classes(X_OH: np.ndarray, T: np.ndarray, cell: float, angle: float) -> np.ndarray:
    """A class label per pose (S,): poses whose grid cells (position `cell` m, hand axes f
    and n in steps of `angle` rad) agree for some symmetry image share it. Labels are the
    smallest cell hash over the pose's images."""
    images = T[None] @ X_OH[:, None]  # (S, K, 4, 4)
    key = np.concatenate([
        np.round(images[..., :3, 3] / cell),
        np.round(images[..., :3, 0] / angle),
        np.round(images[..., :3, 2] / angle),
    ], axis=-1).astype(np.int64)  # (S, K, 9)
    weights = np.array([(1_000_003 ** i) % (2**61 - 1) for i in range(key.shape[-1])],
                       dtype=np.int64)
    return np.min(np.sum(key * weights, axis=-1), axis=1)


def synthesize(
    model: ObjectModel,
    side: str,
    hand: HandConfig | None = None,
    config: SynthesisConfig | None = None,
    avoidance: AvoidanceConfig | None = None,
    candidate_config: CandidateConfig | None = None,
) -> SynthesisResult:
    """Grasps X_OH of the hand `side` on the object, as final poses (module docstring).

    counts["seeds"] is samples x 2 ways x rolls x 2 depths; each later count is of the
    seeds left. Seeds that fall in the same coarse cell (the duplicate tolerance's size)
    under the symmetry group are checked once, the one with the centre of mass nearest
    the planned pinch line first."""
    start = time.perf_counter()
    hand = hand or HandConfig()
    config = config or SynthesisConfig()
    avoidance = avoidance or AvoidanceConfig()
    candidate_config = candidate_config or CandidateConfig()
    rng = np.random.default_rng(config.seed)
    mesh = model.mesh
    mu, mass, com = model.spec.friction, model.spec.mass, model.center_of_mass
    d = HandDirections.of(side)
    cos_cone = np.cos(np.arctan(mu))
    queries = MeshQueries(mesh.vertices, mesh.faces)
    T = _symmetry_transforms(model)
    counts = {"seeds": config.samples * 2 * config.rolls * 2}

    # 1. antipodal pairs within the aperture, both ways, rolls.
    p1, p2, width = antipodal_pairs(queries, mesh, mu, config.samples, rng)
    fits = (width <= max_pinch_width(hand, side, avoidance)) & (width >= config.min_width)
    thumb = np.repeat(np.concatenate([p1[fits], p2[fits]]), config.rolls, axis=0)
    fingers = np.repeat(np.concatenate([p2[fits], p1[fits]]), config.rolls, axis=0)
    width = np.repeat(np.concatenate([width[fits], width[fits]]), config.rolls)
    f_O = fingers - thumb
    f_O /= np.linalg.norm(f_O, axis=1, keepdims=True)
    b1, b2 = _perpendicular_basis(f_O, com - 0.5 * (thumb + fingers))
    roll = np.tile(2.0 * np.pi * np.arange(config.rolls) / config.rolls, 2 * fits.sum())
    R_OH = R_O_H2(side, np.cos(roll)[:, None] * b1 + np.sin(roll)[:, None] * b2, f_O)
    counts["within aperture and friction cone"] = 2 * len(R_OH)
    # 2. the paired fingers' patch: a ray beside each finger, parallel to the pinch axis.
    beside = 0.5 * hand.finger_spacing_t * np.stack([R_OH @ d.t, -(R_OH @ d.t)], axis=1)
    back = 2.0 * hand.fingertip_radius
    origins = fingers[:, None] + back * f_O[:, None] + beside
    depth, normals = queries.cast(origins, np.broadcast_to(-f_O[:, None], origins.shape))
    flat = np.all(np.abs(depth - back) <= config.flat_depth, axis=1)
    flat &= np.all(np.einsum("sfi,si->sf", normals, f_O) >= cos_cone, axis=1)
    R_OH, thumb, fingers, width = R_OH[flat], thumb[flat], fingers[flat], width[flat]
    # 3. palm and fingertip depths.
    centre = 0.5 * (thumb + fingers)
    n_in_O = R_OH @ d.n
    palm_face = hand.palm_half_extents[2] + PALM_GAP + back_off_n(candidate_config, False)
    center_f = 0.5 * (hand.thumb_base_f + hand.finger_base_f)
    lowest = _lowest_over_palm(queries, hand, side, R_OH, centre, center_f,
                               np.min(np.einsum("si,pi->sp", n_in_O, mesh.vertices), axis=1))
    heights = [palm_face + np.einsum("si,si->s", n_in_O, centre) - lowest,
               _slab_height(hand, side, width, avoidance.second_distal)]
    X_OH = np.tile(np.eye(4), (2 * len(R_OH), 1, 1))
    X_OH[:, :3, :3] = np.concatenate([R_OH, R_OH])
    p_H = center_f * d.f[None] + np.concatenate(heights)[:, None] * d.n[None]
    X_OH[:, :3, 3] = np.concatenate([centre, centre]) - np.einsum("sij,sj->si", X_OH[:, :3, :3],
                                                                    p_H)
    fingertip = np.repeat([False, True], len(R_OH))
    counts["fingers' patch flat"] = len(X_OH)
    over_palm = np.isfinite(X_OH[:, :3, 3]).all(axis=1)
    X_OH, fingertip = X_OH[over_palm], fingertip[over_palm]
    counts["palm depths over the palm"] = len(X_OH)
    # Near-identical seeds once, the centre of mass nearest the planned pinch line first.
    line = np.concatenate([thumb, thumb])[over_palm]
    axis = np.concatenate([f_O[flat], f_O[flat]])[over_palm]
    planned_arm = np.linalg.norm(np.cross(com - line, axis), axis=1)
    order = np.argsort(planned_arm, kind="stable")
    classes = _coarse_classes(X_OH[order], T, config.duplicate_distance,
                              config.duplicate_angle)
    _, first = np.unique(classes, return_index=True)
    pick = order[np.sort(first)]
    X_OH, fingertip = X_OH[pick], fingertip[pick]
    counts["distinct"] = len(X_OH)

    # 4. the open hand on the approach and at the final pose.
    surface, _ = _sample_surface(mesh, config.surface_points, rng)
    vertices = np.unique(mesh.vertices, axis=0)
    if len(vertices) > config.surface_points:
        vertices = vertices[rng.choice(len(vertices), config.surface_points, replace=False)]
    points_O = np.concatenate([vertices, surface])
    open_boxes = hand_boxes(hand, side, np.full(3, avoidance.second_proximal),
                            np.full(3, avoidance.second_distal), avoidance.margin)
    clear = np.ones(len(X_OH), bool)
    for chunk in np.array_split(np.arange(len(X_OH)), max(1, len(X_OH) // 100)):
        clear[chunk] = ~_sweep_hits(_in_hand(X_OH[chunk], points_O), open_boxes, d.n,
                                    candidate_config.approach_z)
    centres_O = (np.einsum("sij,bj->sbi", X_OH[:, :3, :3], open_boxes.centers)
                 + X_OH[:, None, :3, 3])
    clear &= ~np.any(queries.signed_distance(centres_O) < 0.0, axis=1)
    X_OH, fingertip = X_OH[clear], fingertip[clear]
    counts["open hand clear"] = len(X_OH)

    # 5. the closed hand: every fingertip reaches, palm and proximal links clear.
    angles, centers_H = touch_grid(hand, side, avoidance.second_distal)
    index = touching_indices(queries, hand, centers_H, X_OH)
    reach = np.all(index >= 0, axis=1)
    X_OH, fingertip, index = X_OH[reach], fingertip[reach], index[reach]
    link = np.array([1, 3, 5])  # hand_boxes' order: palm, then each finger's two links
    centers, rotations, half = (np.zeros((TOUCH_SAMPLES, 3, 3)), np.zeros((TOUCH_SAMPLES, 3, 3, 3)),
                                np.zeros((TOUCH_SAMPLES, 3, 3)))
    for u in np.unique(index):
        boxes = hand_boxes(hand, side, np.full(3, angles[u]), np.full(3, avoidance.second_distal),
                           0.0)
        centers[u], rotations[u], half[u] = boxes.centers[link], boxes.rotations[link], (
            boxes.half[link])
    finger = np.arange(3)[None]
    S = len(index)
    closed = Boxes(  # the palm and the proximal links at the touching angles: (S, 4, ...)
        np.concatenate([np.broadcast_to(open_boxes.centers[:1], (S, 1, 3)),
                        centers[index, finger]], axis=1),
        np.concatenate([np.broadcast_to(open_boxes.rotations[:1], (S, 1, 3, 3)),
                        rotations[index, finger]], axis=1),
        np.concatenate([np.broadcast_to(open_boxes.half[:1] - avoidance.margin, (S, 1, 3)),
                        half[index, finger]], axis=1),
    )
    free = ~_points_in_boxes(_in_hand(X_OH, points_O), closed)
    X_OH, fingertip, index = X_OH[free], fingertip[free], index[free]
    counts["closed hand reaches, palm and links clear"] = len(X_OH)
    # Contacts: in the friction cone, the paired ones level, the pinch inside the object.
    tips_H = centers_H[finger, index]  # (S, 3, 3)
    tips_O = np.einsum("sij,sfj->sfi", X_OH[:, :3, :3], tips_H) + X_OH[:, None, :3, 3]
    contacts, contact_normals = queries.closest(tips_O)
    pinch = 0.5 * (contacts[:, 1] + contacts[:, 2]) - contacts[:, 0]
    pinch /= np.maximum(np.linalg.norm(pinch, axis=1, keepdims=True), 1e-12)
    good = np.einsum("si,si->s", contact_normals[:, 0], -pinch) >= cos_cone
    good &= np.all(np.einsum("sfi,si->sf", contact_normals[:, 1:], pinch) >= cos_cone, axis=1)
    good &= np.abs(np.einsum("si,si->s", contacts[:, 1] - contacts[:, 2], pinch)) <= (
        config.flat_depth)
    s = np.linspace(0.0, 1.0, SEGMENT_SAMPLES + 2)[None, None, 1:-1, None]
    segments = contacts[:, :1, None] + s * (contacts[:, 1:, None] - contacts[:, :1, None])
    good &= np.all(queries.signed_distance(segments) <= INSIDE_TOLERANCE, axis=(1, 2))
    X_OH, fingertip, index, tips_O, contacts = (
        v[good] for v in (X_OH, fingertip, index, tips_O, contacts))
    counts["contacts in friction cone, level, inside"] = len(X_OH)

    # 6. the weight: pinch_geometry's moment arm and spread from the fingertip centres.
    tip_axis = 0.5 * (tips_O[:, 1] + tips_O[:, 2]) - tips_O[:, 0]
    tip_axis /= np.linalg.norm(tip_axis, axis=1, keepdims=True)
    arm = np.linalg.norm(np.cross(com - tips_O[:, 0], tip_axis), axis=1)
    spread = np.linalg.norm(tips_O[:, 1] - tips_O[:, 2], axis=1)
    grip = np.array([
        required_grip_strength(mass, mu, a if tip else 0.0, max(w, 1e-6))
        for a, w, tip in zip(arm, spread, fingertip, strict=True)
    ])
    holds = np.flatnonzero(grip <= config.max_grip)
    counts["grip holds the weight"] = len(holds)
    # Palm and fingertip grasps taken in turn, each kind by the grip it needs.
    by_grip = holds[np.argsort(grip[holds], kind="stable")]
    rank = np.zeros(len(X_OH), int)
    for kind in (False, True):
        of_kind = by_grip[fingertip[by_grip] == kind]
        rank[of_kind] = np.arange(len(of_kind))
    order = by_grip[np.lexsort((fingertip[by_grip], rank[by_grip]))]

    # 7. merge duplicates under the symmetry group; every kept grasp with all its images.
    kept = np.zeros((0, 4, 4))
    candidates: list[Candidate] = []
    rows: list[int] = []
    for j in order:
        images = T @ X_OH[j]
        distance, angle = _orbit_distance(images[:, None], kept[None])
        if np.any((distance < config.duplicate_distance) & (angle < config.duplicate_angle)):
            continue
        distinct: list[int] = []
        for k, image in enumerate(images):
            if not any(np.max(np.abs(image - images[m])) < POSE_TOLERANCE for m in distinct):
                distinct.append(k)
        if len(candidates) + len(distinct) > config.max_candidates:
            break
        base = len(candidates)
        kind = "tip" if fingertip[j] else "palm"
        for k in distinct:
            pose = RigidTransform(images[k])
            candidates.append(Candidate(
                name=f"{kind}{base}/{k}", base=base, symmetry=k,
                xyz=[float(v) for v in pose.translation()],
                rpy=[float(v) for v in RollPitchYaw(pose.rotation()).vector()],
                fingertip=bool(fingertip[j]),
            ))
            rows.append(j)
        kept = np.concatenate([kept, images[distinct]])
    counts["after merging under symmetry"] = len(candidates)
    rows_a = np.array(rows, int)
    symmetry = np.array([c.symmetry for c in candidates], int)
    contacts_O = np.einsum("sij,sfj->sfi", T[symmetry, :3, :3], contacts[rows_a])
    return SynthesisResult(
        candidates=CandidateSet(model.name, side, candidate_config, [], candidates),
        proximal=angles[index[rows_a]].reshape(-1, 3), moment_arm=arm[rows_a],
        finger_spread=spread[rows_a], contacts_O=contacts_O.reshape(-1, 3, 3), counts=counts,
        seconds=time.perf_counter() - start,
    )


SECOND_POOL = 4000
"""Most second-hand grasps synthesized (whole symmetry orbits) for the pose selection: the
least-grip grasps come first and sit near the centre of mass, where the first hand often
holds the object, and a round object's orbit has 24 images."""


def _other(side: str) -> str:
    return "right" if side == "left" else "left"


def second_hand_candidates(
    model: ObjectModel, first_hand: str, hand: HandConfig | None = None,
    avoidance: AvoidanceConfig | None = None, config: SynthesisConfig | None = None,
) -> CandidateSet:
    """The synthesized candidates of the second hand (`--candidates synth`): up to
    SECOND_POOL grasps synthesized, in the synthesis's order, none dropped for the first
    hand (the pose selection screens it at the estimated pose); a one-line UserInputError
    when none is synthesized."""
    hand = hand or HandConfig()
    avoidance = avoidance or AvoidanceConfig()
    config = config or SynthesisConfig()
    pool = dataclasses.replace(config, max_candidates=max(config.max_candidates, SECOND_POOL))
    result = synthesize(model, _other(first_hand), hand, pool, avoidance)
    if not result.candidates.candidates:
        raise UserInputError(
            f"{model.yaml_path}: cannot be handed over: no grasp of the {_other(first_hand)} "
            f"hand passes the synthesis ({result.counts})")
    return result.candidates


def narrowest_graspable_width(
    model: ObjectModel, config: SynthesisConfig | None = None
) -> float:
    """The narrowest width (m) of an antipodal pair within the friction cone (step 1 of the
    module docstring, any width); the object's least extent along its convex hull's face
    normals when no pair is found."""
    config = config or SynthesisConfig()
    mesh = model.mesh
    queries = MeshQueries(mesh.vertices, mesh.faces)
    _, _, width = antipodal_pairs(queries, mesh, model.spec.friction, config.samples,
                                  np.random.default_rng(config.seed))
    width = width[width >= config.min_width]
    if len(width):
        return float(width.min())
    hull = mesh.convex_hull
    return float(np.ptp(hull.vertices @ hull.face_normals.T, axis=0).min())


def cannot_hand_over(
    model: ObjectModel, side: str = "right", hand: HandConfig | None = None,
    config: SynthesisConfig | None = None, avoidance: AvoidanceConfig | None = None,
) -> str:
    """Why no pinch of the hand can hold the object, in one line ('' when one may): a weight
    the grip cannot hold even at the centre of mass (:func:`..grasp.wiring.grip_shortfall`
    with config.max_grip), or no graspable width within the aperture."""
    hand = hand or HandConfig()
    config = config or SynthesisConfig()
    avoidance = avoidance or AvoidanceConfig()
    shortfall = grip_shortfall(model, config.max_grip)
    if shortfall:
        return f"{model.name}: its {shortfall}"
    narrowest = narrowest_graspable_width(model, config)
    aperture = max_pinch_width(hand, side, avoidance)
    if narrowest > aperture:
        return (f"{model.name}: its narrowest graspable width is {1000 * narrowest:.0f} mm, "
                f"wider than the hand's {1000 * aperture:.0f} mm pinch")
    return ""


def check_graspable(model: ObjectModel, side: str = "right",
                    hand: HandConfig | None = None) -> None:
    """Raise a one-line UserInputError when :func:`cannot_hand_over` gives a reason."""
    reason = cannot_hand_over(model, side, hand)
    if reason:
        raise UserInputError(f"{model.yaml_path}: cannot be handed over: {reason}")
