"""Finger avoidance: the two hands as enveloping boxes, tested by separating axes.

The paper's failures on objects about the size of the hand come from the second hand
blocking the first (Sec. 4, Table 4, "fingers overlapping"); its suggested fix is a finger
avoidance. Each hand
is enveloped by oriented boxes in its frame H: the palm box, and one box per
finger link (proximal; distal with its fingertip sphere) at given joint
angles, inflated by a margin. A candidate is rejected when any box of the
second hand, at the final pose or at one of the poses on the straight
approach from the waypoint (:func:`..candidates.approach_pose`), overlaps a
box of the first hand.

Pure numpy: boxes are (centers (B, 3), rotations (B, 3, 3), half extents
(B, 3)); :func:`boxes_overlap` is the 15-axis separating-axis test of
Gottschalk et al. broadcast over any number of box pairs.
"""

import dataclasses

import numpy as np

from handover_drake.station.hands import (
    FINGERS,
    HandConfig,
    HandDirections,
    finger_base,
    flexion_axis,
)

PARALLEL_EPS = 1e-9
SPHERE_SLACK = 1e-4  # m: bounding spheres farther apart than this cannot hide an overlap


@dataclasses.dataclass
class Boxes:
    """Oriented boxes in one frame: centers (B, 3), rotations (B, 3, 3), half (B, 3)."""

    centers: np.ndarray
    rotations: np.ndarray
    half: np.ndarray


