"""Palm grasps and fingertip pinches: how far the object is off the palm
(station.placement.palm_clearance), the synthesized palm grasps resting on the palm, and the
first hand's stabilizer holding alpha_o on a pinch (grasp.wiring.add_hand_controller)."""

import math

import numpy as np
import pytest
import trimesh
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import DiagramBuilder

from handover_drake.grasp.wiring import add_hand_controller
from handover_drake.objects import load_object
from handover_drake.pose_selection.candidates import CandidateConfig
from handover_drake.pose_selection.synthesis import SynthesisConfig, synthesize
from handover_drake.scenario import load_scenario
from handover_drake.station.builder import build_station
from handover_drake.station.hands import HandConfig, HandDirections
from handover_drake.station.placement import (
    PALM_GAP,
    PALM_REACH,
    is_fingertip_pinch,
    object_pose_in_hand,
    palm_clearance,
)

RAY_TOLERANCE = 1e-5
"""m: Open3D casts rays in float32."""


def shifted(X_HO: RigidTransform, p_H: np.ndarray) -> RigidTransform:
    return RigidTransform(X_HO.rotation(), X_HO.translation() + p_H)


class TestPalmClearance:
    def test_named_grasp_rests_palm_gap_off_the_palm(self):
        model, hand = load_object("sugar_box"), HandConfig()
        for side in ("left", "right"):
            X_HO = object_pose_in_hand(model, hand, side, "lateral")
            assert palm_clearance(model, hand, side, X_HO) == pytest.approx(
                PALM_GAP, abs=RAY_TOLERANCE)
            assert not is_fingertip_pinch(model, hand, side, X_HO)

    def test_moved_off_the_palm_along_its_normal(self):
        model, hand = load_object("sugar_box"), HandConfig()
        n = HandDirections.of("left").n
        X_HO = shifted(object_pose_in_hand(model, hand, "left", "lateral"), 0.02 * n)
        assert palm_clearance(model, hand, "left", X_HO) == pytest.approx(
            PALM_GAP + 0.02, abs=RAY_TOLERANCE)
        assert is_fingertip_pinch(model, hand, "left", X_HO)

    def test_beside_the_palm_nothing_is_under_it(self):
        model, hand = load_object("sugar_box"), HandConfig()
        t = HandDirections.of("left").t
        X_HO = shifted(object_pose_in_hand(model, hand, "left", "lateral"), 0.5 * t)
        assert palm_clearance(model, hand, "left", X_HO) == math.inf
        assert is_fingertip_pinch(model, hand, "left", X_HO)

    def test_parts_beside_the_palm_do_not_count(self, tmp_path):
        """A block over the palm 10 mm off its face, joined to a block beside the palm that
        reaches 30 mm past the face: the clearance is the 10 mm over the palm."""
        hand = HandConfig()
        d = HandDirections.of("left")
        half = np.asarray(hand.palm_half_extents)
        R_HO = np.column_stack([d.f, d.t, np.cross(d.f, d.t)])  # O's axes f, t, +-n in H
        sign = float(np.cross(d.f, d.t) @ d.n)
        over = trimesh.creation.box((0.03, 2 * half[1], 0.04))
        over.apply_translation([0.0, 0.0, sign * (half[2] + 0.01 + 0.02)])
        beside = trimesh.creation.box((0.03, 0.03, 0.08))
        beside.apply_translation([0.0, half[1] + 0.016, sign * (half[2] - 0.03 + 0.04)])
        mesh = trimesh.util.concatenate([over, beside])
        mesh.export(tmp_path / "step.stl")
        (tmp_path / "step.yaml").write_text("name: step\nmesh: step.stl\nmass: 0.1\n")
        model = load_object(tmp_path / "step.yaml")
        X_HO = RigidTransform(RotationMatrix(R_HO), np.zeros(3))
        lowest = float(np.min((model.mesh.vertices @ R_HO.T) @ d.n)) - half[2]
        assert lowest == pytest.approx(-0.03, abs=1e-9)
        assert palm_clearance(model, hand, "left", X_HO) == pytest.approx(
            0.01, abs=RAY_TOLERANCE)
        assert PALM_REACH < 0.01


class TestFirstHandHoldsAlpha:
    """The first hand's stabilizer gets hold_alpha = 1 from a constant source on a fingertip
    pinch, and nothing (the GMM steers) on a palm grasp; the second hand is never wired here."""

    @staticmethod
    def controllers(scenario):
        station = build_station(scenario)
        builder = DiagramBuilder()
        st = builder.AddSystem(station.diagram)
        controllers = {side: add_hand_controller(builder, st, station, side)
                       for side in ("left", "right")}
        diagram = builder.Build()
        return controllers, diagram, diagram.CreateDefaultContext()

    @staticmethod
    def hold_alpha(controller, context):
        port = controller.stabilizer.GetInputPort("hold_alpha")
        sub = controller.stabilizer.GetMyContextFromRoot(context)
        return port.Eval(sub)[0] if port.HasValue(sub) else None

    def test_palm_grasp_leaves_it_unconnected(self):
        controllers, _, context = self.controllers(load_scenario(object="sugar_box"))
        assert [c.holds_alpha for c in controllers.values()] == [False, False]
        assert self.hold_alpha(controllers["left"], context) is None

    def test_fingertip_pinch_holds_alpha(self):
        scenario = load_scenario(object="sugar_box")
        model, hand = load_object("sugar_box"), scenario.hand
        d = HandDirections.of(scenario.first_hand)
        X_HO = shifted(object_pose_in_hand(model, hand, scenario.first_hand, "lateral"),
                       0.015 * d.n)
        scenario.grasp = "auto"
        scenario.in_hand_pose = [*X_HO.translation(),
                                 *RollPitchYaw(X_HO.rotation()).vector()]
        controllers, _, context = self.controllers(scenario)
        assert controllers[scenario.first_hand].holds_alpha
        assert self.hold_alpha(controllers[scenario.first_hand], context) == 1.0
        assert not controllers[scenario.second_hand].holds_alpha
        assert self.hold_alpha(controllers[scenario.second_hand], context) is None


class TestSynthesizedPalmGrasps:
    def test_a_long_cylinder_rests_palm_gap_off_the_palm(self, tmp_path):
        """Every palm grasp of a 52 x 200 mm cylinder puts the part over the palm PALM_GAP
        off it, though the cylinder's ends reach past the palm; no fingertip pinch is
        nearer the palm than that."""
        mesh = trimesh.creation.cylinder(radius=0.026, height=0.2, sections=32)
        mesh.export(tmp_path / "can.stl")
        (tmp_path / "can.yaml").write_text("name: can\nmesh: can.stl\nmass: 0.3\n")
        model, hand = load_object(tmp_path / "can.yaml"), HandConfig()
        result = synthesize(model, "left", hand, SynthesisConfig(samples=60),
                            candidate_config=CandidateConfig(offset_z=0.0))
        kinds = np.array([c.fingertip for c in result.candidates.candidates])
        clearance = np.array([palm_clearance(model, hand, "left", RigidTransform(X).inverse())
                              for X in result.candidates.poses()])
        assert (~kinds).sum() > 0 and kinds.sum() > 0
        np.testing.assert_allclose(clearance[~kinds], PALM_GAP, atol=RAY_TOLERANCE)
        assert np.all(clearance[kinds] > PALM_GAP - RAY_TOLERANCE)
