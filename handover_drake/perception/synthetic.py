"""Synthetic coloured clouds with known answers, for tests and benchmarks without the station.

A grey three-finger hand made of primitives (:func:`toy_hand`, palm box, two
capsule links per finger, fingertip spheres, in the hand frame H1) holds a
red box with a grey band (:func:`hand_and_box_scene`): the case where the
colour filter of Eq. 2 also drops object points and the kinematic filter
should not.
"""

import dataclasses

import numpy as np

from handover_drake.station.hand_shapes import HandShapes

HAND_RGB = (110, 110, 115)
OBJECT_RGB = (200, 40, 40)
BAND_RGB = (120, 120, 120)
HAND, OBJECT, BAND = 0, 1, 2

PALM_HALF_EXTENTS = (0.04, 0.045, 0.01)
LINK_LENGTHS = (0.03, 0.025)
LINK_RADIUS = 0.008
TIP_RADIUS = 0.009
# Finger bases on the palm's top face (x, y) and the direction (+1: +x, -1: -x) they extend in.
FINGER_BASES = ((0.04, -0.025, 1.0), (0.04, 0.025, 1.0), (-0.04, 0.0, -1.0))
TOY_HAND_JOINTS = 2 * len(FINGER_BASES)
TOY_HAND_GRASP = np.array([1.2, 0.6, 1.2, 0.6, 1.2, 0.6])


def toy_hand(q: np.ndarray) -> HandShapes:
    """The toy hand's shapes in H1 at joint angles q = (q1, q2) per finger (rad); each finger
    bends in its x-z plane, q = 0 straight out of the palm, pi/2 pointing up (+z)."""
    q = np.asarray(q, dtype=float).reshape(len(FINGER_BASES), 2)
    top = PALM_HALF_EXTENTS[2]
    starts, ends, tips = [], [], []
    for (x, y, sign), (q1, q2) in zip(FINGER_BASES, q, strict=True):
        joint = np.array([x, y, top])
        for length, angle in zip(LINK_LENGTHS, (q1, q1 + q2), strict=True):
            starts.append(joint)
            joint = joint + length * np.array([sign * np.cos(angle), 0.0, np.sin(angle)])
            ends.append(joint)
        tips.append(joint)
    return HandShapes(
        frame="H1",
        box_poses=np.eye(4)[None],
        box_half_extents=np.array([PALM_HALF_EXTENTS]),
        capsule_starts=np.array(starts),
        capsule_ends=np.array(ends),
        capsule_radii=np.full(len(starts), LINK_RADIUS),
        sphere_centers=np.array(tips),
        sphere_radii=np.full(len(tips), TIP_RADIUS),
    )


def _unit_vectors(n: int, rng: np.random.Generator) -> np.ndarray:
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def _count(area: float, spacing: float) -> int:
    return int(np.ceil(area / spacing**2))


def _box_surface(X_FB: np.ndarray, h: np.ndarray, spacing: float, rng) -> np.ndarray:
    face_areas = 4 * np.array([h[1] * h[2], h[0] * h[2], h[0] * h[1]])
    n = _count(2 * face_areas.sum(), spacing)
    axis = rng.choice(3, size=n, p=face_areas / face_areas.sum())
    local = rng.uniform(-h, h, size=(n, 3))
    local[np.arange(n), axis] = h[axis] * rng.choice([-1.0, 1.0], size=n)
    return local @ X_FB[:3, :3].T + X_FB[:3, 3]


def _capsule_surface(a: np.ndarray, b: np.ndarray, r: float, spacing: float, rng) -> np.ndarray:
    axis = b - a
    length = np.linalg.norm(axis)
    d = axis / length
    e1 = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    n = _count(2 * np.pi * r * length, spacing)
    t, phi = rng.uniform(0, 1, size=n), rng.uniform(0, 2 * np.pi, size=n)
    side = a + t[:, None] * axis + r * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    u = _unit_vectors(_count(4 * np.pi * r**2, spacing), rng)
    caps = np.where((u @ d < 0)[:, None], a, b) + r * u
    return np.concatenate([side, caps])


def sample_surface(shapes: HandShapes, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """Random points on the outer surface of the union of `shapes`, about one per
    spacing^2 of area (points of one shape inside another are dropped)."""
    parts = [np.zeros((0, 3))]
    for X_FB, h in zip(shapes.box_poses, shapes.box_half_extents, strict=True):
        parts.append(_box_surface(X_FB, h, spacing, rng))
    capsules = zip(shapes.capsule_starts, shapes.capsule_ends, shapes.capsule_radii, strict=True)
    for a, b, r in capsules:
        parts.append(_capsule_surface(a, b, r, spacing, rng))
    for c, r in zip(shapes.sphere_centers, shapes.sphere_radii, strict=True):
        parts.append(c + r * _unit_vectors(_count(4 * np.pi * r**2, spacing), rng))
    points = np.concatenate(parts)
    return points[shapes.signed_distance(points) > -1e-9]


@dataclasses.dataclass
class Scene:
    """A coloured cloud in H1 with the truth: label per point (HAND, OBJECT or BAND)."""

    points: np.ndarray
    colors: np.ndarray
    labels: np.ndarray
    hand: HandShapes


def hand_and_box_scene(
    rng: np.random.Generator,
    q: np.ndarray = TOY_HAND_GRASP,
    gap: float = 0.01,
    half_extents: tuple[float, float, float] = (0.025, 0.05, 0.03),
    band: tuple[float, float] = (-0.03, 0.0),
    spacing: float = 0.003,
) -> Scene:
    """The toy hand at q holding, `gap` above its palm, a red box with a grey band.

    The box (centred on the palm's axis) is grey where its local z lies in
    `band`. The default grasp keeps every finger more than 1 cm from the box.
    """
    hand = toy_hand(q)
    h = np.asarray(half_extents, dtype=float)
    X_HO = np.eye(4)
    X_HO[2, 3] = PALM_HALF_EXTENTS[2] + gap + h[2]
    box = HandShapes(box_poses=X_HO[None], box_half_extents=h[None])
    hand_points, box_points = sample_surface(hand, spacing, rng), sample_surface(box, spacing, rng)
    z_O = box_points[:, 2] - X_HO[2, 3]
    box_labels = np.where((z_O >= band[0]) & (z_O <= band[1]), BAND, OBJECT)
    labels = np.concatenate([np.full(len(hand_points), HAND), box_labels])
    palette = np.array([HAND_RGB, OBJECT_RGB, BAND_RGB], dtype=np.uint8)
    return Scene(
        points=np.concatenate([hand_points, box_points]),
        colors=palette[labels],
        labels=labels,
        hand=hand,
    )
