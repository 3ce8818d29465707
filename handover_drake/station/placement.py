"""Where the object starts in the first hand, and finger angles that touch it.

The in-hand grasps of Table 3 (lateral, top, bottom), in the hand directions
f, t, n of :mod:`handover_drake.station.hands`, with the object's thinnest
horizontal axis x_O pinched along f:
- lateral: the long axis z_O along t, y_O along n (the palm on a side face);
- top: z_O along -n (the palm on the object's top face);
- bottom: z_O along +n (the palm on its bottom face).
The object is put as close to the palm as a 4 mm gap allows (grasp auto: where the
grasp synthesis put it, :func:`start_pose`), and each
finger's proximal angle is the first, from open, at which its fingertip
sphere reaches the object surface (signed distances to the mesh by Open3D).
"""

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from handover_drake.objects import ObjectModel
from handover_drake.station.hands import (
    FINGERS,
    HandConfig,
    HandDirections,
    finger_base,
    flexion_axis,
)
from handover_drake.station.mesh_queries import MeshQueries

PALM_GAP = 0.004
CONTACT_DEPTH = 0.0005
PALM_REACH = 2.0 * PALM_GAP
"""m: an object at most this far off the palm's face (:func:`palm_clearance`) rests on the
palm, as a palm grasp placed PALM_GAP off it does; farther off, only the fingertips hold it."""


def R_H_O(side: str, grasp: str) -> RotationMatrix:
    """Rotation of the object in the hand frame for a named in-hand grasp."""
    d = HandDirections.of(side)
    z_O = {"lateral": d.t, "top": -d.n, "bottom": d.n}[grasp]
    x_O = d.f
    y_O = np.cross(z_O, x_O)
    return RotationMatrix(np.column_stack([x_O, y_O, z_O]))


