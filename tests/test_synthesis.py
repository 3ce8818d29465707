"""Grasp synthesis from a mesh (handover_drake.pose_selection.synthesis) on synthetic meshes."""

from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.math import RigidTransform

from handover_drake.errors import UserInputError
from handover_drake.objects import load_object
from handover_drake.pose_selection.candidates import check_candidates
from handover_drake.pose_selection.config import AvoidanceConfig, PoseSelectionConfig
from handover_drake.pose_selection.engine import PoseSelectionEngine
from handover_drake.pose_selection.first_grasp import (
    FIRST_SELECTED,
    choose_first_grasp,
    first_grasps,
)
from handover_drake.pose_selection.synthesis import (
    SynthesisConfig,
    cannot_hand_over,
    check_graspable,
    max_pinch_width,
    narrowest_graspable_width,
    synthesize,
)
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.hands import HandConfig, HandDirections

BOX_GROUP = "symmetry: {axis: z, order: 2, flip: true}\n"
FAST = SynthesisConfig(samples=150)


def make_object(directory: Path, name: str, mesh: trimesh.Trimesh, mass: float,
                extra: str = "") -> object:
    mesh.export(directory / f"{name}.stl")
    (directory / f"{name}.yaml").write_text(
        f"name: {name}\nmesh: {name}.stl\nmass: {mass}\n{extra}")
    return load_object(directory / f"{name}.yaml")


def pinch_axes(result, side: str) -> np.ndarray:
    """The hand's f (thumb to fingers) of each candidate, in O: (N, 3)."""
    return result.candidates.poses()[:, :3, :3] @ HandDirections.of(side).f


def pinch_widths(result) -> np.ndarray:
    contacts = result.contacts_O
    return np.linalg.norm(0.5 * (contacts[:, 1] + contacts[:, 2]) - contacts[:, 0], axis=1)


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    directory = tmp_path_factory.mktemp("box")
    model = make_object(directory, "box", trimesh.creation.box((0.04, 0.06, 0.12)), 0.2,
                        BOX_GROUP)
    return model, synthesize(model, "right", config=FAST)


def test_box_is_pinched_across_each_width_that_fits_and_not_across_the_long_one(box):
    model, result = box
    assert 0.06 < max_pinch_width(HandConfig(), "right", AvoidanceConfig()) < 0.12
    axes = np.abs(pinch_axes(result, "right"))
    dominant = np.argmax(axes, axis=1)
    assert np.all(axes[np.arange(len(axes)), dominant] > 1.0 - 1e-9)  # along a face normal
    assert set(dominant.tolist()) == {0, 1}  # x (40 mm) and y (60 mm), never z (120 mm)
    widths = pinch_widths(result)
    expected = np.where(dominant == 0, 0.04, 0.06)
    assert np.max(np.abs(widths - expected)) < 1e-3
    assert len(result.candidates.candidates) >= 100
    assert result.counts["seeds"] >= 100
    check_candidates(result.candidates, model, Path("synthesized"))


def test_cylinder_grasps_are_closed_under_its_symmetry(tmp_path):
    cylinder = trimesh.creation.cylinder(radius=0.035, height=0.14, sections=32)
    model = make_object(tmp_path, "can", cylinder, 0.3,
                        "symmetry: {axis: z, order: 8, flip: true, continuous: true}\n")
    result = synthesize(model, "left", config=FAST)
    poses = result.candidates.poses()
    assert len(poses) >= 100
    check_candidates(result.candidates, model, tmp_path / "can.yaml")  # every image present
    for R in model.symmetry_rotations():
        T = np.eye(4)
        T[:3, :3] = R
        images = T @ poses
        gaps = np.abs(images[:, None] - poses[None]).max(axis=(2, 3)).min(axis=1)
        assert gaps.max() < 1e-6
    bases = [c.base for c in result.candidates.candidates]
    assert set(np.bincount(bases)[sorted(set(bases))]) == {16}  # 8 turns x flip, all distinct
    assert np.max(np.abs(pinch_axes(result, "left")[:, 2])) < 1e-9  # across the diameter only
    result.candidates.candidates.pop()
    with pytest.raises(UserInputError, match="under a symmetry is missing"):
        check_candidates(result.candidates, model, tmp_path / "can.yaml")


