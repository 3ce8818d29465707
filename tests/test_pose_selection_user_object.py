"""Candidates for a user's object are derived from its mesh alone (no candidate file)."""

import numpy as np

from handover_drake.objects import load_object
from handover_drake.pose_selection.candidates import candidates_for
from handover_drake.pose_selection.engine import PoseSelectionEngine
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.hands import HandConfig
from handover_drake.station.placement import object_pose_in_hand

HOME_FIRST, HOME_SECOND = np.array(HOME_ARM["first"]), np.array(HOME_ARM["second"])


class TestUserObjectCandidates:
    def test_generated_from_the_mesh_and_closed_under_symmetry(self, tmp_path, user_object):
        model = load_object(user_object)
        candidates = candidates_for(model, "right")
        # 2 positions x 2 orientations x the 4 rotations of the box group, less duplicates.
        assert len(candidates.candidates) == 12
        assert len(list((tmp_path / "cache" / "candidates").glob("tea_box-*.right.yaml"))) == 1
        rotations = model.symmetry_rotations()
        for candidate in candidates.candidates:
            base = candidates.candidates[candidate.base].X_OH2.GetAsMatrix4()
            X = candidate.X_OH2.GetAsMatrix4()
            np.testing.assert_allclose(X[:3, :3], rotations[candidate.symmetry] @ base[:3, :3],
                                       atol=1e-9)

    def test_a_feasible_pose_is_selected(self, user_object):
        model = load_object(user_object)
        engine = PoseSelectionEngine(model, "left")
        X_H1O = object_pose_in_hand(model, HandConfig(), "left", "lateral")
        selection = engine.select(X_H1O, HOME_FIRST, HOME_SECOND)
        assert selection.selected >= 0
        assert selection.candidates[selection.selected].feasible
