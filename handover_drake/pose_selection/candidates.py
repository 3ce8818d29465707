"""Second-hand pose candidates in the object frame (Sec. 3.4 and Sec. 4).

The paper annotates each object with N poses X_OH2 of the second hand frame
H2 (Grasp-Studio), duplicated by the object's symmetries, and attaches them
to the first hand through the estimated object pose. We compute precision
grasp poses for our three-finger hand directly (Grasp-Studio is not
available):

- a *position* is a face of the object, given by the palm normal n_O (the
  direction from the palm into the object, in O) and the pinch axis f_O (the
  fingers' direction f of H2, across a dimension the fingers can span);
- the object sits in front of the palm along n exactly as the first hand
  holds it (:func:`handover_drake.station.placement.object_pose_in_hand`):
  centred between thumb and fingers along f, `PALM_GAP` off the palm; or,
  for a *fingertip grasp* (Position.depth > 0, the small objects), backed
  off along -n so that only the last `depth` of the fingers overlaps the
  object: the part of it that protrudes beyond the first hand's fingertips;
- each position is used with two orientations (f_O and -f_O);
- the wrist is turned about the hand's y axis by `wrist_turn` (+ for the
  left hand, - for the right; docs/references.md#candidate-poses-of-the-original),
  about the object centre
  (Position.wrist_turn False for fingertip grasps: a 20 deg tilt of the
  pinch would put one fingertip ~16 mm deeper than the other, off the end);
- the final pose is backed off the surface by `offset_x` along -x and
  `offset_z` along -n (the "fingertip offset" of the original); x is H's x
  axis, our pinch axis f, for palm grasps and the finger direction n for
  fingertip grasps (:func:`x_direction`);
- the set is closed under the object's symmetry group: X_OH2' = R_OO' X_OH2
  for every R_OO' of :meth:`ObjectModel.symmetry_rotations`, duplicates
  removed.

The approach waypoint of Sec. 3.5 is :func:`approach_pose`.

Files: models/candidates/<object>.<second_hand>.yaml, written by
scripts/generate_candidates.py and checked by :func:`load_candidates`.
"""

import dataclasses
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from handover_drake.cache import cache_dir, written_as
from handover_drake.errors import UserInputError, load_yaml_file
from handover_drake.objects import (
    MODELS_DIR,
    OBJECTS_DIR,
    ObjectModel,
    fingerprint,
    symmetry_rotations,
)
from handover_drake.station.hands import HandConfig, HandDirections
from handover_drake.station.icub import SIDES
from handover_drake.station.placement import PALM_GAP

CANDIDATES_DIR = MODELS_DIR / "candidates"
POSE_TOLERANCE = 1e-6


@dataclasses.dataclass
class CandidateConfig:
    """How candidate poses are built from positions (SI units, rad).

    The original's values (docs/references.md#candidate-poses-of-the-original) are a
    20 deg wrist turn, a 0.01-0.02 m final-pose offset along the hand's x and z axes and
    a waypoint 0.04 m along z and 0.08 m along x; ours centre the pinch (no wrist turn,
    offset_x 0) and retreat straight along -n by approach_z (approach_x 0), because a
    shift along our pinch axis f sweeps the far finger through the object (see
    docs/decisions.md, "Candidates approach along the palm normal, no x shift").
    max_pinch: the widest object dimension our fingertips span (thumb and fingers 8 cm
    apart).
    The weight-moment limit is no setting here: the pose selection derives it per candidate
    from the second hand's grip (:mod:`.holding`).
    """

    wrist_turn: float = 0.0
    offset_x: float = 0.0
    offset_z: float = 0.015
    approach_x: float = 0.0
    approach_z: float = 0.08
    max_pinch: float = 0.08


@dataclasses.dataclass
class Position:
    """A grasp position on a face: palm normal n_O into the object, pinch axis f_O.

    shift_O moves the hand along the face (m, in O, perpendicular to n_O),
    away from where the first hand holds the object; orientations is 2 to
    use the position with f_O and -f_O, 1 when the symmetry group already
    supplies the other orientation at a mirrored position. fallback: its
    candidates are ranked only when no candidate of a position without it
    is feasible.
    """

    name: str = ""
    n_O: list[float] = dataclasses.field(default_factory=lambda: [0.0, 1.0, 0.0])
    f_O: list[float] = dataclasses.field(default_factory=lambda: [1.0, 0.0, 0.0])
    shift_O: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    orientations: int = 2
    depth: float = 0.0
    wrist_turn: bool = True
    fallback: bool = False


