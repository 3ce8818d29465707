"""Whether the object ends in the second hand (handover.pipeline): its surface within the
fingers' reach of the hand frame, not its centre within a fixed distance."""

import numpy as np
import pytest
import trimesh
from pydrake.math import RigidTransform

from handover_drake.handover.pipeline import finger_reach, surface_distance
from handover_drake.station.config import HandConfig
from handover_drake.station.hands import FINGERS, finger_base
from handover_drake.station.mesh_queries import MeshQueries

BOX = trimesh.creation.box((0.035, 0.089, 0.3))
"""A long box: held near one end, its centre is far from the hand."""


class TestFingerReach:
    def test_is_the_longest_finger_end_to_end(self):
        hand = HandConfig()
        for side in ("left", "right"):
            expected = max(np.linalg.norm(finger_base(hand, side, f)) + hand.proximal_lengths[k]
                           + hand.distal_lengths[k] + hand.fingertip_radius
                           for k, f in enumerate(FINGERS))
            assert finger_reach(hand, side) == pytest.approx(expected, abs=1e-12)
            assert 0.05 < finger_reach(hand, side) < 0.2


class TestSurfaceDistance:
    queries = MeshQueries(BOX.vertices, BOX.faces)

    def test_long_object_held_near_its_end(self):
        """The box's centre 157 mm from H along its long axis: its end is 7 mm off."""
        X_HO = RigidTransform([0.0, 0.0, 0.157])
        assert surface_distance(self.queries, X_HO) == pytest.approx(0.007, abs=1e-6)
        assert surface_distance(self.queries, X_HO) < finger_reach(HandConfig(), "left")

    def test_out_of_reach_and_inside(self):
        X_far = RigidTransform([0.0, 0.0, 0.15 + 0.13])
        assert surface_distance(self.queries, X_far) == pytest.approx(0.13, abs=1e-6)
        assert surface_distance(self.queries, X_far) > finger_reach(HandConfig(), "left")
        assert surface_distance(self.queries, RigidTransform([0.0, 0.0, 0.1])) == 0.0
