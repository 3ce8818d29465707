"""The iCub body from the icub-models package, prepared for Drake.

We use iCubGazeboV2_7: the v2.7 iCub (the v2.x series is the paper's robot
generation), the newest complete Gazebo body in icub-models 3.2.0 with both
7-DOF arms, the 3-DOF torso and the 3-DOF neck; its URDF carries the iKin hand
frames `l_hand_dh_frame` / `r_hand_dh_frame` that the paper's hand frame is.

Its URDF is rewritten once into the cache (keyed on the icub-models version):
- the STL meshes, which Drake 1.51 cannot load, become OBJ files with normals;
- the leg joints become fixed (the paper's robot stands still);
- the hand meshes are dropped: they carry iCub's fingers frozen in one pose,
  and handover_drake.station.hands mounts articulated fingers instead;
- mesh collisions are replaced by the mesh's bounding box on the arm links
  (upper arm, forearm) and the chest; the rest of the body has none;
- the forearm and wrist are grey, like the real iCub's covers next to the
  hand (so that the camera sees low-saturation robot parts around the hand,
  the assumption of the paper's colour filter, Sec. 3.2);
- the Gazebo plugins are removed;
- the bare frame links (no mass, no geometry, no child, on a fixed joint: the skin
  patches, IMUs and force-torque frames, 173 of the 214 links) are dropped, except the
  hand frames: each was a welded body that every dynamics pass of the plant walked
  (docs/decisions.md, "The station's cost");
- the links fixed to the root through fixed joints only (the 14 leg links) become part of
  the root: their visuals move to the root link, posed by their chain of joints, and their
  inertia goes, since the root is welded to the world (docs/decisions.md, "The station's
  real-time factor with an object held").

:func:`arms_chain_urdf` prunes that URDF to the links between the root and
the two hand frames, without geometry: the kinematic model of the paper's
two-arm chain (about a tenth of the body's links, so its kinematics is
several times cheaper).
"""

import xml.etree.ElementTree as ET
from importlib.metadata import version
from pathlib import Path

import numpy as np
import trimesh
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, PdControllerGains

from handover_drake.cache import cache_dir, written_as
from handover_drake.station.config import SIDES, IcubConfig

ICUB_MODEL = "iCubGazeboV2_7"
LEG_WORDS = ("hip", "knee", "ankle")
TORSO_JOINTS = ("torso_pitch", "torso_roll", "torso_yaw")
NECK_JOINTS = ("neck_pitch", "neck_roll", "neck_yaw")
ARM_JOINT_SUFFIXES = (
    "shoulder_pitch",
    "shoulder_roll",
    "shoulder_yaw",
    "elbow",
    "wrist_prosup",
    "wrist_pitch",
    "wrist_yaw",
)
BOX_COLLISION_SUFFIXES = ("upper_arm", "forearm")
GREY_SUFFIXES = ("forearm", "wrist_1")
GREY = "0.6 0.6 0.62 1"
REWRITE_VERSION = 4
"""Bump when the rewrite below changes, so that cached URDFs are rebuilt."""


def prefix(side: str) -> str:
    """URDF prefix of a side: 'l' or 'r'."""
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")
    return side[0]


def arm_joints(side: str) -> list[str]:
    """The 7 arm joints of a side, shoulder to wrist (iKin order)."""
    return [f"{prefix(side)}_{suffix}" for suffix in ARM_JOINT_SUFFIXES]


def hand_frame(side: str) -> str:
    """The iKin hand frame of a side: the paper's hand reference frame (Fig. 13b)."""
    return f"{prefix(side)}_hand_dh_frame"


def forearm_links(side: str) -> list[str]:
    """The iCub links next to the hand that the head camera sees around it."""
    return [f"{prefix(side)}_{suffix}" for suffix in GREY_SUFFIXES]


def controlled_joints() -> list[str]:
    """Torso, neck, left arm, right arm: the position-controlled joints, in actuator order."""
    return [*TORSO_JOINTS, *NECK_JOINTS, *arm_joints("left"), *arm_joints("right")]


def _meshes_root() -> Path:
    import icub_models

    return Path(icub_models.get_models_path()).parent / "meshes"


