"""The hold rank: the centre of mass's distance from the second hand's pinch axis
(pose_selection.ranking, step 3, and the engine's com_distance)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform

from handover_drake.objects import load_object
from handover_drake.pose_selection.config import PoseSelectionConfig
from handover_drake.pose_selection.engine import PoseSelectionEngine
from handover_drake.pose_selection.ranking import rank_candidates
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.hands import HandConfig
from handover_drake.station.placement import object_pose_in_hand, pinch_geometry


class TestHoldRank:
    def test_a_pinch_axis_missing_the_centre_of_mass_ranks_below_one_through_it(self):
        """Candidate 0 is farther from the first hand (Eq. 10) but its pinch axis passes
        60 mm from the centre of mass, candidate 1's 1 mm: tied on Eq. 10 + 11 (1 each, the
        tie to the farther), the hold rank puts candidate 1 first."""
        distance, manipulability = [0.30, 0.20], [0.10, 0.20]
        paper = rank_candidates(distance, manipulability, [True, True])
        np.testing.assert_array_equal(paper.score, [1.0, 1.0])
        assert paper.selected == 0
        held = rank_candidates(distance, manipulability, [True, True], hold=[0.060, 0.001])
        np.testing.assert_array_equal(held.score, [1.0, 2.0])
        assert held.selected == 1
        np.testing.assert_array_equal(held.order, [1, 0])

    def test_only_feasible_candidates_count_in_the_hold_rank(self):
        """An infeasible candidate (nan: no finger reaches) neither scores nor lowers the
        others' hold ranks: candidate 2 (held nearest) scores 2 + 1 + 2, candidate 1
        1 + 0 + 1, candidate 0 0 + 2 + 0."""
        ranking = rank_candidates(
            distance=[0.1, 0.2, 0.3, 0.4], manipulability=[0.3, 0.1, 0.2, 0.5],
            feasible=[True, True, True, False], hold=[0.05, 0.03, 0.01, np.nan])
        np.testing.assert_array_equal(ranking.score, [2.0, 2.0, 5.0, -1.0])
        assert ranking.selected == 2

    def test_equal_holds_leave_the_papers_ranking(self):
        """Symmetric images share their hold: an equal hold adds the same rank to all."""
        distance, manipulability = [0.10, 0.20, 0.20], [0.5, 0.1, 0.3]
        paper = rank_candidates(distance, manipulability, [True] * 3)
        held = rank_candidates(distance, manipulability, [True] * 3, hold=[0.02] * 3)
        np.testing.assert_array_equal(held.score, paper.score)
        np.testing.assert_array_equal(held.order, paper.order)


@pytest.fixture(scope="module")
def sugar_box_left():
    model = load_object("sugar_box")
    return model, object_pose_in_hand(model, HandConfig(), "left", "lateral")


class TestEngineHold:
    def test_com_distance_is_the_pinch_geometrys_for_palm_and_fingertip_grasps(
            self, sugar_box_left):
        """The hold is the centre of mass's distance from the pinch axis for every grasp,
        also a palm grasp whose weight-moment arm is 0 (its palm takes the moment)."""
        model, _ = sugar_box_left
        engine = PoseSelectionEngine(model, "left")
        palm = ~np.array([c.fingertip for c in engine.candidates.candidates])
        assert palm.any()
        for j in np.flatnonzero(np.isfinite(engine.finger_spread)):
            expected, _ = pinch_geometry(
                engine.config.hand, engine.second_hand, engine.second_proximal[j],
                engine.config.avoidance.second_distal,
                RigidTransform(engine._X_OOj[j]).inverse().multiply(model.center_of_mass))
            assert engine.com_distance[j] == pytest.approx(expected, abs=1e-12)
            assert engine.moment_arm[j] == (0.0 if palm[j] else pytest.approx(expected))

    def test_the_selection_is_the_rank_sum_with_the_hold(self, sugar_box_left):
        """The selected candidate is the best of Eq. 10 + 11 + hold over the candidates left
        feasible; with hold_ranking off, of Eq. 10 + 11 alone."""
        model, X_H1O = sugar_box_left
        picks = {}
        for hold in (True, False):
            engine = PoseSelectionEngine(model, "left", PoseSelectionConfig(hold_ranking=hold))
            selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
            feasible = [c.feasible for c in selection.candidates]
            assert selection.selected >= 0
            assert selection.selected == rank_candidates(
                [c.distance for c in selection.candidates],
                [c.manipulability for c in selection.candidates], feasible,
                engine.com_distance if hold else None).selected
            picks[hold] = engine.com_distance[selection.selected]
        assert picks[True] <= picks[False]