def _rotate(axis: np.ndarray, angle: float, vector: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return vector * c + np.cross(axis, vector) * s + axis * axis.dot(vector) * (1 - c)


def _link_box(start: np.ndarray, direction: np.ndarray, axis: np.ndarray, length: float,
              radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rotation = np.column_stack([axis, np.cross(direction, axis), direction])
    return start + 0.5 * length * direction, rotation, np.array([radius, radius, 0.5 * length])


def hand_boxes(
    hand: HandConfig, side: str, proximal: np.ndarray, distal: np.ndarray, margin: float
) -> Boxes:
    """Palm and finger-link boxes of one hand in H at the given joint angles (FINGERS order)."""
    d = HandDirections.of(side)
    palm = np.array(hand.palm_half_extents)
    items = [(np.zeros(3), np.column_stack([d.f, d.t, np.cross(d.f, d.t)]), palm)]
    for k, finger in enumerate(FINGERS):
        axis = flexion_axis(side, finger)
        base = finger_base(hand, side, finger)
        u1 = _rotate(axis, proximal[k], d.n)
        u2 = _rotate(axis, proximal[k] + distal[k], d.n)
        l1, l2 = hand.proximal_lengths[k], hand.distal_lengths[k]
        items.append(_link_box(base, u1, axis, l1, hand.finger_radius))
        items.append(_link_box(base + l1 * u1, u2, axis, l2, hand.fingertip_radius))
    centers, rotations, half = (np.array(v) for v in zip(*items, strict=True))
    return Boxes(centers, rotations, half + margin)


def boxes_overlap(a: Boxes, b: Boxes) -> np.ndarray:
    """Whether box a overlaps box b, broadcast over leading dimensions (SAT, 15 axes)."""
    R = np.swapaxes(a.rotations, -1, -2) @ b.rotations  # b's axes in a's frame
    t = np.einsum("...ji,...j->...i", a.rotations, b.centers - a.centers)
    abs_R = np.abs(R) + PARALLEL_EPS
    ha, hb = a.half, b.half
    separated = np.any(np.abs(t) > ha + np.einsum("...ij,...j->...i", abs_R, hb), axis=-1)
    t_b = np.einsum("...ji,...j->...i", R, t)
    separated |= np.any(
        np.abs(t_b) > np.einsum("...ji,...j->...i", abs_R, ha) + hb, axis=-1
    )
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            distance = np.abs(t[..., i2] * R[..., i1, j] - t[..., i1] * R[..., i2, j])
            reach_a = ha[..., i1] * abs_R[..., i2, j] + ha[..., i2] * abs_R[..., i1, j]
            reach_b = hb[..., j1] * abs_R[..., i, j2] + hb[..., j2] * abs_R[..., i, j1]
            separated |= distance > reach_a + reach_b
    return ~separated


def approach_path(X_H1H2_final: np.ndarray, X_H1H2_approach: np.ndarray, steps: int) -> np.ndarray:
    """Poses (N, steps, 4, 4) from the waypoint to the final pose, translation interpolated.

    The waypoint differs from the final pose by a translation in H2, so the
    straight segment keeps the final orientation.
    """
    s = np.linspace(0.0, 1.0, steps)[None, :, None]
    path = np.repeat(X_H1H2_final[:, None], steps, axis=1)
    p0, p1 = X_H1H2_approach[:, None, :3, 3], X_H1H2_final[:, None, :3, 3]
    path[..., :3, 3] = (1 - s) * p0 + s * p1
    return path


def hands_collide(boxes_H1: Boxes, boxes_H2: Boxes, X_H1H2: np.ndarray) -> np.ndarray:
    """For poses X_H1H2 (..., 4, 4): whether any box of hand 2 overlaps any box of hand 1;
    hand 2's boxes are one set (B2, ...) or one set per pose (..., B2, ...).

    The separating-axis test runs only on the pairs whose bounding spheres meet (within
    SPHERE_SLACK): most pairs of a screen are far apart, and a sphere test costs a norm.
    """
    R, p = X_H1H2[..., :3, :3], X_H1H2[..., :3, 3]
    lead, count = R.shape[:-2], boxes_H2.centers.shape[-2]
    centers_H2 = np.broadcast_to(boxes_H2.centers, lead + (count, 3))
    rotations_H2 = np.broadcast_to(boxes_H2.rotations, lead + (count, 3, 3))
    half_H2 = np.broadcast_to(boxes_H2.half, lead + (count, 3))
    centers = np.einsum("...ij,...bj->...bi", R, centers_H2) + p[..., None, :]
    reach = (np.linalg.norm(boxes_H1.half, axis=-1)[:, None]
             + np.linalg.norm(half_H2, axis=-1)[..., None, :] + SPHERE_SLACK)
    gap = centers[..., None, :, :] - boxes_H1.centers[:, None]
    near = np.einsum("...i,...i->...", gap, gap) <= reach ** 2
    overlap = np.zeros(near.shape, bool)
    if near.any():
        *pose, a, b = np.nonzero(near)
        pose = tuple(pose)
        overlap[near] = boxes_overlap(
            Boxes(boxes_H1.centers[a], boxes_H1.rotations[a], boxes_H1.half[a]),
            Boxes(centers[pose + (b,)], R[pose] @ rotations_H2[pose + (b,)],
                  half_H2[pose + (b,)]))
    return overlap.any(axis=(-2, -1))


def object_box(extents_min: np.ndarray, extents_max: np.ndarray, X_AO: np.ndarray,
               margin: float) -> Boxes:
    """The object's axis-aligned bounding box in O (inflated by margin), expressed in A."""
    center_O = 0.5 * (np.asarray(extents_min) + np.asarray(extents_max))
    half = 0.5 * (np.asarray(extents_max) - np.asarray(extents_min)) + margin
    return Boxes(
        (X_AO[:3, :3] @ center_O + X_AO[:3, 3])[None], X_AO[None, :3, :3], half[None]
    )


def join_boxes(a: Boxes, b: Boxes) -> Boxes:
    """The union of two box sets in the same frame."""
    return Boxes(
        np.concatenate([a.centers, b.centers]),
        np.concatenate([a.rotations, b.rotations]),
        np.concatenate([a.half, b.half]),
    )


def stack_boxes(boxes: list[Boxes]) -> Boxes:
    """Same-size box sets (one per pose) as one Boxes with a leading dimension."""
    return Boxes(
        np.stack([b.centers for b in boxes]), np.stack([b.rotations for b in boxes]),
        np.stack([b.half for b in boxes]),
    )