@dataclasses.dataclass
class Candidate:
    """One pose X_OH2: its position, orientation sign, and the symmetry that made it.

    The pose equals R_k X_OH2(base), with R_k = symmetry_rotations()[symmetry]
    and base the index of the candidate it duplicates (itself when symmetry
    is 0).
    """

    name: str = ""
    base: int = 0
    symmetry: int = 0
    xyz: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0])
    fingertip: bool = False
    fallback: bool = False
    """From a fallback position (:attr:`Position.fallback`)."""

    @property
    def X_OH2(self) -> RigidTransform:
        return RigidTransform(RollPitchYaw(self.rpy), self.xyz)


@dataclasses.dataclass
class CandidateSet:
    """The contents of a candidate YAML file."""

    object: str = ""
    second_hand: str = "right"
    config: CandidateConfig = dataclasses.field(default_factory=CandidateConfig)
    positions: list[Position] = dataclasses.field(default_factory=list)
    candidates: list[Candidate] = dataclasses.field(default_factory=list)

    def poses(self) -> np.ndarray:
        """All X_OH2 as homogeneous matrices, (N, 4, 4)."""
        return np.array([c.X_OH2.GetAsMatrix4() for c in self.candidates])


def R_O_H2(side: str, n_O: np.ndarray, f_O: np.ndarray) -> np.ndarray:
    """R_OH2 that maps the hand's f to f_O and its palm normal n to n_O; n_O, f_O (..., 3)
    give rotations (..., 3, 3)."""
    d = HandDirections.of(side)
    frame_H = np.column_stack([d.f, d.t, d.n])
    n_O = n_O / np.linalg.norm(n_O, axis=-1, keepdims=True)
    f_O = f_O - n_O * np.sum(f_O * n_O, axis=-1, keepdims=True)
    f_O = f_O / np.linalg.norm(f_O, axis=-1, keepdims=True)
    t_O = np.linalg.det(frame_H) * np.cross(n_O, f_O)
    return np.stack([f_O, t_O, n_O], axis=-1) @ frame_H.T


def fingertip_reach(hand: HandConfig) -> float:
    """n of the straight fingers' fingertip sphere centres above H (the shortest finger)."""
    return hand.palm_half_extents[2] + min(
        l1 + l2 - hand.fingertip_radius
        for l1, l2 in zip(hand.proximal_lengths, hand.distal_lengths, strict=True)
    )


def contact_pose(
    model: ObjectModel, hand: HandConfig, side: str, n_O: np.ndarray, f_O: np.ndarray,
    shift_O: np.ndarray, depth: float = 0.0, back_off: float = 0.0,
) -> RigidTransform:
    """X_OH2 with the object centred on the fingers along f, shifted along the face.

    depth 0: the object PALM_GAP in front of the palm. depth > 0: a fingertip
    grasp; the object's near face sits `depth` before the straight fingertip
    centres once the final pose has backed off by `back_off` along -n (never
    closer to the palm than PALM_GAP).
    """
    d = HandDirections.of(side)
    R_OH = R_O_H2(side, np.asarray(n_O, float), np.asarray(f_O, float))
    n_in_O = R_OH @ d.n
    lowest_n = float(np.min(model.mesh.vertices @ n_in_O))
    near_face = hand.palm_half_extents[2] + PALM_GAP
    if depth > 0.0:
        near_face = max(near_face, fingertip_reach(hand) - depth - back_off)
    offset_n = near_face - lowest_n
    center_f = 0.5 * (hand.thumb_base_f + hand.finger_base_f)
    p_HO = d.to_H(center_f, 0.0, offset_n)
    shift_O = np.asarray(shift_O, float)
    along_face = shift_O - n_in_O * shift_O.dot(n_in_O)
    return RigidTransform(RotationMatrix(R_OH), along_face - R_OH @ p_HO)


def back_off_n(config: CandidateConfig, fingertip: bool) -> float:
    """How far the final pose backs off along -n (m)."""
    return config.offset_z + (config.offset_x if fingertip else 0.0)


def grasp_point(
    hand: HandConfig, side: str, position: Position, config: CandidateConfig
) -> np.ndarray | None:
    """p_H of a fingertip grasp's centre in the contact pose (None: the object centre).

    Midway between thumb and fingers along f, half the depth before the
    straight fingertip centres along n (before the offset_z back-off).
    """
    if position.depth <= 0.0:
        return None
    d = HandDirections.of(side)
    center_f = 0.5 * (hand.thumb_base_f + hand.finger_base_f)
    reach = fingertip_reach(hand) - back_off_n(config, True)
    return d.to_H(center_f, 0.0, reach - 0.5 * position.depth)


