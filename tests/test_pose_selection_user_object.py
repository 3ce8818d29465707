"""Candidates for a user's object are derived from its mesh alone (no candidate file)."""

from pathlib import Path

import numpy as np
import trimesh

from handover_drake.objects import load_object
from handover_drake.pose_selection.candidates import candidates_for
from handover_drake.pose_selection.engine import PoseSelectionEngine
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.hands import HandConfig
from handover_drake.station.placement import object_pose_in_hand

HOME_FIRST, HOME_SECOND = np.array(HOME_ARM["first"]), np.array(HOME_ARM["second"])


def user_object(folder: Path) -> Path:
    trimesh.creation.box([0.042, 0.075, 0.150]).export(folder / "tea_box.stl")
    path = folder / "tea_box.yaml"
    path.write_text(
        "name: tea_box\nmesh: tea_box.stl\nmass: 0.15\nrgba: [0.1, 0.6, 0.2, 1.0]\n"
        "symmetry: {axis: z, order: 2, flip: true}\n"
    )
    return path


class TestUserObjectCandidates:
    def test_generated_from_the_mesh_and_closed_under_symmetry(self, tmp_path, monkeypatch):
        monkeypatch.setenv("HANDOVER_DRAKE_CACHE", str(tmp_path / "cache"))
        model = load_object(user_object(tmp_path))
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

    def test_a_feasible_pose_is_selected(self, tmp_path, monkeypatch):
        monkeypatch.setenv("HANDOVER_DRAKE_CACHE", str(tmp_path / "cache"))
        model = load_object(user_object(tmp_path))
        engine = PoseSelectionEngine(model, "left")
        X_H1O = object_pose_in_hand(model, HandConfig(), "left", "lateral")
        selection = engine.select(X_H1O, HOME_FIRST, HOME_SECOND)
        assert selection.selected >= 0
        assert selection.candidates[selection.selected].feasible
