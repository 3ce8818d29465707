"""The first hand's in-hand grasp of `--grasp auto`: of its synthesized grasps, the one that
leaves the pose selection the most second-hand candidates.

One rule with the selection: the second-hand candidates counted for a first grasp are the
selection's own (:class:`.engine.PoseSelectionEngine` on the synthesized set) that pass its
screens before any IK with the object held at that grasp and the arms home: the hands'
boxes and the fingers' reach (:meth:`~.engine.PoseSelectionEngine.first_hand_clear`) and the
weight's moment (:meth:`~.engine.PoseSelectionEngine.home_moments`). The FIRST_SELECTED
best-counted grasps then go through the whole selection, and the first of them for which it
selects a candidate is chosen, so that the IK, the approach and the retreat count too.
"""

import dataclasses

import numpy as np
from pydrake.math import RigidTransform

from handover_drake.errors import UserInputError
from handover_drake.objects import ObjectModel
from handover_drake.pose_selection.candidates import Candidate, CandidateConfig, CandidateSet
from handover_drake.pose_selection.config import AvoidanceConfig, PoseSelectionConfig
from handover_drake.pose_selection.engine import PoseSelectionEngine
from handover_drake.pose_selection.synthesis import SynthesisConfig, SynthesisResult, synthesize
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.hands import HandConfig

FIRST_CONSIDERED = 64
"""First-hand grasps (symmetry orbits, least grip first) among which `--grasp auto` chooses:
the first hand carries the object longest, and each is screened against every second-hand
candidate."""
FIRST_SELECTED = 4
"""The best-counted first grasps run through the whole selection (each about 0.1-0.3 s)."""


def _subset(candidates: CandidateSet, keep: np.ndarray, model: ObjectModel) -> CandidateSet:
    """The candidates `keep` (indices, in order) as a set of their own: each one's base
    becomes the first kept image of its orbit and its symmetry the group element that maps
    that image onto it (R_m = R_k R_k0^T)."""
    rotations = model.symmetry_rotations()
    first_of: dict[int, int] = {}
    kept: list[Candidate] = []
    for new, j in enumerate(keep):
        c = candidates.candidates[int(j)]
        base = first_of.setdefault(c.base, new)
        k0 = candidates.candidates[int(keep[base])].symmetry
        R = rotations[c.symmetry] @ rotations[k0].T
        m = int(np.argmin(np.abs(rotations - R).max(axis=(1, 2))))
        kept.append(dataclasses.replace(c, base=base, symmetry=m))
    return CandidateSet(candidates.object, candidates.second_hand, candidates.config,
                        list(candidates.positions), kept)


def first_grasps(model: ObjectModel, first_hand: str, hand: HandConfig,
                 avoidance: AvoidanceConfig, config: SynthesisConfig) -> SynthesisResult:
    """The first hand's FIRST_CONSIDERED synthesized orbits, placed with no back-off
    (CandidateConfig offset_z 0): a palm grasp has the object PALM_GAP off the palm, as the
    named grasps of :func:`..station.placement.object_pose_in_hand`, where the first hand
    holds it."""
    first = synthesize(model, first_hand, hand, config, avoidance, CandidateConfig(offset_z=0.0))
    bases = sorted({c.base for c in first.candidates.candidates})[:FIRST_CONSIDERED]
    keep = np.flatnonzero(np.isin([c.base for c in first.candidates.candidates], bases))
    return dataclasses.replace(
        first, candidates=_subset(first.candidates, keep, model), proximal=first.proximal[keep],
        moment_arm=first.moment_arm[keep], finger_spread=first.finger_spread[keep],
        contacts_O=first.contacts_O[keep])


def screened_counts(engine: PoseSelectionEngine, first: SynthesisResult) -> np.ndarray:
    """For each first-hand grasp X_OH1 (its touching angles from the synthesis): how many of
    the engine's candidates pass its screens before IK, arms home (module docstring): (N1,)
    int. Images of one grasp under the symmetry group share a count (the engine's set is
    closed under the group), so each is computed for the base grasps only."""
    q_home = engine.chain.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])
    light = ~engine.home_moments(q_home)[1]
    poses = first.candidates.poses()
    counts = np.zeros(len(poses), int)
    for i in sorted({c.base for c in first.candidates.candidates}):
        clear = engine.first_hand_clear(RigidTransform(poses[i]).inverse(), first.proximal[i])
        counts[i] = int((clear & light).sum())
    for j, c in enumerate(first.candidates.candidates):
        counts[j] = counts[c.base]
    return counts


def choose_first_grasp(engine: PoseSelectionEngine, first: SynthesisResult
                       ) -> tuple[int, np.ndarray]:
    """The first grasp (index into `first`) chosen by the rule of the module docstring, and
    every grasp's :func:`screened_counts`: among the FIRST_SELECTED best-counted (the
    earliest, the least grip, on a tie), the first for which the selection, arms home, finds
    a candidate; the best-counted when none does; -1 when no grasp has a count."""
    counts = screened_counts(engine, first)
    order = [int(i) for i in np.argsort(-counts, kind="stable") if counts[i] > 0]
    poses = first.candidates.poses()
    for i in order[:FIRST_SELECTED]:
        selection = engine.select(RigidTransform(poses[i]).inverse(), HOME_ARM["first"],
                                  HOME_ARM["second"], first.proximal[i])
        if selection.selected >= 0:
            return i, counts
    return (order[0] if order else -1), counts


def first_hand_grasp(
    model: ObjectModel, first_hand: str, hand: HandConfig | None = None,
    avoidance: AvoidanceConfig | None = None, config: SynthesisConfig | None = None,
) -> tuple[RigidTransform, int]:
    """X_H1O of `--grasp auto` (:func:`choose_first_grasp` among :func:`first_grasps`, against
    the engine the handover selects with, on the synthesized set) and its screened count.
    Raises a one-line UserInputError when no first grasp leaves any second-hand candidate
    through the screens."""
    hand = hand or HandConfig()
    avoidance = avoidance or AvoidanceConfig()
    config = config or SynthesisConfig()
    first = first_grasps(model, first_hand, hand, avoidance, config)
    engine = PoseSelectionEngine(model, first_hand, PoseSelectionConfig(
        hand=hand, avoidance=avoidance, candidates="synth"))
    index, counts = choose_first_grasp(engine, first)
    if index < 0:
        raise UserInputError(
            f"{model.yaml_path}: cannot be handed over: no grasp of the {first_hand} hand "
            f"({len(counts)} synthesized) leaves the other hand a candidate clear of it and "
            "within its grip's moment")
    return RigidTransform(first.candidates.poses()[index]).inverse(), int(counts[index])
