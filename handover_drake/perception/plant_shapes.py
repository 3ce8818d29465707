"""The hand's :class:`HandShapes` from a MultibodyPlant at its current joint angles.

The visual (what the camera sees) or collision geometries of the given
bodies are read from SceneGraph and posed by the plant's kinematics, so
calling this at the measured joint angles gives the geometry of the kinematic
hand filter. Boxes, capsules and spheres are exact; a cylinder becomes the
capsule on the same segment (covering its end discs, a little larger than the
cylinder). A mesh or convex mesh becomes the box bounding its convex hull in
the geometry's frame (larger than the mesh: it removes a margin around the
robot's links). Other shapes are refused.
"""

import collections

import numpy as np
from pydrake.geometry import Box, Capsule, Convex, Cylinder, Mesh, SceneGraphInspector, Sphere
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, RigidBody
from pydrake.systems.framework import Context

from handover_drake.station.hand_shapes import HandShapes


def hand_shapes_from_plant(
    plant: MultibodyPlant,
    plant_context: Context,
    inspector: SceneGraphInspector,
    bodies: list[RigidBody],
    frame: Frame,
    frame_name: str = "H1",
    geometry: str = "visual",
) -> HandShapes:
    """The `geometry` ("visual" or "collision") shapes of `bodies`, expressed in `frame`
    (named `frame_name`)."""
    geometries_of = {
        "visual": plant.GetVisualGeometriesForBody,
        "collision": plant.GetCollisionGeometriesForBody,
    }[geometry]
    rows = collections.defaultdict(list)
    for body in bodies:
        X_FB = plant.CalcRelativeTransform(plant_context, frame, body.body_frame())
        for geometry_id in geometries_of(body):
            shape = inspector.GetShape(geometry_id)
            X_FG = (X_FB @ inspector.GetPoseInFrame(geometry_id)).GetAsMatrix4()
            if isinstance(shape, Box):
                rows["box_poses"].append(X_FG)
                rows["box_half_extents"].append(
                    [shape.width() / 2, shape.depth() / 2, shape.height() / 2]
                )
            elif isinstance(shape, Capsule | Cylinder):
                half_axis = X_FG[:3, 2] * shape.length() / 2
                rows["capsule_starts"].append(X_FG[:3, 3] - half_axis)
                rows["capsule_ends"].append(X_FG[:3, 3] + half_axis)
                rows["capsule_radii"].append(shape.radius())
            elif isinstance(shape, Sphere):
                rows["sphere_centers"].append(X_FG[:3, 3])
                rows["sphere_radii"].append(shape.radius())
            elif isinstance(shape, Mesh | Convex):
                hull = shape.GetConvexHull()
                vertices = np.array([hull.vertex(i) for i in range(hull.num_vertices())])
                lower, upper = vertices.min(axis=0), vertices.max(axis=0)
                X_GB = np.eye(4)
                X_GB[:3, 3] = (lower + upper) / 2
                rows["box_poses"].append(X_FG @ X_GB)
                rows["box_half_extents"].append((upper - lower) / 2)
            else:
                raise ValueError(
                    f"hand_shapes_from_plant: {body.name()} has a {type(shape).__name__} "
                    f"{geometry} shape; use boxes, capsules, cylinders, spheres or meshes"
                )
    return HandShapes(frame=frame_name, **{name: np.array(row) for name, row in rows.items()})
