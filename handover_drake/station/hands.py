"""Three-finger tactile hands (thumb, index, middle) mounted on the iCub hand frames.

The icub-models bodies have no fingers, so each hand is a model of ours,
generated as SDF and welded to the iKin hand frame H of its side
(`l_hand_dh_frame`, `r_hand_dh_frame`). In H the fingers of the real hand
point along +x and the palm faces -z (left) or +z (right); we call these
directions f (fingers) and n (palm normal), and t = -y (towards the thumb).

The hand is a palm box and three two-link fingers standing out of the palm
along n, opposed along f: the thumb at the wrist end of the palm, index and
middle side by side at the finger end. Closing turns each finger towards the
others, so the three fingertips pinch an object held in front of the palm (the
precision grasp of Sec. 3.1). Link lengths from iKin
(docs/references.md#icub-finger-link-lengths): proximal link = proximal phalanx, distal
link = middle + distal phalanges. The proximal joints
are effort-driven (the analogue of the iCub's motor voltage) for the force
loops; the distal joints are position-controlled (the GMM's non-proximal
targets, Fig. 2). Only the fingertip spheres and the palm collide.

Grey, low-saturation colours, as the real iCub hand (Fig. 5).
"""

import dataclasses

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, PdControllerGains
from pydrake.systems.primitives import AffineSystem

from handover_drake.station.config import HandConfig
from handover_drake.station.hand_shapes import HandShapes
from handover_drake.station.icub import hand_frame, prefix
from handover_drake.station.selectors import state_selector

FINGERS = ("thumb", "index", "middle")
PALM_GREY = [0.55, 0.55, 0.57, 1.0]
FINGER_GREY = [0.42, 0.42, 0.44, 1.0]


@dataclasses.dataclass(frozen=True)
class HandDirections:
    """The hand's directions f, t, n expressed in H (see module docstring)."""

    f: np.ndarray
    t: np.ndarray
    n: np.ndarray

    @staticmethod
    def of(side: str) -> "HandDirections":
        n_z = -1.0 if prefix(side) == "l" else 1.0
        return HandDirections(
            f=np.array([1.0, 0.0, 0.0]), t=np.array([0.0, -1.0, 0.0]), n=np.array([0.0, 0.0, n_z])
        )

    def to_H(self, f: float, t: float, n: float) -> np.ndarray:
        return f * self.f + t * self.t + n * self.n


def _fingertip_properties(config: HandConfig) -> str:
    """The fingertip collision's hydroelastic properties (none for point contact)."""
    if config.fingertip_hydroelastic_modulus <= 0.0:
        return ""
    return (
        "<drake:proximity_properties><drake:compliant_hydroelastic/><drake:hydroelastic_modulus>"
        f"{config.fingertip_hydroelastic_modulus:g}</drake:hydroelastic_modulus>"
        f"<drake:mesh_resolution_hint>{config.fingertip_resolution_hint:g}"
        "</drake:mesh_resolution_hint></drake:proximity_properties>"
    )


def finger_base(config: HandConfig, side: str, finger: str) -> np.ndarray:
    """p_HB: the base (proximal joint) of a finger, in H. A and B of Fig. 3 are thumb and middle."""
    d = HandDirections.of(side)
    palm_top = config.palm_half_extents[2]
    if finger == "thumb":
        return d.to_H(config.thumb_base_f, 0.0, palm_top)
    t = 0.5 * config.finger_spacing_t * (1.0 if finger == "index" else -1.0)
    return d.to_H(config.finger_base_f, t, palm_top)


def palm_face(config: HandConfig, side: str, count: int = 5) -> np.ndarray:
    """Points (count^2, 3) on a count x count grid over the palm's face, the side the
    fingers stand out of, in H (m): what meets an object first when the hand goes deeper."""
    d = HandDirections.of(side)
    half = config.palm_half_extents
    f, t = np.meshgrid(np.linspace(-half[0], half[0], count), np.linspace(-half[1], half[1], count))
    return f.reshape(-1, 1) * d.f + t.reshape(-1, 1) * d.t + half[2] * d.n


def pinch_aperture(config: HandConfig) -> float:
    """The widest object the fingertips pinch (m): the distance along f between the thumb's
    and the fingers' bases, from which the fingers close towards each other."""
    return config.finger_base_f - config.thumb_base_f


