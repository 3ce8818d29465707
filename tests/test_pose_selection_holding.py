"""The weight-moment limit from the second hand's grip (pose_selection.holding)."""

import dataclasses
import math

import numpy as np
import pytest
import trimesh
import yaml
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    CalcContactFrictionFromSurfaceProperties,
    CoulombFriction,
)
from pydrake.systems.framework import DiagramBuilder

from handover_drake.errors import UserInputError
from handover_drake.grasp.wiring import automatic_grip_strength
from handover_drake.objects import load_object
from handover_drake.pose_selection.candidates import (
    CANDIDATES_DIR,
    CandidateConfig,
    candidate_path,
    load_candidates,
)
from handover_drake.pose_selection.engine import PoseSelectionEngine
from handover_drake.pose_selection.holding import (
    FINGERTIP_FRICTION,
    contact_friction,
    holdable_moment,
    palm_levers,
    patch_twist,
    strongest_grip,
)
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.config import GRAVITY
from handover_drake.station.hands import HandConfig, HandDirections, hand_sdf
from handover_drake.station.placement import object_pose_in_hand

HAND = HandConfig()
GRID_STEP = 2.0 * HAND.palm_half_extents[1] / 40  # palm_levers' ray spacing along t (m)


class TestHoldableMoment:
    def test_the_limit_for_a_stated_grip_is_the_formula(self):
        """0.5 kg, object friction 0.8 against the fingertips' 1, grip 9 N, fingers 30 mm
        apart, a palm face 20 mm half-wide, the default 7 mm, 1e6 Pa fingertips."""
        mu = 2 * 0.8 * 1.0 / 1.8
        weight = 0.5 * GRAVITY

        def twist(force: float) -> float:
            depth = math.sqrt(force / (math.pi * 1.0e6))
            return 8 / 15 * mu * force * math.sqrt(2 * 0.007 * depth)

        expected = ((mu * 4.5 - weight / 4) * 0.03 + twist(9.0) + 2 * twist(4.5)
                    + (2 * mu * 9.0 - weight) * 0.02) / 1.5
        assert holdable_moment(0.5, contact_friction(0.8), 9.0, 0.03, 0.02, HAND) == (
            pytest.approx(expected, rel=1e-12))
        assert expected == pytest.approx(0.2289, abs=5e-4)

    def test_a_fingertip_grasp_has_no_palm_term_and_point_fingertips_no_twist(self):
        points = dataclasses.replace(HAND, fingertip_hydroelastic_modulus=0.0)
        mu, weight = contact_friction(0.8), 0.2 * GRAVITY
        assert patch_twist(5.0, mu, points) == 0.0
        assert holdable_moment(0.2, mu, 4.0, 0.03, 0.0, points) == pytest.approx(
            (mu * 2.0 - weight / 4) * 0.03 / 1.5, rel=1e-12)

    def test_a_grip_too_weak_for_the_weight_holds_no_couple(self):
        mu = contact_friction(0.8)
        grip = 4.0 * GRAVITY / (8.0 * mu)  # each finger's mu g / 2 = m g / 16 < m g / 4
        points = dataclasses.replace(HAND, fingertip_hydroelastic_modulus=0.0)
        assert holdable_moment(4.0, mu, grip, 0.03, 0.0, points) == 0.0

    def test_the_contact_friction_is_drakes_combination(self):
        combined = CalcContactFrictionFromSurfaceProperties(
            CoulombFriction(0.8, 0.8), CoulombFriction(FINGERTIP_FRICTION, FINGERTIP_FRICTION))
        assert contact_friction(0.8) == pytest.approx(combined.static_friction(), rel=1e-12)
        assert contact_friction(0.8) == pytest.approx(0.8888888888888888, rel=1e-12)

    def test_the_built_fingertips_have_that_friction(self):
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.002)
        Parser(plant).AddModelsFromString(hand_sdf(HAND, "right"), "sdf")
        plant.Finalize()
        inspector = scene_graph.model_inspector()
        tips = [g for g in inspector.GetAllGeometryIds()
                if inspector.GetName(g).endswith("fingertip")
                and inspector.GetProximityProperties(g) is not None]
        assert len(tips) == 3
        for g in tips:
            friction = inspector.GetProximityProperties(g).GetProperty(
                "material", "coulomb_friction")
            assert friction.static_friction() == FINGERTIP_FRICTION
            assert friction.dynamic_friction() == FINGERTIP_FRICTION

    def test_the_strongest_grip_is_the_thumbs_effort_over_its_length(self):
        assert strongest_grip(HAND) == pytest.approx(2.0 / (0.026 + 0.0388), rel=1e-12)


def box_in_front_of_palm(extents, turn_about_f: float = 0.0) -> tuple[trimesh.Trimesh, np.ndarray]:
    """A box (extents along f, t, n of the left hand) 4 mm in front of the palm, turned about
    f through its centre; its mesh in O and X_OH2 (1, 4, 4)."""
    d = HandDirections.of("left")
    box = trimesh.creation.box(extents=extents)
    c, s = math.cos(turn_about_f), math.sin(turn_about_f)
    turn = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    lowest = float(np.min((box.vertices @ turn.T)[:, 2]))
    X_H2O = np.eye(4)
    X_H2O[:3, :3] = np.column_stack([d.f, d.t, d.n]) @ turn
    X_H2O[:3, 3] = d.n * (HAND.palm_half_extents[2] + 0.004 - lowest)
    return box, np.linalg.inv(X_H2O)[None]


