"""Pose selection's fast paths: batched kinematics and pre-solve, the waypoint screen, and
the winners they must leave unchanged (issue 20, part 4)."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from handover_drake.objects import load_object
from handover_drake.pose_selection.config import PoseSelectionConfig
from handover_drake.pose_selection.engine import PoseSelectionEngine
from handover_drake.pose_selection.ik import TwoArmChain, orientation_error
from handover_drake.pose_selection.kinematics import rotation_vectors
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.hands import HandConfig
from handover_drake.station.placement import object_pose_in_hand

SCREEN_REASON = "approach waypoint: not reached by the Newton pre-solve"


@pytest.fixture(scope="module")
def sugar_paper():
    """The paper's 8 sugar box candidates, the box held laterally in the left hand."""
    model = load_object("sugar_box")
    X_H1O = object_pose_in_hand(model, HandConfig(), "left", "lateral")
    engine = PoseSelectionEngine(model, "left", PoseSelectionConfig(candidates="paper"))
    return engine, X_H1O, engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])


def q_home(chain: TwoArmChain) -> np.ndarray:
    return chain.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])


class TestBatchedKinematics:
    @pytest.mark.parametrize("first_hand", ["left", "right"])
    def test_poses_and_jacobians_equal_drakes(self, first_hand):
        chain = TwoArmChain(first_hand)
        q = np.random.default_rng(7).uniform(chain.lower, chain.upper, (20, 14))
        X_H1H2, J = chain.kinematics.relative(q)
        for k in range(len(q)):
            np.testing.assert_allclose(X_H1H2[k], chain.X_H1H2(q[k]).GetAsMatrix4(), atol=1e-12)
            np.testing.assert_allclose(J[k], chain.jacobian(q[k]), atol=1e-12)

    def test_rotation_vectors_equal_drakes_angle_axis_up_to_pi(self):
        axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
        angles = [0.0, 1e-9, 0.3, 2.0, 3.0, np.pi - 1e-7, np.pi]
        R = np.array([_rotation(axis, a) for a in angles])
        for R_k, v in zip(R, rotation_vectors(R), strict=True):
            angle_axis = RotationMatrix(R_k).ToAngleAxis()
            np.testing.assert_allclose(v, angle_axis.angle() * angle_axis.axis(), atol=1e-9)


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


class TestBatchedPresolve:
    def test_many_targets_reach_as_each_alone(self, sugar_paper):
        """The paper's 8 candidates and one unreachable pose: reached or not as each alone,
        at the same joints to rounding."""
        engine, X_H1O, _ = sugar_paper
        chain = engine.chain
        targets = np.concatenate([X_H1O.GetAsMatrix4() @ engine.candidates.poses(),
                                  RigidTransform([0.0, 0.0, -2.0]).GetAsMatrix4()[None]])
        q, reached = chain.reach_many(targets, q_home(chain))
        alone = [chain.reach(RigidTransform(X), q_home(chain)) for X in targets]
        assert list(reached) == [a is not None for a in alone]
        assert 0 < reached.sum() < len(targets) and not reached[-1]
        for q_k, a in zip(q[reached], [a for a in alone if a is not None], strict=True):
            np.testing.assert_allclose(q_k, a, atol=1e-12)

    def test_position_of_h2_places_h2_and_leaves_its_orientation(self, sugar_paper):
        """H2's origin 3 cm along H1's x from home, turned 2 rad: "H2" reaches the position,
        not the turn; the full pose from the same start is not asked for here."""
        engine, _, _ = sugar_paper
        chain = engine.chain
        X_home = chain.X_H1H2(q_home(chain))
        target = RigidTransform(RotationMatrix.MakeZRotation(2.0) @ X_home.rotation(),
                                X_home.translation() + np.array([0.03, 0.0, 0.0]))
        q = chain.reach(target, q_home(chain), position_of="H2")
        assert q is not None
        reached = chain.X_H1H2(q)
        assert np.linalg.norm(reached.translation() - target.translation()) <= (
            0.1 * engine.config.ik.epsilon)
        turn = (target.rotation().inverse() @ reached.rotation()).matrix()
        assert orientation_error(turn) > 1.0


class TestWaypointScreen:
    def test_an_unreachable_waypoint_is_rejected_and_a_reachable_one_kept(self, sugar_paper):
        engine, _, selection = sugar_paper
        best = selection.candidates[selection.selected]
        far = dataclasses.replace(  # the same candidate, its waypoint 1.5 m off
            best, X_H1Oj_approach=RigidTransform([1.5, 0.0, 0.0]) @ best.X_H1Oj_approach)
        assert list(engine._waypoint_screen([best, far])) == [True, False]
        assert not engine._solve_approach(far)[0].converged  # Ipopt cannot solve it either

    def test_the_best_with_an_infeasible_waypoint_is_dropped_before_ipopt(
            self, sugar_paper, monkeypatch):
        """side+f/3 ranks first; the screen drops it, so Ipopt solves only the winner's
        waypoint steps, and Ipopt alone fails on side+f/3's waypoint too."""
        engine, X_H1O, _ = sugar_paper
        waypoints = []
        solve_waypoint = engine.chain.solve_waypoint
        monkeypatch.setattr(engine.chain, "solve_waypoint",
                            lambda X, q: waypoints.append(X) or solve_waypoint(X, q))
        selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        dropped = [c for c in selection.candidates if c.reason.startswith(SCREEN_REASON)]
        assert [c.name for c in dropped] == ["side+f/3"]
        assert selection.candidates[selection.selected].name == "top+f/0"
        assert len(waypoints) == engine.config.approach_path_steps
        monkeypatch.undo()
        waypoint, _ = engine._solve_approach(dropped[0])
        assert not waypoint.converged

    def test_ipopt_tries_set_aside_bests_when_none_is_left(self, sugar_paper, monkeypatch):
        """A screen that reaches no waypoint: every best is set aside, then Ipopt solves
        their waypoints as without the screen, and the winner is the same."""
        engine, X_H1O, before = sugar_paper
        monkeypatch.setattr(engine, "_waypoint_screen",
                            lambda bests: np.zeros(len(bests), bool))
        selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        assert selection.selected == before.selected
        assert not any(c.reason.startswith(SCREEN_REASON) for c in selection.candidates)
        assert selection.candidates[3].reason.startswith("approach waypoint: Ipopt did not")


class TestWinnersUnchanged:
    """The winners of the code before the speed-up (docs/results.md, "Pose selection speed
    (issue 20)"), each feasible with its Eq. 9 cost at the pose below 1e-10; for the
    synthesized sets, the winners under the grip's weight-moment limit, which rejects the
    former palm12/2 and palm768/0 (docs/results.md, "The weight-moment limit from the grip
    (issue 20)"), with the palm grasps placed over the palm's face (docs/decisions.md, "The
    first grasp of round and tall objects")."""

    @pytest.mark.parametrize("name, source, winner", [
        ("sugar_box", "paper", "top+f/0"),
        ("sugar_box", "synth", "palm208/1"),
        ("chips_can", "synth", "palm768/11"),
    ])
    def test_winner(self, name, source, winner):
        model = load_object(name)
        X_H1O = object_pose_in_hand(model, HandConfig(), "left", "lateral")
        engine = PoseSelectionEngine(model, "left", PoseSelectionConfig(candidates=source))
        selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        best = selection.candidates[selection.selected]
        assert best.name == winner
        assert best.feasible and best.solved and best.orientation_error < 1e-10
        assert selection.first_retreat > 0.0