def _obj_for(stl_uri: str, out_dir: Path) -> Path:
    relative = stl_uri.removeprefix("package://iCub/meshes/")
    obj = out_dir / Path(relative).with_suffix(".obj")
    if not obj.is_file():
        mesh = trimesh.load(_meshes_root() / relative, force="mesh")
        with written_as(obj) as path:
            mesh.export(path, include_normals=True)
    return obj


def _box_collision(link: ET.Element, visual: ET.Element, obj: Path) -> None:
    scale = np.array([float(s) for s in visual.find("geometry/mesh").get("scale").split()])
    mesh = trimesh.load(obj, force="mesh")
    lower, upper = mesh.bounds * scale
    origin = np.array([float(v) for v in visual.find("origin").get("xyz").split()])
    collision = ET.SubElement(link, "collision", name=f"{link.get('name')}_box")
    center = origin + (lower + upper) / 2
    ET.SubElement(collision, "origin", xyz=" ".join(f"{c:.6f}" for c in center), rpy="0 0 0")
    geometry = ET.SubElement(collision, "geometry")
    ET.SubElement(geometry, "box", size=" ".join(f"{s:.6f}" for s in upper - lower))


def link_box(link: str) -> tuple[np.ndarray, np.ndarray]:
    """Centre and half extents (m) in the link frame of a link's collision box (the chest,
    the arm links) in :func:`icub_urdf`."""
    element = ET.parse(icub_urdf()).getroot().find(f"link[@name='{link}']/collision")
    if element is None or element.find("geometry/box") is None:
        raise ValueError(f"{ICUB_MODEL}: link {link!r} has no collision box")
    center = [float(v) for v in element.find("origin").get("xyz").split()]
    size = [float(v) for v in element.find("geometry/box").get("size").split()]
    return np.array(center), 0.5 * np.array(size)


def _drop_bare_frames(robot: ET.Element, keep: set[str]) -> None:
    """Remove the leaf links on fixed joints that carry no inertia and no geometry (pure
    frames), and their joints, except the links named in `keep`."""
    joints = robot.findall("joint")
    parents = {joint.find("parent").get("link") for joint in joints}
    links = {link.get("name"): link for link in robot.findall("link")}
    for joint in joints:
        name = joint.find("child").get("link")
        link = links[name]
        bare = all(link.find(tag) is None for tag in ("inertial", "visual", "collision"))
        if joint.get("type") == "fixed" and bare and name not in parents | keep:
            robot.remove(joint)
            robot.remove(link)


def urdf_pose(element: ET.Element) -> RigidTransform:
    """X_PE: the pose (m, rad) that the URDF `origin` child of `element` (a joint, visual or
    collision) gives it in its parent or link frame; identity when absent."""
    origin = element.find("origin")
    if origin is None:
        return RigidTransform()
    xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()]
    rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
    return RigidTransform(RollPitchYaw(rpy), xyz)


def _set_urdf_pose(element: ET.Element, X: RigidTransform) -> None:
    origin = element.find("origin")
    if origin is None:
        origin = ET.SubElement(element, "origin")
    origin.set("xyz", " ".join(f"{v:.9g}" for v in X.translation()))
    origin.set("rpy", " ".join(f"{v:.9g}" for v in RollPitchYaw(X.rotation()).vector()))


def _merge_fixed_into_root(robot: ET.Element, root: str) -> None:
    """Make the links that hang from `root` on fixed joints only part of `root`: their visuals
    move to it (posed by the joints' chain) and their inertia is dropped, which leaves the
    dynamics as they were only because the root is welded to the world (see add_icub)."""
    links = {link.get("name"): link for link in robot.findall("link")}
    children: dict[str, list[ET.Element]] = {}
    for joint in robot.findall("joint"):
        children.setdefault(joint.find("parent").get("link"), []).append(joint)

    def fixed(joint: ET.Element) -> bool:
        """The joint and every joint below it are fixed."""
        below = children.get(joint.find("child").get("link"), [])
        return joint.get("type") == "fixed" and all(fixed(child) for child in below)

    stack = [(joint, RigidTransform()) for joint in children.get(root, []) if fixed(joint)]
    while stack:
        joint, X_RP = stack.pop()
        name = joint.find("child").get("link")
        X_RC = X_RP @ urdf_pose(joint)
        for visual in links[name].findall("visual"):
            _set_urdf_pose(visual, X_RC @ urdf_pose(visual))
            links[root].append(visual)
        stack += [(child, X_RC) for child in children.get(name, [])]
        robot.remove(joint)
        robot.remove(links[name])