def behind_palm(config: HandConfig, side: str, reach: float) -> HandShapes:
    """The palm of `side` and the space behind it, in H: the palm's outline, from its face
    `reach` deep away from n (the back of the hand and the wrist). An object held by the
    fingertips in front of the palm (every in-hand grasp here, station.placement) has no point
    there when `reach` is at least its diameter: the localizer's free space
    (localization.mupf). Beside the palm a long object may tilt behind the face's plane."""
    if reach <= 0.0:
        raise ValueError(f"behind_palm: reach = {reach} m; give a positive length")
    d = HandDirections.of(side)
    palm = np.array(config.palm_half_extents)
    X_HB = np.eye(4)
    X_HB[:3, :3] = np.column_stack([d.f, d.t, np.cross(d.f, d.t)])
    X_HB[:3, 3] = (palm[2] - 0.5 * reach) * d.n
    half = np.array([palm[0], palm[1], 0.5 * reach])
    return HandShapes(frame="H", box_poses=X_HB[None], box_half_extents=half[None])


def flexion_axis(side: str, finger: str) -> np.ndarray:
    """Joint axis in H such that a positive angle turns the finger towards the others."""
    d = HandDirections.of(side)
    axis = np.cross(d.n, d.f)
    return axis if finger == "thumb" else -axis


def model_name(side: str) -> str:
    return f"{side}_hand"


def joint_names(side: str, kind: str) -> list[str]:
    """The proximal or distal joints of a hand, in FINGERS order."""
    return [f"{prefix(side)}_{finger}_{kind}_joint" for finger in FINGERS]


def fingertip_body(side: str, finger: str) -> str:
    return f"{prefix(side)}_{finger}_distal"


def _pose(p: np.ndarray, rotation: RotationMatrix) -> str:
    rpy = RollPitchYaw(rotation).vector()
    return " ".join(f"{v:.6f}" for v in (*p, *rpy))


def _inertial(mass: float, radius: float, length: float, center: np.ndarray) -> str:
    i_long = 0.5 * mass * radius**2
    i_tr = mass * (3 * radius**2 + length**2) / 12
    i = max(i_long, i_tr)
    return (
        f"<inertial><pose>{_pose(center, RotationMatrix())}</pose><mass>{mass}</mass>"
        f"<inertia><ixx>{i:.3e}</ixx><iyy>{i:.3e}</iyy><izz>{i:.3e}</izz>"
        "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>"
    )


def _capsule_visual(name: str, start: np.ndarray, direction: np.ndarray, length: float,
                    radius: float, rgba: list[float]) -> str:
    along_n = RotationMatrix.MakeFromOneVector(direction, 2)
    center = start + 0.5 * length * direction
    colour = " ".join(str(c) for c in rgba)
    return (
        f'<visual name="{name}"><pose>{_pose(center, along_n)}</pose>'
        f"<geometry><capsule><radius>{radius}</radius><length>{length}</length></capsule>"
        f"</geometry><material><diffuse>{colour}</diffuse></material></visual>"
    )


