"""The hold experiment on the station: the sugar box through the handover motion."""

import types

import numpy as np
import pytest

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


class TestProximalSelector:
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


class TestStabilizerConfig:
    def test_switch_and_automatic_grip_strength(self):
        scenario = load_scenario(stabilization=False)
        station = build_station(scenario)
        config = stabilizer_config(scenario, station.object_model, scenario.first_hand)
        assert not config.stabilization
        # First hand: the moment of the weight about its pinch of the box (arm d, spread s)
        # asks m g / (2 mu) (1 + 4 d / s), a little above twice the two-pad minimum.
        model, hand = station.object_model, scenario.hand
        X_HO = station.X_H1O_start
        arm, spread = pinch_geometry(
            hand, "left", touching_angles(model, hand, "left", X_HO, scenario.distal_angle),
            scenario.distal_angle, X_HO.multiply(model.center_of_mass),
        )
        static = 0.514 * 9.81 / 1.6
        assert config.object_position.grip_strength == pytest.approx(
            static * (1 + 4 * arm / spread), abs=1e-7)
        assert config.object_position.grip_strength > 2 * static
        # The second hand's is the weight-only 3x here (the supervisor sets it per pose).
        second = stabilizer_config(scenario, station.object_model, scenario.second_hand)
        assert second.object_position.grip_strength == pytest.approx(3 * static, abs=1e-7)
        assert config.open_non_proximal == [scenario.distal_angle] * 3

    def test_a_light_object_gets_the_grip_floor(self):
        cup = load_object("little_cup")  # 20 g: 0.12 N static minimum
        assert automatic_grip_strength(cup, "first") == MIN_GRIP
        assert automatic_grip_strength(cup, "second") == MIN_GRIP
        box = load_object("chocolate_pudding_box")  # 187 g: above the floor
        assert automatic_grip_strength(box, "first") == pytest.approx(
            2 * 0.187 * 9.81 / 1.6, abs=1e-7)

    def test_the_first_hand_grip_is_capped(self):
        # The sugar box held by its top: the moment formula asks 17.7 N of the first hand.
        scenario = load_scenario(grasp="top")
        model = load_object("sugar_box")
        config = stabilizer_config(scenario, model, scenario.first_hand)
        assert config.object_position.grip_strength == MAX_FIRST_GRIP
        # The cap is the first hand's: the second hand's grip for the same pinch is not cut.
        arm, spread = 0.05, 0.03
        static = 0.514 * 9.81 / 1.6
        assert automatic_grip_strength(model, "first", arm, spread) == MAX_FIRST_GRIP
        assert automatic_grip_strength(model, "second", arm, spread) == pytest.approx(
            1.5 * static * (1 + 4 * arm / spread), abs=1e-7)


@pytest.fixture(scope="class")
def holds() -> types.SimpleNamespace:
    """The sugar box through the handover motion with stabilization (on) and without (off)."""
    return types.SimpleNamespace(
        on=hold_object(load_scenario(stabilization=True), "handover"),
        off=hold_object(load_scenario(stabilization=False), "handover"),
    )


class TestSugarBoxHandover:
    """Stabilization keeps the box within a few millimetres; the baseline lets it go."""

    def test_stabilized_box_is_held(self, holds):
        assert holds.on.status == "held"
        assert holds.on.error is None
        assert holds.on.displacement_mm < 3.0
        assert holds.on.rotation_deg < 3.0

    def test_grip_strength_tracks_its_target(self, holds):
        assert holds.on.final_grip_strength == pytest.approx(holds.on.grip_strength_target,
                                                             abs=0.3)

    def test_baseline_moves_measurably_more(self, holds):
        assert holds.off.status != "held"
        assert holds.off.displacement_mm > 3.0 * holds.on.displacement_mm + 5.0


class TestSavedGraspModel:
    def test_loads_and_predicts_for_the_stabilizer(self):
        from handover_drake.grasp.gmm import DEFAULT_GMM, GraspGMM

        gmm = GraspGMM.load(DEFAULT_GMM)
        assert gmm.n_outputs == 4
        rows = np.loadtxt(DEFAULT_GMM.with_suffix(".demonstrations.csv"), delimiter=",")
        predictions = [gmm.predict(row[:3]) for row in rows]
        # alpha_o follows the triangle L: every demonstration's within 0.05 rad, 0.025 rad rms
        # (its spread over the demonstrations is 0.06 rad, its range 0.23 rad).
        alpha_errors = np.array([alpha for alpha, _ in predictions]) - rows[:, 3]
        assert np.abs(alpha_errors).max() < 0.05
        assert np.sqrt(np.mean(alpha_errors**2)) < 0.025
        # The distal joints, demonstrated at several angles per L, come out within their range.
        distal = np.array([theta for _, theta in predictions])
        assert distal.shape == (len(rows), 3)
        assert np.all((distal >= rows[:, 4:].min()) & (distal <= rows[:, 4:].max()))
