"""The synthesized grasps wired in: --candidates synth for the second hand, --grasp auto for the
first, the objects that cannot be handed over refused before anything is simulated."""

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.math import RigidTransform, RollPitchYaw

from handover_drake.cli import main
from handover_drake.cli._common import scenario_from
from handover_drake.errors import UserInputError
from handover_drake.grasp.wiring import stabilizer_config
from handover_drake.objects import load_object
from handover_drake.pose_selection.config import PoseSelectionConfig
from handover_drake.pose_selection.engine import PoseSelectionEngine, candidate_source
from handover_drake.pose_selection.synthesis import second_hand_candidates
from handover_drake.scenario import load_scenario
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.hands import HandConfig, HandDirections
from handover_drake.station.placement import object_pose_in_hand, start_pose, touching_angles

X_FRAME = RigidTransform(RollPitchYaw(0.7, -1.1, 2.3), [0.031, -0.024, 0.043])
"""The user's mesh frame: turned and moved off the object, no axis along a face."""


def write_object(directory: Path, name: str, mesh: trimesh.Trimesh, mass: float,
                 frame: RigidTransform = X_FRAME) -> Path:
    """An object YAML in the documented schema and its STL, the mesh in `frame`."""
    mesh = mesh.copy()
    mesh.apply_transform(frame.GetAsMatrix4())
    mesh.export(directory / f"{name}.stl")
    path = directory / f"{name}.yaml"
    path.write_text(f"name: {name}\nmesh: {name}.stl\nmass: {mass}\n")
    return path


@pytest.fixture(scope="module")
def turned_box(tmp_path_factory) -> Path:
    """A 45 x 70 x 130 mm, 150 g box whose mesh frame is turned and offset."""
    return write_object(tmp_path_factory.mktemp("turned"), "turned_box",
                        trimesh.creation.box((0.045, 0.07, 0.13)), 0.15)


class TestCandidateSources:
    def test_default_is_paper_for_registered_and_synth_for_user_objects(self, turned_box):
        config = PoseSelectionConfig()
        assert candidate_source(config, load_object("sugar_box")) == "paper"
        assert candidate_source(config, load_object(turned_box)) == "synth"
        config.candidates = "paper"
        assert candidate_source(config, load_object(turned_box)) == "paper"

    def test_unknown_source_refused(self):
        with pytest.raises(UserInputError, match="pose_selection.candidates 'grasp-studio' is "
                                                 "not valid; choose one of paper, synth"):
            PoseSelectionConfig(candidates="grasp-studio").validate()

    def test_synthesized_set_is_every_grasp_the_first_hand_screened_per_pose(self):
        model = load_object("sugar_box")
        hand = HandConfig()
        X_H1O = object_pose_in_hand(model, hand, "left", "lateral")
        pool = second_hand_candidates(model, "left")
        assert pool.second_hand == "right" and len(pool.candidates) >= 100
        engine = PoseSelectionEngine(model, "left", PoseSelectionConfig(candidates="synth"))
        assert [c.name for c in engine.candidates.candidates] == [
            c.name for c in pool.candidates]
        # The lateral grasp holds the box's middle: the selection's screen drops most
        # pinches there at that pose, and keeps others.
        clear = engine.first_hand_clear(X_H1O)
        middle = np.abs(pool.poses()[:, 2, 3]) < 0.01
        assert middle.any() and clear[middle].sum() < middle.sum() // 2
        assert clear[~middle].any()
        # Each candidate is its symmetry image of its base.
        rotations = model.symmetry_rotations()
        poses = pool.poses()
        for j, c in enumerate(pool.candidates):
            assert c.base <= j
            np.testing.assert_allclose(poses[j][:3, :3],
                                       rotations[c.symmetry] @ poses[c.base][:3, :3], atol=1e-9)

    def test_the_engine_selects_among_the_synthesized_set(self):
        model = load_object("sugar_box")
        X_H1O = object_pose_in_hand(model, HandConfig(), "left", "lateral")
        engine = PoseSelectionEngine(model, "left", PoseSelectionConfig(candidates="synth"))
        assert len(engine.candidates.candidates) > 32
        selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        best = selection.candidates[selection.selected]
        assert best.feasible and best.solved  # Ipopt confirmed the pick
        solved = sum(c.solved for c in selection.candidates)
        assert 1 <= solved < len(selection.candidates) // 4  # Ipopt on the best few only