def x_direction(side: str, fingertip: bool) -> np.ndarray:
    """The hand direction (in H) that offset_x acts along (and approach_x, palm grasps).

    The original gives the offsets along the iKin hand's x axis, the direction the real
    iCub's fingers point (docs/references.md#candidate-poses-of-the-original); our
    fingers stand along n and H's x is our pinch axis f. Palm grasps keep H's literal
    x; fingertip grasps map x to the finger direction n, since a shift along f would
    slide the fingertips off the object's end.
    """
    d = HandDirections.of(side)
    return d.n if fingertip else d.f


def final_pose(
    X_OH: RigidTransform, side: str, config: CandidateConfig, pivot_H: np.ndarray | None = None,
    turn: bool = True, fingertip: bool = False,
) -> RigidTransform:
    """Turn the wrist about y_H through pivot_H (default the object centre), then back off.

    The back-off is offset_x along -x_H and offset_z along -n.
    """
    d = HandDirections.of(side)
    sign = 1.0 if side == "left" else -1.0
    y_O = X_OH.rotation().matrix()[:, 1]
    R = RotationMatrix(_axis_angle(y_O, sign * config.wrist_turn * turn))
    pivot_O = np.zeros(3) if pivot_H is None else X_OH.multiply(np.asarray(pivot_H, float))
    X_turned = RigidTransform(R, pivot_O - R.multiply(pivot_O)) @ X_OH
    x = x_direction(side, fingertip)
    return X_turned @ RigidTransform(-config.offset_x * x - config.offset_z * d.n)


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def approach_pose(
    X_OH2: RigidTransform, side: str, config: CandidateConfig, fingertip: bool = False
) -> RigidTransform:
    """The approach waypoint (Sec. 3.5): the final pose shifted in H2 along -x and -n.

    x as in :func:`x_direction` (f for palm grasps, n for fingertip grasps);
    with the default approach_x = 0 the shift is approach_z along -n.
    """
    d = HandDirections.of(side)
    x = x_direction(side, fingertip)
    return X_OH2 @ RigidTransform(-config.approach_x * x - config.approach_z * d.n)


def _same(X: np.ndarray, Y: np.ndarray) -> bool:
    return bool(np.max(np.abs(X - Y)) < POSE_TOLERANCE)


def make_candidates(
    model: ObjectModel,
    side: str,
    positions: list[Position],
    hand: HandConfig | None = None,
    config: CandidateConfig | None = None,
) -> CandidateSet:
    """Candidates for the second hand `side`: positions x 2 orientations x symmetry group."""
    hand = hand or HandConfig()
    config = config or CandidateConfig()
    rotations = model.symmetry_rotations()
    poses: list[np.ndarray] = []
    candidates: list[Candidate] = []
    for position in positions:
        f_O = np.asarray(position.f_O, float)
        width = np.ptp(model.mesh.vertices @ (f_O / np.linalg.norm(f_O)))
        if width > config.max_pinch:
            raise ValueError(
                f"{model.name} {position.name}: {width:.3f} m across f, above {config.max_pinch}"
            )
        for sign, label in ((1.0, "+f"), (-1.0, "-f"))[: position.orientations]:
            X_contact = contact_pose(
                model, hand, side, position.n_O, sign * f_O, position.shift_O, position.depth,
                back_off_n(config, position.depth > 0.0),
            )
            X = final_pose(
                X_contact, side, config, grasp_point(hand, side, position, config),
                position.wrist_turn, position.depth > 0.0,
            )
            base = len(candidates)
            for k, R in enumerate(rotations):
                X_k = (RigidTransform(RotationMatrix(R)) @ X).GetAsMatrix4()
                if any(_same(X_k, P) for P in poses):
                    continue
                poses.append(X_k)
                pose = RigidTransform(X_k)
                candidates.append(
                    Candidate(
                        name=f"{position.name}{label}/{k}",
                        base=base,
                        symmetry=k,
                        xyz=[float(v) for v in pose.translation()],
                        rpy=[float(v) for v in RollPitchYaw(pose.rotation()).vector()],
                        fingertip=position.depth > 0.0,
                        fallback=position.fallback,
                    )
                )
    return CandidateSet(model.name, side, config, list(positions), candidates)


def candidate_path(object_name: str, second_hand: str) -> Path:
    return CANDIDATES_DIR / f"{object_name}.{second_hand}.yaml"


