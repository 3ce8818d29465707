"""What the second hand's pinch holds about its pinch axis: the weight-moment limit.

A candidate whose weight asks the second hand for more moment about its pinch axis (thumb
to the midpoint of index and middle) than its grip holds lets the object turn out of the
pinch at release. The moment the pinch holds follows from the grip, not from the object's
name (the physics and its sources: docs/references.md, "What a pinch holds about its
axis"):

- the grip g [N] is the one the handover asks of the second hand
  (:func:`~handover_drake.grasp.wiring.automatic_grip_strength`, the palm taking the
  moment of a palm grasp), at most :func:`strongest_grip`; the thumb presses g and index
  and middle g / 2 each (:func:`~handover_drake.grasp.controllers.force_setpoints`);
- mu is the contact's friction, :func:`contact_friction` of the object's and the
  fingertip's;
- index and middle, s apart, resist a turn about the axis by a couple of their friction
  forces, less the weight's share m g / 4 of each (as in
  :func:`~handover_drake.grasp.controllers.required_grip_strength`): (mu g / 2 - m g / 4) s;
- each fingertip's compliant patch resists a twist about its normal, which lies along the
  axis: (8 / 15) mu N a for a patch of radius a pressed with N (:func:`patch_twist`);
- a palm grasp's object turns on the face the palm supports, about one of that face's
  edges, which drags all three fingertips over the face's half-width w
  (:func:`palm_levers`): (2 mu g - m g) w more;
- the sum, divided by MOMENT_SAFETY["second"] (the second hand's margin over the moment,
  the margin its grip takes too), is the limit :func:`holdable_moment`.
"""

import math

import numpy as np

from handover_drake.grasp.wiring import MOMENT_SAFETY
from handover_drake.station.config import GRAVITY, HandConfig
from handover_drake.station.hands import HandDirections
from handover_drake.station.mesh_queries import MeshQueries
from handover_drake.station.placement import palm_face_grid

FINGERTIP_FRICTION = 1.0
"""The fingertips' friction coefficient: the hand's fingertip collisions name none, so
Drake gives them its default of 1 (static and dynamic; tests/test_pose_selection_holding.py
reads it off the built hand)."""
PALM_SUPPORT_DEPTH = 0.001
"""m: the object's surface within this of its point nearest the palm is the face the palm
supports (about a fingertip patch's own compression, so that a face reached by turning a
degree or two counts and a curved side a few millimetres off does not)."""
PALM_GRID = 41
"""Rays per palm side for :func:`palm_levers` (1.5 mm apart across the 60 mm palm)."""


def contact_friction(object_friction: float, fingertip_friction: float = FINGERTIP_FRICTION
                     ) -> float:
    """The friction of the object-fingertip contact, 2 mu_o mu_f / (mu_o + mu_f): Drake's
    rule for combining two surfaces' coefficients (CalcContactFrictionFromSurfaceProperties)."""
    return 2.0 * object_friction * fingertip_friction / (object_friction + fingertip_friction)


def strongest_grip(hand: HandConfig) -> float:
    """The largest grip strength g [N] the second hand can press: the thumb's effort limit
    [N m] over its whole length (proximal plus distal link, the longest lever it can press
    through), because the thumb's set-point is g itself."""
    return hand.effort_limit / (hand.proximal_lengths[0] + hand.distal_lengths[0])


def patch_twist(force: float, friction: float, hand: HandConfig) -> float:
    """The largest twist [N m] a fingertip patch pressed with `force` [N] resists about its
    normal: (8 / 15) mu N a, the friction of the patch's paraboloid pressure summed over its
    radius a = sqrt(2 R delta), where the hydroelastic sphere (radius R, modulus E) presses
    N = pi E delta^2 at depth delta; 0 for point-contact fingertips (modulus 0)."""
    modulus, radius = hand.fingertip_hydroelastic_modulus, hand.fingertip_radius
    if modulus <= 0.0 or force <= 0.0:
        return 0.0
    depth = math.sqrt(force / (math.pi * modulus))
    return 8.0 / 15.0 * friction * force * math.sqrt(2.0 * radius * depth)


def holdable_moment(
    mass: float, friction: float, grip: float, finger_spread: float, palm_lever: float,
    hand: HandConfig, gravity: float = GRAVITY,
) -> float:
    """The largest moment [N m] of the weight about the pinch axis that the pinch holds.

    ((mu g / 2 - m g / 4)+ s + twist(g) + 2 twist(g / 2) + (2 mu g - m g)+ w)
    / MOMENT_SAFETY["second"], with mu `friction` (the contact's), g `grip` [N], s
    `finger_spread` [m] (index to middle), twist :func:`patch_twist` and w `palm_lever`
    [m] (0 for a fingertip grasp); the module docstring gives each term's reason.
    """
    weight = mass * gravity
    couple = max(friction * grip / 2.0 - weight / 4.0, 0.0) * finger_spread
    twist = patch_twist(grip, friction, hand) + 2.0 * patch_twist(grip / 2.0, friction, hand)
    palm = max(2.0 * friction * grip - weight, 0.0) * palm_lever
    return (couple + twist + palm) / MOMENT_SAFETY["second"]


def palm_levers(
    vertices_O: np.ndarray, faces: np.ndarray, X_OH2: np.ndarray, hand: HandConfig, side: str
) -> np.ndarray:
    """The palm's lever w [m] against a turn about each candidate's pinch axis: (N,).

    Rays along n from a PALM_GRID x PALM_GRID grid over the palm's face find the object
    (its mesh `vertices_O`, `faces`: the convex hull the simulator collides) at each pose
    X_OH2 (N, 4, 4); the rays that meet it within PALM_SUPPORT_DEPTH of the nearest are the
    face the palm supports. A turn about the pinch axis (along f) tips that face about one
    of its edges along f, so w is half the face's width along t: 0 when the palm meets only
    an edge or a line along f, the palm's half-width when the face covers the palm.
    """
    d = HandDirections.of(side)
    f, t = palm_face_grid(hand, PALM_GRID)
    origins_H = d.to_H(f[:, None], t[:, None], hand.palm_half_extents[2])  # (R, 3)
    R_OH, p_OH = X_OH2[:, None, :3, :3], X_OH2[:, None, :3, 3]
    origins_O = (R_OH @ origins_H[None, :, :, None])[..., 0] + p_OH  # (N, R, 3)
    along_O = np.broadcast_to(X_OH2[:, None, :3, :3] @ d.n, origins_O.shape)
    hit, _ = MeshQueries(vertices_O, faces).cast(origins_O, along_O)
    met = np.isfinite(hit)
    nearest = np.where(met, hit, np.inf).min(axis=1, keepdims=True)
    face = met & (hit <= nearest + PALM_SUPPORT_DEPTH)
    widest = np.where(face, t, -np.inf).max(axis=1) - np.where(face, t, np.inf).min(axis=1)
    return np.where(face.any(axis=1), 0.5 * widest, 0.0)