def test_mug_is_never_pinched_through_its_handle(tmp_path):
    body = trimesh.creation.cylinder(radius=0.035, height=0.09, sections=48)
    bars = [((0.035, 0.07), (-0.032, -0.02)), ((0.035, 0.07), (0.02, 0.032)),
            ((0.058, 0.07), (-0.032, 0.032))]
    handle = [trimesh.creation.box(
        (x[1] - x[0], 0.012, z[1] - z[0]),
        trimesh.transformations.translation_matrix((np.mean(x), 0.0, np.mean(z))))
        for x, z in bars]
    mug = trimesh.util.concatenate([body, *handle])
    model = make_object(tmp_path, "mug", mug, 0.3)
    result = synthesize(model, "right", config=FAST)
    assert len(result.candidates.candidates) >= 50
    contacts = result.contacts_O
    s = np.linspace(0.0, 1.0, 101)[None, None, :, None]
    segments = contacts[:, :1, None] + s * (contacts[:, 1:, None] - contacts[:, :1, None])
    x, y, z = np.moveaxis(segments, -1, 0)
    in_gap = (x > 0.0355) & (x < 0.0575) & (np.abs(z) < 0.0195) & (np.abs(y) < 0.006)
    assert not in_gap.any()
    on_body = np.all(np.hypot(contacts[..., 0], contacts[..., 1]) < 0.0355, axis=1)
    assert on_body.sum() >= 20


def test_first_hand_grasp_leaves_the_most_screened_second_hand_candidates(tmp_path):
    model = make_object(tmp_path, "bar", trimesh.creation.box((0.04, 0.05, 0.22)), 0.25,
                        BOX_GROUP)
    first = first_grasps(model, "left", HandConfig(), AvoidanceConfig(), FAST)
    engine = PoseSelectionEngine(model, "left", PoseSelectionConfig(candidates="synth"))
    index, counts = choose_first_grasp(engine, first)
    assert counts.max() > counts.min()
    assert counts[index] >= np.sort(counts)[-FIRST_SELECTED]  # among the best-counted
    # The count is the selection's own screens at that grasp, arms home.
    X_H1O = RigidTransform(first.candidates.poses()[index]).inverse()
    clear = engine.first_hand_clear(X_H1O, first.proximal[index])
    q_home = engine.chain.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])
    heavy = engine.home_moments(q_home)[1]
    assert counts[index] == (clear & ~heavy).sum() > 0
    selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"],
                              first.proximal[index])
    assert selection.selected >= 0 and clear[selection.selected]
    screened_out = [c.reason in ("hands collide on approach or at the final pose",
                                 "a finger of the second hand cannot reach the object")
                    for c in selection.candidates]
    np.testing.assert_array_equal(screened_out, ~clear)



def test_reasons_an_object_cannot_be_handed_over(tmp_path):
    fits = make_object(tmp_path, "fits", trimesh.creation.box((0.04, 0.06, 0.12)), 0.2)
    assert cannot_hand_over(fits) == ""
    check_graspable(fits)
    wide = make_object(tmp_path, "wide", trimesh.creation.box((0.09, 0.10, 0.12)), 0.2)
    assert narrowest_graspable_width(wide) == pytest.approx(0.09, abs=1e-6)
    assert cannot_hand_over(wide) == (
        "wide: its narrowest graspable width is 90 mm, wider than the hand's 75 mm pinch")
    heavy = make_object(tmp_path, "heavy", trimesh.creation.box((0.04, 0.06, 0.12)), 4.0)
    assert cannot_hand_over(heavy) == (
        "heavy: its mass 4 kg with friction 0.8 needs more grip than the hand's 15 N; give at "
        "most 2.45 kg (or more friction)")
    with pytest.raises(UserInputError) as error:  # refused when loaded, before any synthesis
        make_object(tmp_path, "mm", trimesh.creation.box((40.0, 60.0, 120.0)), 0.2)
    message = str(error.value)
    assert "\n" not in message
    assert message.endswith("the mesh is 120 m across (mesh_scale 1), larger than 1 m; "
                            "set mesh_scale: 0.001")