def hand_sdf(config: HandConfig, side: str) -> str:
    """The SDF text of one hand; link frames are parallel to H, at their joints."""
    d = HandDirections.of(side)
    p = prefix(side)
    half = np.array(config.palm_half_extents)
    palm_size = " ".join(f"{2 * h:.4f}" for h in half)
    palm_rot = RotationMatrix(np.column_stack([d.f, d.t, np.cross(d.f, d.t)]))
    palm_pose = _pose(np.zeros(3), palm_rot)
    grey = " ".join(str(c) for c in PALM_GREY)
    links = [
        f'<link name="{p}_palm">'
        + _inertial(0.05, 0.03, 0.09, np.zeros(3))
        + f'<visual name="palm"><pose>{palm_pose}</pose><geometry><box><size>{palm_size}'
        f"</size></box></geometry><material><diffuse>{grey}</diffuse></material></visual>"
        f'<collision name="palm"><pose>{palm_pose}</pose><geometry><box><size>{palm_size}'
        "</size></box></geometry></collision></link>"
    ]
    joints = {"proximal": [], "distal": []}
    r = config.finger_radius
    for k, finger in enumerate(FINGERS):
        base = finger_base(config, side, finger)
        axis = " ".join(f"{a:.6f}" for a in flexion_axis(side, finger))
        l1, l2 = config.proximal_lengths[k], config.distal_lengths[k]
        distal_origin = base + l1 * d.n
        tip_center = l2 - config.fingertip_radius
        for kind, origin, length, parent in (
            ("proximal", base, l1, f"{p}_palm"),
            ("distal", distal_origin, tip_center, f"{p}_{finger}_proximal"),
        ):
            name = f"{p}_{finger}_{kind}"
            body = _inertial(config.link_mass, r, length, 0.5 * length * d.n)
            body += _capsule_visual(kind, np.zeros(3), d.n, length, r * 0.9, FINGER_GREY)
            if kind == "distal":
                tip = _pose(tip_center * d.n, RotationMatrix())
                body += (
                    f'<visual name="fingertip"><pose>{tip}</pose><geometry><sphere><radius>'
                    f"{config.fingertip_radius}</radius></sphere></geometry><material><diffuse>"
                    f"{grey}</diffuse></material></visual>"
                    f'<collision name="fingertip"><pose>{tip}</pose><geometry><sphere><radius>'
                    f"{config.fingertip_radius}</radius></sphere></geometry>"
                    f"{_fingertip_properties(config)}</collision>"
                )
            links.append(
                f'<link name="{name}"><pose relative_to="{p}_palm">'
                f"{_pose(origin, RotationMatrix())}</pose>{body}</link>"
            )
            joints[kind].append(
                f'<joint name="{name}_joint" type="revolute"><parent>{parent}</parent>'
                f"<child>{name}</child><axis><xyz>{axis}</xyz><limit>"
                f"<lower>{config.joint_lower}</lower><upper>{config.joint_upper}</upper>"
                f"<effort>{config.effort_limit}</effort></limit>"
                f"<dynamics><damping>{config.joint_damping}</damping></dynamics></axis></joint>"
            )
    return (
        '<?xml version="1.0"?><sdf version="1.9" xmlns:drake="http://drake.mit.edu">'
        f'<model name="{model_name(side)}">{"".join(links)}'
        f'{"".join(joints["proximal"] + joints["distal"])}</model></sdf>'
    )


def add_hand(
    plant: MultibodyPlant, config: HandConfig, side: str, icub: ModelInstanceIndex
) -> ModelInstanceIndex:
    """Add one hand, welded to the iCub hand frame of `side`, with its actuators.

    Actuators, in order: the three proximal joints (effort, no PD), then the
    three distal joints (PD). The desired state of the model instance is
    therefore [q_distal_targets for all six actuators..., v...], of which only
    the distal entries matter; see :func:`hand_desired_state`.
    """
    (instance,) = Parser(plant).AddModelsFromString(hand_sdf(config, side), "sdf")
    palm = plant.GetFrameByName(f"{prefix(side)}_palm", instance)
    plant.WeldFrames(plant.GetFrameByName(hand_frame(side), icub), palm, RigidTransform())
    for kind in ("proximal", "distal"):
        for name in joint_names(side, kind):
            # The SDF parser made an actuator for each joint with an effort limit.
            actuator = plant.GetJointActuatorByName(name, instance)
            actuator.set_default_rotor_inertia(config.rotor_inertia)
            if kind == "distal":
                actuator.set_controller_gains(
                    PdControllerGains(p=config.distal_kp, d=config.distal_kd)
                )
    return instance


def proximal_selector(plant: MultibodyPlant, hand: ModelInstanceIndex, side: str) -> np.ndarray:
    """S (3 x 12) with S x = proximal angles (thumb, index, middle) of the hand state x = [q; v]
    (the positions are in tree order, each finger's proximal then distal joint)."""
    return state_selector(plant, hand, joint_names(side, "proximal"))


OPEN_EFFORT = -0.2
"""N m: the proximal effort that keeps a free hand open (against OPEN_PROXIMAL)."""
PROXIMAL_STIFFNESS = 2.0
"""N m/rad: the weak spring of the proximal joints about their target, which keeps opposing
force loops from pushing the object out along the grasp axis
(docs/references.md#centring-spring)."""


def proximal_spring(
    plant: MultibodyPlant, hand: ModelInstanceIndex, side: str, effort: float,
    q_target: np.ndarray,
) -> AffineSystem:
    """tau = effort + PROXIMAL_STIFFNESS (q_target - q) on the proximal joints, from the
    hand state: the simple closing of `handover sim` and the open free hand."""
    selector = proximal_selector(plant, hand, side)
    return AffineSystem(
        D=-PROXIMAL_STIFFNESS * selector,
        y0=effort + PROXIMAL_STIFFNESS * np.asarray(q_target, dtype=float),
    )


def hand_desired_state(distal_targets: np.ndarray) -> np.ndarray:
    """Desired state for a hand's PD port: proximal entries are unused (effort-driven)."""
    q = np.concatenate([np.zeros(3), distal_targets])
    return np.concatenate([q, np.zeros(6)])
