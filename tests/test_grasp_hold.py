"""The hold experiment on the station: the sugar box through the handover motion."""

import unittest

import numpy as np

from handover_drake.apps.hold import hold_object
from handover_drake.grasp.wiring import (
    MAX_FIRST_GRIP,
    MIN_GRIP,
    automatic_grip_strength,
    stabilizer_config,
)
from handover_drake.objects import load_object
from handover_drake.scenario import load_scenario
from handover_drake.station.builder import build_station
from handover_drake.station.hands import joint_names, proximal_selector
from handover_drake.station.placement import pinch_geometry, touching_angles


class TestProximalSelector(unittest.TestCase):
    def test_picks_the_proximal_joints_by_name(self):
        station = build_station(load_scenario())
        plant, hand = station.plant, station.hands["left"]
        context = plant.CreateDefaultContext()
        for k, name in enumerate(joint_names("left", "proximal")):
            plant.GetJointByName(name).set_angle(context, 0.1 * (k + 1))
        for name in joint_names("left", "distal"):
            plant.GetJointByName(name).set_angle(context, -0.5)
        x = plant.GetPositionsAndVelocities(context, hand)
        np.testing.assert_allclose(proximal_selector(plant, hand, "left") @ x, [0.1, 0.2, 0.3])


class TestStabilizerConfig(unittest.TestCase):
    def test_switch_and_automatic_grip_strength(self):
        scenario = load_scenario(stabilization=False)
        station = build_station(scenario)
        config = stabilizer_config(scenario, station.object_model, scenario.first_hand)
        self.assertFalse(config.stabilization)
        # First hand: the moment of the weight about its pinch of the box (arm d, spread s)
        # asks m g / (2 mu) (1 + 4 d / s), a little above twice the two-pad minimum.
        model, hand = station.object_model, scenario.hand
        X_HO = station.X_H1O_start
        arm, spread = pinch_geometry(
            hand, "left", touching_angles(model, hand, "left", X_HO, scenario.distal_angle),
            scenario.distal_angle, X_HO.multiply(model.center_of_mass),
        )
        static = 0.514 * 9.81 / 1.6
        self.assertAlmostEqual(config.object_position.grip_strength,
                               static * (1 + 4 * arm / spread))
        self.assertGreater(config.object_position.grip_strength, 2 * static)
        # The second hand's is the weight-only 3x here (the supervisor sets it per pose).
        second = stabilizer_config(scenario, station.object_model, scenario.second_hand)
        self.assertAlmostEqual(second.object_position.grip_strength, 3 * static)
        self.assertEqual(config.open_non_proximal, [scenario.distal_angle] * 3)

    def test_a_light_object_gets_the_grip_floor(self):
        cup = load_object("little_cup")  # 20 g: 0.12 N static minimum
        self.assertEqual(automatic_grip_strength(cup, "first"), MIN_GRIP)
        self.assertEqual(automatic_grip_strength(cup, "second"), MIN_GRIP)
        box = load_object("chocolate_pudding_box")  # 187 g: above the floor
        self.assertAlmostEqual(automatic_grip_strength(box, "first"), 2 * 0.187 * 9.81 / 1.6)

    def test_the_first_hand_grip_is_capped(self):
        # The sugar box held by its top: the moment formula asks 17.7 N of the first hand.
        scenario = load_scenario(grasp="top")
        model = load_object("sugar_box")
        config = stabilizer_config(scenario, model, scenario.first_hand)
        self.assertEqual(config.object_position.grip_strength, MAX_FIRST_GRIP)
        # The cap is the first hand's: the second hand's grip for the same pinch is not cut.
        arm, spread = 0.05, 0.03
        static = 0.514 * 9.81 / 1.6
        self.assertEqual(automatic_grip_strength(model, "first", arm, spread), MAX_FIRST_GRIP)
        self.assertAlmostEqual(automatic_grip_strength(model, "second", arm, spread),
                               1.5 * static * (1 + 4 * arm / spread))


class TestSugarBoxHandover(unittest.TestCase):
    """Stabilization keeps the box within a few millimetres; the baseline lets it go."""

    @classmethod
    def setUpClass(cls):
        cls.on = hold_object(load_scenario(stabilization=True), "handover")
        cls.off = hold_object(load_scenario(stabilization=False), "handover")

    def test_stabilized_box_is_held(self):
        self.assertEqual(self.on.status, "held")
        self.assertIsNone(self.on.error)
        self.assertLess(self.on.displacement_mm, 3.0)
        self.assertLess(self.on.rotation_deg, 3.0)

    def test_grip_strength_tracks_its_target(self):
        self.assertAlmostEqual(self.on.final_grip_strength, self.on.grip_strength_target,
                               delta=0.3)

    def test_baseline_moves_measurably_more(self):
        self.assertNotEqual(self.off.status, "held")
        self.assertGreater(self.off.displacement_mm, 3.0 * self.on.displacement_mm + 5.0)


class TestSavedGraspModel(unittest.TestCase):
    def test_loads_and_predicts_for_the_stabilizer(self):
        from handover_drake.grasp.gmm import DEFAULT_GMM, GraspGMM

        gmm = GraspGMM.load(DEFAULT_GMM)
        self.assertEqual(gmm.n_outputs, 4)
        rows = np.loadtxt(DEFAULT_GMM.with_suffix(".demonstrations.csv"), delimiter=",")
        alpha, distal = gmm.predict(rows[0, :3])
        self.assertTrue(rows[:, 3].min() - 0.1 <= alpha <= rows[:, 3].max() + 0.1)
        self.assertEqual(distal.shape, (3,))