def icub_urdf() -> Path:
    """The rewritten URDF in the cache (built on first use)."""
    out_dir = cache_dir(
        f"icub-models-{version('icub-models')}", f"{ICUB_MODEL}-rewrite{REWRITE_VERSION}"
    )
    urdf = out_dir / "model.urdf"
    if urdf.is_file():
        return urdf
    import icub_models

    tree = ET.parse(icub_models.get_model_file(ICUB_MODEL))
    robot = tree.getroot()
    for gazebo in robot.findall("gazebo"):
        robot.remove(gazebo)
    for joint in robot.findall("joint"):
        if joint.get("type") == "revolute" and any(w in joint.get("name") for w in LEG_WORDS):
            joint.set("type", "fixed")
            for child in list(joint):
                if child.tag in ("axis", "limit", "dynamics"):
                    joint.remove(child)
    for link in robot.findall("link"):
        name = link.get("name")
        for collision in link.findall("collision"):
            link.remove(collision)
        for visual in link.findall("visual"):
            if name.endswith("_hand"):
                link.remove(visual)
                continue
            if name.endswith(GREY_SUFFIXES):
                visual.find("material/color").set("rgba", GREY)
            mesh = visual.find("geometry/mesh")
            obj = _obj_for(mesh.get("filename"), out_dir / "meshes")
            mesh.set("filename", str(obj))
            if name == "chest" or name.endswith(BOX_COLLISION_SUFFIXES):
                _box_collision(link, visual, obj)
    _drop_bare_frames(robot, {hand_frame(side) for side in SIDES})
    _merge_fixed_into_root(robot, "root_link")
    with written_as(urdf) as path:
        tree.write(path)
    return urdf


def arms_chain_urdf() -> Path:
    """The rewritten URDF pruned to the root, torso, both arms and the hand frames.

    Keeps only the links on the paths from `root_link` to `l_hand_dh_frame`
    and `r_hand_dh_frame` and the joints between them; visuals and
    collisions are dropped (kinematics only). Built on first use into the
    cache next to :func:`icub_urdf`.
    """
    source = icub_urdf()
    urdf = source.with_name("arms_chain.urdf")
    if urdf.is_file():
        return urdf
    tree = ET.parse(source)
    robot = tree.getroot()
    parent_joint = {j.find("child").get("link"): j for j in robot.findall("joint")}
    keep_links, keep_joints = {"root_link"}, set()
    for side in SIDES:
        link = hand_frame(side)
        while link != "root_link":
            if link not in parent_joint:
                raise RuntimeError(f"{ICUB_MODEL}: no joint leads to link {link!r}")
            keep_links.add(link)
            joint = parent_joint[link]
            keep_joints.add(joint.get("name"))
            link = joint.find("parent").get("link")
    for element in list(robot):
        if element.tag == "link" and element.get("name") in keep_links:
            for geometry in element.findall("visual") + element.findall("collision"):
                element.remove(geometry)
        elif not (element.tag == "joint" and element.get("name") in keep_joints):
            robot.remove(element)
    with written_as(urdf) as path:
        tree.write(path)
    return urdf


def add_icub(plant: MultibodyPlant, config: IcubConfig) -> ModelInstanceIndex:
    """Add the iCub, root welded to the world, with PD actuators on its controlled joints.

    Must be called before `plant.Finalize()`. The actuators follow
    :func:`controlled_joints`; their desired state is the model instance's
    desired-state input port.
    """
    parser = Parser(plant)
    (instance,) = parser.AddModels(str(icub_urdf()))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("root_link", instance))
    for name in controlled_joints():
        joint = plant.GetJointByName(name, instance)
        if name in TORSO_JOINTS:
            kp, kd = config.torso_kp, config.torso_kd
        elif name in NECK_JOINTS:
            kp, kd = config.neck_kp, config.neck_kd
        else:
            kp, kd = config.arm_kp, config.arm_kd
        actuator = plant.AddJointActuator(name, joint, config.effort_limit)
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))
    return instance