class TestAutoGrasp:
    def test_first_grasp_is_where_the_station_and_the_grip_put_the_object(self, turned_box):
        args = argparse.Namespace(scenario=None, object=str(turned_box), first_hand="left",
                                  grasp=None, seed=None)
        scenario = scenario_from(args)
        assert scenario.grasp == "auto" and len(scenario.in_hand_pose) == 6
        model = load_object(turned_box)
        hand = scenario.hand
        X_start = start_pose(model, hand, "left", "auto", 0.0, scenario.in_hand_pose)
        X_H1O = RigidTransform(RollPitchYaw(scenario.in_hand_pose[3:]), scenario.in_hand_pose[:3])
        np.testing.assert_allclose(X_start.GetAsMatrix4(), X_H1O.GetAsMatrix4(), atol=1e-12)
        with pytest.raises(ValueError, match="grasp auto needs the scenario's in_hand_pose"):
            start_pose(model, hand, "left", "auto", 0.0, [])
        # The fingers close on it and the object keeps off the palm.
        proximal = touching_angles(model, hand, "left", X_start, scenario.distal_angle)
        assert np.all(proximal > hand.joint_lower)
        d = HandDirections.of("left")
        near = np.min((model.mesh.vertices @ X_start.rotation().matrix().T
                       + X_start.translation()) @ d.n)
        assert near >= hand.palm_half_extents[2] - 1e-9
        # The first hand's grip counts the moment at that grasp, not at a named one.
        config = stabilizer_config(scenario, model, "left")
        assert config.object_position.grip_strength >= 1.5

    def test_the_first_hand_is_screened_where_the_estimate_puts_the_object(self, tmp_path):
        """A flat 28 x 85 x 73 mm box (no symmetry declared) grasped at X_grasp and
        estimated at X_estimate, where it settled in a simulated handover: another of the
        box's images, 48 mm off. Every second-hand grasp clear of the first hand at the
        grasp meets it at the estimate, and the selection there still finds one."""
        frame = RigidTransform(RollPitchYaw(2.1710, -0.7282, -0.5094), [-0.0116, 0.0497, 0.0481])
        path = write_object(tmp_path, "flat_box", trimesh.creation.box((0.028, 0.085, 0.073)),
                            0.097, frame)
        model = load_object(path)
        X_grasp = RigidTransform(RollPitchYaw(2.6990, 0.0819, -1.6454), [0.0643, -0.0222, 0.0956])
        X_estimate = RigidTransform(RollPitchYaw(-0.5222, 0.3164, -1.7385),
                                    [-0.0663, 0.0029, 0.0541])
        engine = PoseSelectionEngine(model, "right", PoseSelectionConfig(candidates="synth"))
        at_grasp, at_estimate = (engine.first_hand_clear(X) for X in (X_grasp, X_estimate))
        assert at_grasp.any() and not (at_grasp & at_estimate).any()
        selection = engine.select(X_estimate, HOME_ARM["first"], HOME_ARM["second"])
        assert selection.selected >= 0 and at_estimate[selection.selected]

    def test_select_pose_on_a_turned_user_object(self, turned_box, capsys):
        assert main(["select-pose", "--object", str(turned_box), "--json"]) == 0
        selection = json.loads(capsys.readouterr().out)
        assert len(selection["candidates"]) > 32
        assert selection["candidates"][selection["selected"]]["feasible"]

    def test_a_tilted_initial_pose_is_refused_for_auto(self, turned_box):
        with pytest.raises(UserInputError, match="grasp auto takes a tilt-free initial pose"):
            load_scenario(object=str(turned_box), grasp="auto", initial_pose="b")


class TestCannotHandOver:
    def test_generic_candidates_too_wide_is_a_one_line_error(self, turned_box, capsys):
        assert main(["select-pose", "--object", str(turned_box), "--candidates", "paper"]) == 2
        captured = capsys.readouterr()
        assert captured.err.count("\n") == 1
        assert captured.err.rstrip().endswith(
            "use --candidates synth (pose_selection.candidates: synth)")

    @pytest.mark.parametrize("command", [["run", "--max-time", "0.01"], ["select-pose"]])
    @pytest.mark.parametrize(("extents", "mass", "scale", "message"), [
        ((0.09, 0.10, 0.12), 0.2, 1.0,
         "cannot be handed over: thing: its narrowest graspable width is 90 mm, wider than "
         "the hand's 75 mm pinch"),
        ((0.04, 0.06, 0.12), 4.0, 1.0,
         "cannot be handed over: thing: its mass 4 kg with friction 0.8 needs more grip than "
         "the hand's 15 N; give at most 2.45 kg (or more friction)"),
        ((0.04, 0.06, 0.12), 0.2, 1000.0, "larger than 1 m; set mesh_scale: 0.001"),
    ])
    def test_one_line_and_exit_2_before_simulating(self, tmp_path, capsys, command, extents,
                                                   mass, scale, message):
        mesh = trimesh.creation.box(extents)
        mesh.apply_scale(scale)
        path = write_object(tmp_path, "thing", mesh, mass)
        assert main([*command, "--object", str(path)]) == 2
        captured = capsys.readouterr()
        assert captured.out == ""
        assert captured.err.count("\n") == 1
        assert message in captured.err
