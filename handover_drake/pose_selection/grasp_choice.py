"""Which in-hand grasp an object gets and whether the hands can hold it, checked before
anything is simulated: the named grasps for the shipped objects, grasp auto (the mesh's
synthesis, :mod:`.first_grasp`) for an object YAML file."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from handover_drake.objects import ObjectModel
    from handover_drake.scenario import Scenario
    from handover_drake.station.hands import HandConfig


def default_grasp(name_or_path: str) -> str:
    """lateral for a registered object, auto for an object YAML file."""
    from handover_drake.objects import registered_objects

    return "lateral" if name_or_path in registered_objects() else "auto"


def checked_object(name_or_path: str, hand: HandConfig | None = None, grasp: str = "lateral",
                   side: str = "right") -> ObjectModel:
    """The object (load_object) once the hands are known to hold it, so bad objects fail
    before any simulation: for a named grasp check_holdable (the weight, the width across
    x_O), for grasp auto check_graspable of the hand `side` (the weight, the narrowest
    graspable width); `hand` a HandConfig, None: the default hand."""
    from handover_drake.grasp.wiring import check_holdable
    from handover_drake.objects import load_object
    from handover_drake.pose_selection.synthesis import check_graspable
    from handover_drake.station.hands import HandConfig

    model = load_object(name_or_path)
    if grasp == "auto":
        check_graspable(model, side, hand or HandConfig())
    else:
        check_holdable(model, hand or HandConfig())
    return model


def resolve_auto_grasp(scenario: Scenario, model: ObjectModel) -> None:
    """Fill scenario.in_hand_pose for grasp auto (empty) from the grasp synthesis
    (pose_selection.first_grasp.first_hand_grasp)."""
    if scenario.grasp != "auto" or scenario.in_hand_pose:
        return
    from pydrake.math import RollPitchYaw

    from handover_drake.pose_selection.first_grasp import first_hand_grasp

    X_H1O, _ = first_hand_grasp(model, scenario.first_hand, scenario.hand,
                                scenario.pose_selection.avoidance)
    scenario.in_hand_pose = [*X_H1O.translation().tolist(),
                             *RollPitchYaw(X_H1O.rotation()).vector().tolist()]