def save_candidates(candidates: CandidateSet, path: Path) -> None:
    header = (
        f"# Second-hand ({candidates.second_hand}) pose candidates X_OH2 for "
        f"{candidates.object}: xyz (m), rpy (rad) of H2 in the object frame O.\n"
        "# Written by scripts/generate_candidates.py; do not edit by hand.\n"
    )
    with written_as(path) as temporary:
        temporary.write_text(header + yaml_dump_typed(candidates))


def check_candidates(candidates: CandidateSet, model: ObjectModel, source: Path) -> None:
    """Raise UserInputError unless the file is consistent with the object and its symmetry."""

    def bad(what: str) -> UserInputError:
        return UserInputError(f"{source}: {what}; regenerate with scripts/generate_candidates.py")

    if candidates.object != model.name:
        raise bad(f"object {candidates.object!r} is not {model.name!r}")
    if candidates.second_hand not in SIDES:
        raise bad(f"second_hand {candidates.second_hand!r} is not one of {SIDES}")
    if not candidates.candidates:
        raise bad("no candidates")
    rotations = symmetry_rotations(model.spec.symmetry)
    for j, c in enumerate(candidates.candidates):
        if len(c.xyz) != 3 or len(c.rpy) != 3 or not np.all(np.isfinite([*c.xyz, *c.rpy])):
            raise bad(f"candidate {j} needs finite xyz and rpy of 3 numbers")
    poses = candidates.poses()
    for j, c in enumerate(candidates.candidates):
        if not 0 <= c.base <= j or not 0 <= c.symmetry < len(rotations):
            raise bad(f"candidate {j} has base {c.base} / symmetry {c.symmetry} out of range")
        expected = np.eye(4)
        expected[:3, :3] = rotations[c.symmetry]
        if not _same(expected @ poses[c.base], poses[j]):
            raise bad(f"candidate {j} is not symmetry {c.symmetry} of candidate {c.base}")
    for R in rotations:
        T = np.eye(4)
        T[:3, :3] = R
        gaps = np.array([np.abs(T @ P - poses).max(axis=(1, 2)).min() for P in poses])
        missing = np.flatnonzero(gaps >= POSE_TOLERANCE)
        if len(missing):
            raise bad(f"the image of candidate {missing[0]} under a symmetry is missing")


def generic_positions(model: ObjectModel) -> list[Position]:
    """Positions for an object that brings only its mesh (a user's object YAML).

    The first hand pinches x_O at the middle of z_O, so the second hand takes
    the -y_O side shifted 0.3 of the height along z_O (a palm grasp) and the top
    face as a fingertip grasp 30 mm deep, each pinched
    across x_O in both orientations (duplicates under the symmetry group merge).
    """
    height = float(model.dimensions[2])
    return [
        Position("side", [0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.3 * height], 2),
        Position("top", [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0], 2,
                 depth=0.03, wrist_turn=False),
    ]


def is_registered(model: ObjectModel) -> bool:
    """Whether the object is one of the registered (paper's) objects under models/objects,
    not a user's object YAML file."""
    return model.yaml_path.parent.parent == OBJECTS_DIR


def candidates_for(model: ObjectModel, second_hand: str) -> CandidateSet:
    """The candidates of an object: its committed file (the registered objects), or for a
    user's object ones generated from its mesh by :func:`generic_positions`, once, into the
    cache (keyed on the object's files)."""
    committed = candidate_path(model.name, second_hand)
    if committed.is_file() or is_registered(model):
        return load_candidates(model, second_hand, committed)
    cached = cache_dir("candidates") / f"{model.name}-{fingerprint(model)}.{second_hand}.yaml"
    if not cached.is_file():
        try:
            generic = make_candidates(model, second_hand, generic_positions(model))
        except ValueError as error:  # the generic positions pinch x_O, wider than the hand
            raise UserInputError(
                f"{model.yaml_path}: the generic candidates cannot pinch it ({error}); use "
                "--candidates synth (pose_selection.candidates: synth)") from None
        save_candidates(generic, cached)
    return load_candidates(model, second_hand, cached)


def load_candidates(model: ObjectModel, second_hand: str, path: Path | None = None) -> CandidateSet:
    """Read and check the candidates of an object for the second hand."""
    path = Path(path) if path is not None else candidate_path(model.name, second_hand)
    if not path.is_file():
        raise UserInputError(
            f"{path}: no candidate file for {model.name} ({second_hand} hand); "
            "run scripts/generate_candidates.py"
        )
    candidates = load_yaml_file(CandidateSet, path)
    check_candidates(candidates, model, path)
    if candidates.second_hand != second_hand:
        raise UserInputError(f"{path}: candidates are for the {candidates.second_hand} hand")
    return candidates