def _rotate(axis: np.ndarray, angles: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """Rodrigues rotation of one vector by many angles about a unit axis: (K, 3)."""
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    return vector * c + np.cross(axis, vector) * s + np.outer(1 - c, axis * axis.dot(vector))


def fingertip_centers(
    config: HandConfig, side: str, finger: str, proximal: np.ndarray, distal: float
) -> np.ndarray:
    """p_H of the fingertip sphere centre for many proximal angles: (K, 3)."""
    k = FINGERS.index(finger)
    d = HandDirections.of(side)
    axis = flexion_axis(side, finger)
    tip = config.distal_lengths[k] - config.fingertip_radius
    return (
        finger_base(config, side, finger)
        + _rotate(axis, proximal, config.proximal_lengths[k] * d.n)
        + _rotate(axis, proximal + distal, tip * d.n)
    )


def fingertip_points(
    config: HandConfig, side: str, proximal: np.ndarray, distal: float
) -> np.ndarray:
    """p_H of the three fingertip sphere centres (3 x 3, FINGERS order) at `proximal`."""
    return np.array([
        fingertip_centers(config, side, finger, np.asarray(proximal)[[k]], distal)[0]
        for k, finger in enumerate(FINGERS)
    ])


def pinch_axis(tips: np.ndarray) -> np.ndarray:
    """Unit pinch axis of fingertip points (3 x 3, FINGERS order, any one frame): from the
    thumb to the midpoint of index and middle."""
    axis = 0.5 * (tips[1] + tips[2]) - tips[0]
    return axis / np.linalg.norm(axis)


def pinch_geometry(
    config: HandConfig, side: str, proximal: np.ndarray, distal: float, p_HC: np.ndarray
) -> tuple[float, float]:
    """(moment arm, finger spread) [m] of a pinch with the fingers at `proximal`, `distal`.

    The moment arm is the distance of the point p_HC (the object's centre of
    mass, in H) from the pinch axis (:func:`pinch_axis`): the largest lever
    gravity can have about that axis. The spread is the distance between the
    index and middle fingertips. Fingertip sphere centres stand for the
    contact points.
    """
    tips = fingertip_points(config, side, proximal, distal)
    arm = np.linalg.norm(np.cross(np.asarray(p_HC) - tips[0], pinch_axis(tips)))
    return float(arm), float(np.linalg.norm(tips[1] - tips[2]))


def object_pose_in_hand(
    model: ObjectModel, config: HandConfig, side: str, grasp: str, tilt: float = 0.0
) -> RigidTransform:
    """X_HO for a named grasp, tilted by `tilt` rad about f: centred on the fingers,
    PALM_GAP off the palm."""
    d = HandDirections.of(side)
    R = RotationMatrix(AngleAxis(tilt, d.f)) @ R_H_O(side, grasp)
    vertices_H = model.mesh.vertices @ R.matrix().T
    lowest_n = float(np.min(vertices_H @ d.n))
    palm_top = config.palm_half_extents[2]
    center_f = 0.5 * (config.thumb_base_f + config.finger_base_f)
    offset_n = palm_top + PALM_GAP - lowest_n
    return RigidTransform(R, d.to_H(center_f, 0.0, offset_n))


PALM_RAYS = 9
"""Rays per palm axis (f and t) cast along n from the palm's face by :func:`palm_clearance`."""


def palm_face_grid(config: HandConfig, count: int) -> tuple[np.ndarray, np.ndarray]:
    """A count x count grid over the palm's face, edges included: its f and t coordinates in H
    [m], (count**2,) each (the face lies at n = palm_half_extents[2])."""
    half_f, half_t = config.palm_half_extents[0], config.palm_half_extents[1]
    f, t = np.meshgrid(np.linspace(-half_f, half_f, count), np.linspace(-half_t, half_t, count))
    return f.reshape(-1), t.reshape(-1)


def palm_clearance(model: ObjectModel, config: HandConfig, side: str,
                   X_HO: RigidTransform) -> float:
    """Distance [m] along the palm normal n from the palm's face to the object at X_HO: the
    shortest of PALM_RAYS x PALM_RAYS rays cast along n from a grid over the face (inf when
    none meets the mesh), so that parts of the object beside the palm do not count."""
    d = HandDirections.of(side)
    f, t = palm_face_grid(config, PALM_RAYS)
    origins_H = d.to_H(f[:, None], t[:, None], config.palm_half_extents[2])
    X_OH = X_HO.inverse()
    origins_O = origins_H @ X_OH.rotation().matrix().T + X_OH.translation()
    direction_O = np.broadcast_to(X_OH.rotation().matrix() @ d.n, origins_O.shape)
    distance, _ = MeshQueries(model.mesh.vertices, model.mesh.faces).cast(origins_O, direction_O)
    return float(np.min(distance))


def is_fingertip_pinch(model: ObjectModel, config: HandConfig, side: str,
                       X_HO: RigidTransform) -> bool:
    """True when the object at X_HO is held by the fingertips alone: more than PALM_REACH
    off the palm (:func:`palm_clearance`), so the palm takes none of its weight or moment."""
    return palm_clearance(model, config, side, X_HO) > PALM_REACH


def start_pose(model: ObjectModel, config: HandConfig, side: str, grasp: str, tilt: float,
               in_hand_pose: list[float]) -> RigidTransform:
    """X_HO where the object starts in the first hand: the named grasp tilted by `tilt`
    (:func:`object_pose_in_hand`), or for grasp "auto" the synthesized in_hand_pose (xyz m,
    rpy rad), which the station, the grip strength and the grasp start all share."""
    if grasp != "auto":
        return object_pose_in_hand(model, config, side, grasp, tilt)
    if len(in_hand_pose) != 6:
        raise ValueError("grasp auto needs the scenario's in_hand_pose; fill it with "
                         "pose_selection.first_grasp.first_hand_grasp first")
    return RigidTransform(RollPitchYaw(in_hand_pose[3:]), in_hand_pose[:3])


def touching_angles(
    model: ObjectModel, config: HandConfig, side: str, X_HO: RigidTransform, distal: float
) -> np.ndarray:
    """Proximal angle of each finger (FINGERS order) at which its tip touches the object."""
    queries = MeshQueries(model.mesh.vertices, model.mesh.faces)
    angles = np.linspace(config.joint_lower, config.joint_upper, 461)
    X_OH = X_HO.inverse()
    result = []
    for finger in FINGERS:
        centers_O = (X_OH.rotation().matrix() @ fingertip_centers(
            config, side, finger, angles, distal).T).T + X_OH.translation()
        distance = queries.signed_distance(centers_O)  # negative inside
        reach = distance <= config.fingertip_radius - CONTACT_DEPTH
        if not reach.any():
            raise ValueError(f"the {finger} cannot reach {model.name} in this grasp")
        result.append(angles[np.argmax(reach)])
    return np.array(result)