class TestPalmLevers:
    def test_a_face_wider_than_the_palm_gives_the_palms_half_width(self):
        box, X_OH2 = box_in_front_of_palm([0.04, 0.2, 0.05])
        assert palm_levers(box.vertices, box.faces, X_OH2, HAND, "left")[0] == (
            pytest.approx(HAND.palm_half_extents[1], abs=1e-9))

    def test_a_narrow_face_gives_its_half_width(self):
        box, X_OH2 = box_in_front_of_palm([0.04, 0.02, 0.05])
        assert palm_levers(box.vertices, box.faces, X_OH2, HAND, "left")[0] == (
            pytest.approx(0.01, abs=GRID_STEP))

    def test_an_edge_towards_the_palm_gives_none(self):
        box, X_OH2 = box_in_front_of_palm([0.04, 0.05, 0.05], math.radians(45.0))
        assert palm_levers(box.vertices, box.faces, X_OH2, HAND, "left")[0] <= GRID_STEP


@pytest.fixture(scope="module")
def bottle_from_below():
    model = load_object("mustard_bottle")
    engine = PoseSelectionEngine(model, first_hand="left")
    X_H1O = object_pose_in_hand(model, HandConfig(), "left", "bottom")
    return engine, X_H1O


class TestWeightMomentLimit:
    def test_the_engines_limit_is_the_formula_at_the_second_grip(self, bottle_from_below):
        engine, _ = bottle_from_below
        model = engine.model
        hull = model.mesh.convex_hull
        levers = palm_levers(hull.vertices, hull.faces, engine.candidates.poses(), HAND,
                             engine.second_hand)
        for j, c in enumerate(engine.candidates.candidates):
            if not np.isfinite(engine.finger_spread[j]):
                continue
            assert not c.fingertip
            grip = automatic_grip_strength(model, "second", 0.0, engine.finger_spread[j])
            assert engine.moment_limit[j] == pytest.approx(holdable_moment(
                model.spec.mass, contact_friction(0.8), grip, engine.finger_spread[j],
                levers[j], HAND), rel=1e-12)

    def test_the_bottles_side_50_mm_up_holds_less_than_its_side_20_mm_up(self,
                                                                       bottle_from_below):
        """Its 50 mm side's face meets the palm on one side of the pinch (the bottle tapers
        towards its cap), its 20 mm side's across it: the rule, not a per-file number, lets
        the bottle held from below be taken near its centre of mass."""
        engine, X_H1O = bottle_from_below
        names = [c.name for c in engine.candidates.candidates]
        limit = dict(zip(names, engine.moment_limit, strict=True))
        assert max(limit[n] for n in names if n.startswith("side")) < 0.21
        assert min(limit[n] for n in names if n.startswith("near")) > 0.33
        selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        heavy = [c.name for c in selection.candidates if "its grip holds" in c.reason]
        assert sorted(heavy) == ["side+f/0", "side+f/1", "side-f/0", "side-f/1"]
        assert selection.candidates[selection.selected].name == "near+f/1"

    def test_a_candidate_just_over_its_limit_is_rejected_and_just_under_kept(
            self, bottle_from_below):
        engine, X_H1O = bottle_from_below
        rule = engine.moment_limit.copy()
        try:
            first = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
            j = first.selected
            q_home = engine.chain.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])
            asked = engine.model.spec.mass * GRAVITY * engine.gravity_moment_arm(
                j, [first.candidates[j].q, q_home])
            engine.moment_limit[j] = asked * (1.0 + 1e-6)
            kept = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
            assert kept.selected == j
            engine.moment_limit[j] = asked * (1.0 - 1e-6)
            over = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
            assert not over.candidates[j].feasible
            assert over.candidates[j].reason.startswith(
                f"the weight's moment about the second hand's pinch axis, {asked:.3f} N m")
            assert over.selected != j
        finally:
            engine.moment_limit = rule


class TestCandidateFiles:
    def test_no_candidate_file_names_a_moment_limit(self):
        fields = {f.name for f in dataclasses.fields(CandidateConfig)}
        assert not any("moment" in name for name in fields)
        files = sorted(CANDIDATES_DIR.glob("*.yaml"))
        assert len(files) == 10
        for path in files:
            config = yaml.safe_load(path.read_text())["config"]
            assert set(config) <= fields, path

    def test_a_file_that_still_names_one_is_refused_in_one_line(self, tmp_path):
        model = load_object("mustard_bottle")
        text = candidate_path("mustard_bottle", "right").read_text()
        path = tmp_path / "mustard_bottle.right.yaml"
        path.write_text(text.replace("  max_pinch: 0.08\n",
                                     "  max_pinch: 0.08\n  max_weight_moment: 0.22\n"))
        with pytest.raises(UserInputError, match="max_weight_moment") as error:
            load_candidates(model, "right", path)
        assert "\n" not in str(error.value)
