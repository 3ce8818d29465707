"""Pose selection: candidates, Eq. 9 chain IK, Eq. 10-11 ranking, avoidance, system, CLI."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from handover_drake.cli import main
from handover_drake.errors import UserInputError
from handover_drake.objects import load_object
from handover_drake.pose_selection.avoidance import (
    Boxes,
    boxes_overlap,
    hand_boxes,
    hands_collide,
    stack_boxes,
)
from handover_drake.pose_selection.candidates import load_candidates
from handover_drake.pose_selection.config import PoseSelectionConfig
from handover_drake.pose_selection.engine import PoseSelectionEngine
from handover_drake.pose_selection.ik import IkConfig, TwoArmChain, orientation_error
from handover_drake.pose_selection.ranking import rank_candidates
from handover_drake.pose_selection.system import PoseSelector
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.hands import FINGERS, HandConfig, HandDirections, finger_base
from handover_drake.station.icub import IcubConfig, add_icub, hand_frame
from handover_drake.station.placement import (
    fingertip_centers,
    object_pose_in_hand,
    touching_angles,
)

OBJECTS = ("sugar_box", "chocolate_pudding_box", "mustard_bottle", "little_cup", "chips_can")
# The default scenario (lateral first grasp) for every object and first hand, and the top
# grasp of the two boxes: each must have a feasible candidate.
# The mustard bottle's in-hand pose is its bottom grasp: held laterally at its nominal pose, its
# sides collide with the first hand and no candidate is left (docs/results.md, Pose selection).
SCENARIOS = [
    (name, hand, "bottom" if name == "mustard_bottle" else "lateral")
    for name in OBJECTS for hand in ("left", "right")
] + [
    (name, hand, "top") for name in ("sugar_box", "chocolate_pudding_box")
    for hand in ("left", "right")
]
DISTAL = 0.3  # the first hand's distal angle (PoseSelectionConfig.first_distal)
CONTACT_SLACK = 0.003  # m: a fingertip sphere centre within r + this of the surface
_ENGINES: dict = {}


def engine_for(name: str, hand: str) -> PoseSelectionEngine:
    if (name, hand) not in _ENGINES:
        _ENGINES[name, hand] = PoseSelectionEngine(load_object(name), first_hand=hand)
    return _ENGINES[name, hand]


def finger_segments(hand: HandConfig, side: str, proximal: np.ndarray, X: RigidTransform):
    """Per finger: (base, joint, fingertip centre) in the frame X maps H into, and radii."""
    segments = []
    for k, finger in enumerate(FINGERS):
        base = finger_base(hand, side, finger)
        tip = fingertip_centers(hand, side, finger, np.array([proximal[k]]), DISTAL)[0]
        # The joint: the proximal link end, the fingertip centre with a zero distal link.
        short = HandConfig(**{**hand.__dict__, "distal_lengths": [hand.fingertip_radius] * 3})
        joint = fingertip_centers(short, side, finger, np.array([proximal[k]]), DISTAL)[0]
        assert np.linalg.norm(joint - base) == pytest.approx(hand.proximal_lengths[k])
        segments.append([X.multiply(p) for p in (base, joint, tip)])
    return segments


def segment_distance(p0, p1, q0, q1, samples: int = 41) -> float:
    """Minimum distance between two segments (dense sampling of both, exact enough here)."""
    s = np.linspace(0.0, 1.0, samples)[:, None]
    a = p0 + s * (p1 - p0)
    b = q0 + s * (q1 - q0)
    return float(np.min(np.linalg.norm(a[:, None] - b[None], axis=-1)))


@pytest.fixture(scope="module")
def sugar():
    model = load_object("sugar_box")
    engine = PoseSelectionEngine(model, first_hand="left")
    X_H1O = object_pose_in_hand(model, HandConfig(), "left", "lateral")
    selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
    return engine, X_H1O, selection


class TestCandidates:
    @pytest.mark.parametrize("name", OBJECTS)
    def test_counts_and_symmetry_closure(self, name):
        model = load_object(name)
        expected = {"little_cup": 48, "chips_can": 24, "mustard_bottle": 10}.get(name, 8)
        for side in ("left", "right"):
            candidates = load_candidates(model, second_hand=side)
            poses = candidates.poses()
            assert len(poses) == expected
            for c, pose in zip(candidates.candidates, poses, strict=True):
                T = np.eye(4)
                T[:3, :3] = model.symmetry_rotations()[c.symmetry]
                np.testing.assert_allclose(T @ poses[c.base], pose, atol=1e-9)
            for R in model.symmetry_rotations():
                T = np.eye(4)
                T[:3, :3] = R
                images = T @ poses
                gaps = np.abs(images[:, None] - poses[None]).max(axis=(-2, -1))
                assert np.all(gaps.min(axis=1) < 1e-9)


class TestChainIk:
    def test_feasible_solutions_close_the_chain(self, sugar):
        engine, _, selection = sugar
        feasible = [c for c in selection.candidates if c.feasible]
        assert len(feasible) >= 1
        for c in feasible:
            X_OjH2 = c.X_H1Oj.inverse() @ engine.chain.X_H1H2(c.q)
            assert np.linalg.norm(X_OjH2.translation()) <= engine.config.ik.epsilon
            assert np.all(c.q >= engine.chain.lower)
            assert np.all(c.q <= engine.chain.upper)

    def test_manipulability_matches_finite_differences(self, sugar):
        engine, _, selection = sugar
        chain = engine.chain
        q = selection.candidates[selection.selected].q
        h = 1e-6
        X0 = chain.X_H1H2(q)
        columns = []
        for i in range(14):
            dq = np.zeros(14)
            dq[i] = h
            X1 = chain.X_H1H2(q + dq)
            skew = (X1.rotation().matrix() @ X0.rotation().matrix().T - np.eye(3)) / h
            omega = 0.5 * np.array([skew[2, 1] - skew[1, 2], skew[0, 2] - skew[2, 0],
                                    skew[1, 0] - skew[0, 1]])
            columns.append(np.concatenate([omega, (X1.translation() - X0.translation()) / h]))
        J = np.column_stack(columns)
        m_fd = np.sqrt(np.linalg.det(J @ J.T))
        assert chain.manipulability(q) == pytest.approx(m_fd, rel=1e-4)

    def test_unreachable_pose_is_infeasible_not_raised(self, sugar):
        engine, _, _ = sugar
        q0 = engine.chain.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])
        far = RigidTransform(RotationMatrix(), [0.0, 0.0, -2.0])
        solution = engine.chain.solve(far, q0)
        assert solution.converged is False
        assert solution.reason != ""


class TestChainModel:
    def test_pruned_chain_matches_the_station_body(self, sugar):
        """The arms-only plant has the station iCub's hand poses at the same joints."""
        engine, _, _ = sugar
        chain = engine.chain
        plant = MultibodyPlant(time_step=0.0)
        add_icub(plant, IcubConfig())
        plant.Finalize()
        context = plant.CreateDefaultContext()
        rng = np.random.default_rng(3)
        for _ in range(5):
            q = rng.uniform(chain.lower, chain.upper)
            for name, value in zip(chain.joint_names, q, strict=True):
                plant.GetJointByName(name).set_angle(context, value)
            X_WH1, X_WH2 = chain.X_WH(q)
            for side, X in ((chain.first_hand, X_WH1), (chain.second_hand, X_WH2)):
                X_full = plant.CalcRelativeTransform(
                    context, plant.world_frame(), plant.GetFrameByName(hand_frame(side))
                )
                assert np.abs(X_full.GetAsMatrix4() - X.GetAsMatrix4()).max() < 1e-12
        assert chain.plant.num_positions() == 14
        # Pruned to the root, the torso and the arms: no head or neck (the legs are part of
        # the station's root link).
        for body in ("head", "neck_1", "neck_2"):
            assert plant.HasBodyNamed(body) and not chain.plant.HasBodyNamed(body)
        assert chain.plant.num_bodies() < plant.num_bodies()


class TestPresolve:
    def test_reach_lands_on_a_reachable_pose(self, sugar):
        engine, _, _ = sugar
        chain = engine.chain
        q_home = chain.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])
        q_goal = q_home + np.array([0.2, -0.1, 0.15, 0.1, -0.2, 0.1, 0.05] * 2)
        target = chain.X_H1H2(q_goal)
        q = chain.reach(target, q_home)
        assert q is not None
        X_error = target.inverse() @ chain.X_H1H2(q)
        assert np.linalg.norm(X_error.translation()) <= 0.1 * engine.config.ik.epsilon
        assert orientation_error(X_error.rotation().matrix()) <= 1e-10
        assert np.all((q >= chain.lower) & (q <= chain.upper))

    def test_reach_gives_up_on_an_unreachable_pose(self, sugar):
        engine, _, _ = sugar
        q_home = engine.chain.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])
        assert engine.chain.reach(RigidTransform([0.0, 0.0, -2.0]), q_home) is None

    def test_reach_moves_only_the_free_joints(self, sugar):
        engine, _, _ = sugar
        chain = engine.chain
        q_home = chain.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])
        q_goal = q_home.copy()
        q_goal[7:] += np.array([0.1, 0.1, -0.1, 0.2, 0.1, -0.1, 0.1])
        free = np.arange(14) >= 7
        q = chain.reach(chain.X_H1H2(q_goal), q_home, free=free)
        assert q is not None
        np.testing.assert_array_equal(q[:7], q_home[:7])

    def test_reach_position_only_puts_h1_in_h2_and_leaves_it_turned(self, sugar):
        """Only the first arm moves; H1's origin lands 3 cm along H2's z from where it was,
        and the 2 rad turn the target asks is not sought."""
        engine, _, _ = sugar
        chain = engine.chain
        q_home = chain.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])
        X_H2H1 = chain.X_H1H2(q_home).inverse()
        wanted = X_H2H1.translation() + np.array([0.0, 0.0, 0.03])
        target = RigidTransform(RotationMatrix.MakeXRotation(2.0) @ X_H2H1.rotation(),
                                wanted).inverse()
        free = np.arange(14) < 7
        q = chain.reach(target, q_home, free=free, position_of="H1")
        assert q is not None
        reached = chain.X_H1H2(q).inverse()
        assert np.linalg.norm(reached.translation() - wanted) <= 0.1 * engine.config.ik.epsilon
        turn = (target.inverse().rotation().inverse() @ reached.rotation()).matrix()
        assert orientation_error(turn) > 1.0
        np.testing.assert_array_equal(q[7:], q_home[7:])

    @pytest.mark.parametrize("name", ["sugar_box", "chips_can"])
    def test_presolve_keeps_every_candidate_solvable_and_no_worse_where_exact(self, name):
        """With or without the pre-solve, each candidate converges, and the pre-solved solve
        is no farther from the pose's orientation (to 1e-8, about 3e-3 degrees): exact
        wherever Ipopt alone is, on at least 4 candidates."""
        model = load_object(name)
        X_H1O = object_pose_in_hand(model, HandConfig(), "left", "lateral")
        targets = X_H1O.GetAsMatrix4() @ load_candidates(model, "right").poses()
        fast, plain = TwoArmChain("left"), TwoArmChain("left", IkConfig(presolve=False))
        q0 = fast.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])
        exact = 0
        for X in targets:
            a, b = fast.solve(RigidTransform(X), q0), plain.solve(RigidTransform(X), q0)
            assert a.converged and b.converged
            assert a.orientation_error <= b.orientation_error + 1e-8
            exact += b.orientation_error < 1e-8
        assert exact >= 4


class TestRanking:
    def test_rank_sum_with_distance_priority(self):
        ranking = rank_candidates(
            distance=[0.10, 0.20, 0.20, 0.30], manipulability=[0.5, 0.1, 0.3, 0.2],
            feasible=[True, True, True, False],
        )
        np.testing.assert_array_equal(ranking.score, [2.0, 1.0, 2.0, -1.0])
        assert ranking.selected == 2
        np.testing.assert_array_equal(ranking.order, [2, 0, 1, 3])

    def test_none_feasible(self):
        ranking = rank_candidates(distance=[0.1], manipulability=[0.2], feasible=[False])
        assert ranking.selected == -1


class TestAvoidance:
    def test_separating_axis_on_unit_boxes(self):
        eye = np.eye(3)[None]
        a = Boxes(np.zeros((1, 3)), eye, np.full((1, 3), 0.5))
        turned = RotationMatrix.MakeZRotation(np.pi / 4).matrix()[None]
        near = Boxes(np.array([[1.2, 0.0, 0.0]]), turned, np.full((1, 3), 0.5))
        far = Boxes(np.array([[1.3, 0.0, 0.0]]), turned, np.full((1, 3), 0.5))
        assert bool(boxes_overlap(a, near)[0]) is True  # 0.5 + 0.707 > 1.2
        assert bool(boxes_overlap(a, far)[0]) is False

    def test_collide_each_matches_one_by_one(self, sugar):
        engine, X_H1O, _ = sugar
        boxes_H1 = engine.first_hand_boxes(X_H1O)
        X = X_H1O.GetAsMatrix4() @ engine.candidates.poses()
        stacked = stack_boxes(engine._boxes_H2_closed)
        expected = [bool(hands_collide(boxes_H1, b, X[j][None])[0])
                    for j, b in enumerate(engine._boxes_H2_closed)]
        assert hands_collide(boxes_H1, stacked, X).tolist() == expected
        assert any(expected) and not all(expected)

    def test_second_hand_on_the_first_hand_is_rejected(self, sugar):
        engine, X_H1O, selection = sugar
        boxes_H1 = engine.first_hand_boxes(X_H1O)
        boxes_H2 = hand_boxes(HandConfig(), "right", np.zeros(3), np.zeros(3), margin=0.005)
        X_on_palm = RigidTransform([0.0, 0.0, 0.02]).GetAsMatrix4()[None]
        X_far = RigidTransform([0.0, 0.0, 0.5]).GetAsMatrix4()[None]
        assert bool(hands_collide(boxes_H1, boxes_H2, X_on_palm)[0]) is True
        assert bool(hands_collide(boxes_H1, boxes_H2, X_far)[0]) is False
        rejected = [c for c in selection.candidates if "collide" in c.reason]
        assert len(rejected) >= 1
        assert all(c.feasible is False for c in rejected)


class TestFeasibility:
    @pytest.mark.parametrize(("name", "hand", "grasp"), SCENARIOS)
    def test_selected_fingertips_on_the_object_and_hands_apart(self, name, hand, grasp):
        engine = engine_for(name, hand)
        model, config = engine.model, engine.config.hand
        X_H1O = object_pose_in_hand(model, config, hand, grasp)
        selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        assert selection.selected >= 0
        best = selection.candidates[selection.selected]
        assert best.feasible is True
        # The second hand where the IK put it, its fingers closed until they touch.
        X_H1H2 = engine.chain.X_H1H2(best.q)
        X_OH2 = X_H1O.inverse() @ X_H1H2
        proximal_2 = touching_angles(model, config, engine.second_hand, X_OH2.inverse(), DISTAL)
        tips_O = np.array([
            X_OH2.multiply(fingertip_centers(
                config, engine.second_hand, finger, np.array([proximal_2[k]]), DISTAL)[0])
            for k, finger in enumerate(FINGERS)
        ])
        distance = signed_distance(model, tips_O)
        assert np.all(np.abs(distance) <= config.fingertip_radius + CONTACT_SLACK)
        # A pinch: the point between the thumb and the two fingers is inside the object.
        middle = 0.5 * (tips_O[0] + 0.5 * (tips_O[1] + tips_O[2]))
        assert signed_distance(model, middle[None])[0] < 0.0
        # No finger link of one hand comes near one of the other (capsules, real radii).
        proximal_1 = touching_angles(model, config, hand, X_H1O, DISTAL)
        first = finger_segments(config, hand, proximal_1, RigidTransform())
        second = finger_segments(config, engine.second_hand, proximal_2, X_H1H2)
        radius = max(config.finger_radius, config.fingertip_radius)
        gap = min(
            segment_distance(a[i], a[i + 1], b[k], b[k + 1]) - 2 * radius
            for a in first for b in second for i in (0, 1) for k in (0, 1)
        )
        assert gap > 0.0


def signed_distance(model, points_O: np.ndarray) -> np.ndarray:
    """Signed distance (negative inside) of points in O to the object mesh (Open3D)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(model.mesh.vertices, dtype=o3d.core.float32),
        o3d.core.Tensor(model.mesh.faces, dtype=o3d.core.uint32),
    )
    query = o3d.core.Tensor(np.asarray(points_O), dtype=o3d.core.float32)
    return scene.compute_signed_distance(query).numpy().astype(float)


class TestWaypoint:
    def test_waypoint_joints_reach_the_approach_pose_with_the_first_arm_held(self, sugar):
        engine, _, selection = sugar
        best = selection.candidates[selection.selected]
        np.testing.assert_array_equal(selection.q_first_waypoint, selection.q_first)
        q = engine.chain.chain_from_arms(selection.q_first_waypoint, selection.q_second_waypoint)
        X_error = best.X_H1Oj_approach.inverse() @ engine.chain.X_H1H2(q)
        assert np.linalg.norm(X_error.translation()) <= engine.config.ik.epsilon
        assert selection.waypoint_position_error == pytest.approx(
            np.linalg.norm(X_error.translation()), abs=1e-12
        )
        # The waypoint differs from the final pose: the second arm moved, within its limits.
        assert np.max(np.abs(selection.q_second_waypoint - selection.q_second)) > 1e-3
        assert np.all(q >= engine.chain.lower)
        assert np.all(q <= engine.chain.upper)

    def test_the_approach_is_straight_through_its_via_points(self):
        """Sugar box held by its top: the one joint-space interpolation from its selected
        candidate's waypoint to its final pose strays 6.8 mm off the straight approach; through
        the approach_path_steps - 1 via points (each on the line, solved from the next) the
        second hand stays within 1.5 mm of it."""
        engine = engine_for("sugar_box", "left")
        X_H1O = object_pose_in_hand(engine.model, HandConfig(), "left", "top")
        selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        chain = engine.chain
        assert selection.q_second_approach.shape == (engine.config.approach_path_steps - 1, 7)
        points = [chain.chain_from_arms(selection.q_first, q) for q in (
            selection.q_second_waypoint, *selection.q_second_approach, selection.q_second)]

        def stray(q_a, q_b) -> float:
            a, b = (chain.X_H1H2(q).translation() for q in (points[0], points[-1]))
            worst = 0.0
            for u in np.linspace(0.0, 1.0, 11):
                p = chain.X_H1H2((1 - u) * q_a + u * q_b).translation()
                w = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
                worst = max(worst, float(np.linalg.norm(p - (a + w * (b - a)))))
            return worst

        assert stray(points[0], points[-1]) > 0.005
        assert max(stray(a, b) for a, b in zip(points[:-1], points[1:], strict=True)) < 0.0015

    def test_approach_path_steps_must_be_positive(self):
        with pytest.raises(UserInputError, match="approach_path_steps must be at least 1"):
            PoseSelectionEngine(load_object("sugar_box"), first_hand="left",
                                config=PoseSelectionConfig(approach_path_steps=0))

    def test_engine_touching_angles_match_placement(self, sugar):
        engine, _, _ = sugar
        for j, X in enumerate(engine.candidates.poses()):
            X_OH2 = RigidTransform(X)
            expected = touching_angles(
                engine.model, engine.config.hand, "right", X_OH2.inverse(), DISTAL
            )
            np.testing.assert_array_equal(engine._second_touching_angles(X_OH2), expected)
            np.testing.assert_array_equal(engine.second_proximal[j], expected)

    def test_program_reuse_is_stateless(self, sugar):
        engine, X_H1O, selection = sugar
        best = selection.candidates[selection.selected]
        q0 = engine.chain.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])
        fresh = TwoArmChain("left", engine.config.ik).solve(best.X_H1Oj, q0)
        engine.chain.solve_waypoint(best.X_H1Oj_approach, best.q)
        again = engine.chain.solve(best.X_H1Oj, q0)
        np.testing.assert_array_equal(again.q, fresh.q)
        # The selection pre-solved its candidates together through the numpy kinematics,
        # which equal Drake's to rounding.
        np.testing.assert_allclose(again.q, best.q, rtol=0.0, atol=1e-12)


class TestRetreatAndPinch:
    def test_first_hand_retreat_backs_h1_off_along_its_palm_normal(self, sugar):
        engine, _, selection = sugar
        chain = engine.chain
        assert selection.first_retreat == engine.config.first_retreat
        before = chain.X_H1H2(chain.chain_from_arms(selection.q_first, selection.q_second))
        after = chain.X_H1H2(chain.chain_from_arms(selection.q_first_retreat, selection.q_second))
        n = HandDirections.of("left").n
        expected = RigidTransform(selection.first_retreat * n) @ before
        assert np.abs(after.GetAsMatrix4() - expected.GetAsMatrix4()).max() < 1e-4
        # Only the first arm moved: the second hand stays put in the world.
        X_W2_before = chain.X_WH(chain.chain_from_arms(selection.q_first, selection.q_second))[1]
        X_W2_after = chain.X_WH(
            chain.chain_from_arms(selection.q_first_retreat, selection.q_second))[1]
        np.testing.assert_allclose(X_W2_after.GetAsMatrix4(), X_W2_before.GetAsMatrix4(),
                                   atol=1e-12)

    # The cup's estimate and arms of a campaign trial (realistic noise, seed 1372621318).
    # At candidate 5, the best ranked, two of the first arm's joints are on their limits: no
    # retreat keeps H1's orientation. The first one turning the hand swept the open thumb
    # 10.7 mm into the cup and knocked it out of the second hand; another grazes it.
    CUP_X_H1O = np.array([
        [-0.295702, -0.951741, -0.082157, -0.003363],
        [0.048165, 0.07104, -0.99631, -0.004447],
        [0.954065, -0.298568, 0.024834, -0.039577],
        [0.0, 0.0, 0.0, 1.0],
    ])
    CUP_Q_FIRST = np.array([-0.463927, 0.174176, 0.007606, 1.533637, -0.03747, 0.072267,
                            0.179176])
    CUP_Q_SECOND = np.array([-0.289482, 0.490428, 0.002406, 0.99422, 0.000354, 0.000379,
                             0.001109])

    @staticmethod
    def retreat_clearance(engine, X_H1O, selection) -> float:
        """The least clearance (m) of the open first hand's fingertip spheres from the
        object on the selected retreat's joint-space path (41 poses), computed apart from
        the engine."""
        chain = engine.chain
        q = chain.chain_from_arms(selection.q_first, selection.q_second)
        q_retreat = chain.chain_from_arms(selection.q_first_retreat, selection.q_second)
        X_OH2 = X_H1O.inverse() @ chain.X_H1H2(q)
        hand = engine.config.hand
        tips_H1 = np.concatenate([
            fingertip_centers(hand, "left", finger, np.array([-0.3]), 0.3) for finger in FINGERS
        ])
        tips_O = [
            (X_OH2 @ chain.X_H1H2(q + s * (q_retreat - q)).inverse()).multiply(tips_H1.T).T
            for s in np.linspace(0.0, 1.0, 41)
        ]
        return signed_distance(engine.model, np.concatenate(tips_O)).min() - (
            hand.fingertip_radius)

    def test_a_candidate_whose_first_hand_cannot_back_off_clear_gives_way(self):
        """With no graze allowed, candidate 5 is passed over for the next, whose retreat
        keeps the open fingertips off the cup."""
        config = PoseSelectionConfig()
        config.avoidance.retreat_graze = 0.0
        engine = PoseSelectionEngine(load_object("little_cup"), "left", config)
        X_H1O = RigidTransform(self.CUP_X_H1O)
        selection = engine.select(X_H1O, self.CUP_Q_FIRST, self.CUP_Q_SECOND)
        chain = engine.chain
        passed_over = selection.candidates[5]
        feasible_but_5 = [c.feasible or c.index == 5 for c in selection.candidates]
        assert rank_candidates([c.distance for c in selection.candidates],
                               [c.manipulability for c in selection.candidates],
                               feasible_but_5).selected == 5
        assert not passed_over.feasible
        assert passed_over.reason == (
            "the open first hand finds no retreat off the object that keeps its fingertips "
            "clear of it")
        X_H1H2 = chain.X_H1H2(passed_over.q)
        d = HandDirections.of("left")
        for factor in (1.0, 1.5, 2.0):  # straight back along -n, as _first_retreat tries
            target = RigidTransform(factor * engine.config.first_retreat * d.n) @ X_H1H2
            assert chain.reach(target, passed_over.q, free=np.arange(14) < 7) is None
        assert selection.selected == 4
        assert selection.first_retreat > 0.0
        assert self.retreat_clearance(engine, X_H1O, selection) > 0.0

    def test_a_retreat_grazing_within_retreat_graze_counts(self):
        """By default (3 mm), candidate 5 keeps its place with a turning retreat that
        grazes the cup by less than that."""
        engine = engine_for("little_cup", "left")
        assert engine.config.avoidance.retreat_graze == 0.003
        X_H1O = RigidTransform(self.CUP_X_H1O)
        selection = engine.select(X_H1O, self.CUP_Q_FIRST, self.CUP_Q_SECOND)
        assert selection.selected == 5
        assert selection.first_retreat > 0.0
        assert -0.003 < self.retreat_clearance(engine, X_H1O, selection) < 0.0

    def test_a_negative_retreat_graze_is_refused(self):
        config = PoseSelectionConfig()
        config.avoidance.retreat_graze = -0.001
        with pytest.raises(UserInputError,
                           match="retreat_graze must not be negative, got -0.001"):
            PoseSelectionEngine(load_object("little_cup"), "left", config)

    def test_without_any_retreat_the_best_candidate_opens_where_it_is(self, sugar):
        _, X_H1O, reference = sugar
        config = PoseSelectionConfig(first_retreat=1.0)  # beyond the first arm's reach
        engine = PoseSelectionEngine(load_object("sugar_box"), "left", config)
        selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        assert reference.first_retreat > 0.0
        assert selection.selected == reference.selected
        assert selection.first_retreat == 0.0
        np.testing.assert_array_equal(selection.q_first_retreat, selection.q_first)
        best = selection.candidates[selection.selected]
        assert best.feasible and best.reason == ""
        assert selection.order[0] == selection.selected

    def test_moment_arm_only_for_fingertip_pinches(self, sugar):
        _, _, selection = sugar
        assert not engine_for("sugar_box", "left").candidates.candidates[
            selection.selected].fingertip
        assert selection.second_moment_arm == 0.0
        engine = engine_for("chocolate_pudding_box", "left")
        model = engine.model
        X_H1O = object_pose_in_hand(model, HandConfig(), "left", "lateral")
        pinch = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        best = pinch.candidates[pinch.selected]
        assert engine.candidates.candidates[pinch.selected].fingertip
        # The weight's moment arm in the world is at most the centre of mass's distance
        # from the pinch axis, and about 5 cm for the box pinched at its end.
        assert 0.03 < pinch.second_moment_arm <= best.moment_arm + 1e-12
        assert 0.025 < best.finger_spread < 0.035


class TestTurnedInHand:
    def test_a_cup_turned_in_the_first_hand_is_taken_by_a_turned_pinch(self):
        """The cup's estimate and arms of a campaign trial (realistic noise, seed
        1541366776): the first grasp left it turned 19 deg about the first palm's normal.
        The hands collide at every candidate pinching along the cup's axis; one with the
        pinch turned by 10 deg about the second palm's normal is selected."""
        engine = engine_for("little_cup", "left")
        X_H1O = RigidTransform(np.array([
            [-0.945096, -0.067397, -0.319769, 0.000517],
            [0.310837, 0.116631, -0.94328, -0.011587],
            [0.100869, -0.990886, -0.089278, -0.037216],
            [0.0, 0.0, 0.0, 1.0],
        ]))
        q_first = np.array([-0.464089, 0.174192, 0.007546, 1.53362, -0.037487, 0.072227,
                            0.179169])
        q_second = np.array([-0.289756, 0.490136, 0.002484, 0.99427, 0.000361, 0.000372,
                             0.00111])
        nominal = object_pose_in_hand(engine.model, HandConfig(), "left", "lateral")
        axis_turn = math.degrees(math.acos(
            nominal.rotation().col(2).dot(X_H1O.rotation().col(2))))
        assert 18.0 < axis_turn < 20.0
        selection = engine.select(X_H1O, q_first, q_second)
        along_axis = [c for c in selection.candidates if c.name.split("/")[0] in ("side+f",
                                                                                   "side-f")]
        assert len(along_axis) == 16
        assert {c.reason for c in along_axis} == {
            "hands collide on approach or at the final pose"}
        assert selection.candidates[selection.selected].name.startswith("side+10")


    def test_turned_pinches_are_fallbacks_when_one_along_the_axis_is_feasible(self):
        """The cup's first estimate and arms in a campaign trial (seed 2098437788): turned
        7.5 deg, candidates both along the axis and turned are feasible, and the ranking
        alone puts a turned one first. Its thumb closed past the cup's narrow bottom; the
        along-axis candidate is selected instead."""
        engine = engine_for("little_cup", "left")
        X_H1O = RigidTransform(np.array([
            [0.910028, -0.393475, -0.130489, -0.006621],
            [-0.10472, 0.086367, -0.990744, -0.011816],
            [0.401103, 0.91527, 0.037392, -0.038683],
            [0.0, 0.0, 0.0, 1.0],
        ]))
        q_first = np.array([-0.464063, 0.17408, 0.007608, 1.533608, -0.037476, 0.07225,
                            0.179177])
        q_second = np.array([-0.289612, 0.490186, 0.002472, 0.994222, 0.00036, 0.000384,
                             0.001111])
        selection = engine.select(X_H1O, q_first, q_second)
        fallback = [c.fallback for c in engine.candidates.candidates]
        assert sum(fallback) == 32
        feasible = [c.feasible for c in selection.candidates]
        assert any(f and b for f, b in zip(feasible, fallback, strict=True))
        unrestricted = rank_candidates([c.distance for c in selection.candidates],
                                       [c.manipulability for c in selection.candidates],
                                       feasible).selected
        assert fallback[unrestricted]
        assert not fallback[selection.selected]
        assert selection.candidates[selection.selected].feasible


class TestOpenFingertips:
    # A campaign trial's estimate of the bottle held from below (realistic noise, seed
    # 941262927) and its arms, at its first pose selection.
    X_H1O = RigidTransform(np.array([
        [0.996518, -0.080544, -0.021576, -0.001961],
        [-0.076821, -0.987443, 0.138042, -0.002972],
        [-0.032424, -0.135904, -0.990191, -0.111413],
        [0.0, 0.0, 0.0, 1.0],
    ]))
    Q_FIRST = np.array([-0.45637, 0.175011, 0.009428, 1.528769, -0.034362, 0.073701, 0.180672])
    Q_SECOND = np.array([-0.289573, 0.490376, 0.00241, 0.994221, 0.000357, 0.000379, 0.00111])

    def test_a_candidate_reached_turned_whose_thumb_strikes_is_rejected(self):
        """Candidate 5 is reached 24 deg off its orientation; on its joint-space approach the
        open thumb's sphere enters the bottle (in that trial it struck it with 17 N)."""
        engine = engine_for("mustard_bottle", "left")
        selection = engine.select(self.X_H1O, self.Q_FIRST, self.Q_SECOND)
        turned = selection.candidates[5]
        assert math.degrees(math.acos(1.0 - turned.orientation_error / 4.0)) > 20.0
        assert not turned.feasible
        assert turned.reason == (
            "the open second hand's fingertips meet the object on the approach from the "
            "waypoint")
        # The strike alone keeps it from being selected.
        feasible_but_5 = [c.feasible or c.index == 5 for c in selection.candidates]
        assert rank_candidates([c.distance for c in selection.candidates],
                               [c.manipulability for c in selection.candidates],
                               feasible_but_5).selected == 5
        assert selection.selected != 5
        # The strike, computed apart: the thumb's sphere on the approach polyline.
        waypoint, approach = engine._solve_approach(turned)
        path = [waypoint.q, *approach, turned.q]
        hand = engine.config.hand
        thumb_H2 = fingertip_centers(hand, "right", FINGERS[0], np.array([-0.3]), 0.3)[0]
        thumb_O = [
            (self.X_H1O.inverse() @ engine.chain.X_H1H2(a + s * (b - a))).multiply(thumb_H2)
            for a, b in zip(path[:-1], path[1:], strict=True) for s in np.linspace(0, 1, 9)
        ]
        assert signed_distance(engine.model, np.array(thumb_O)).min() < hand.fingertip_radius
        # Candidates reached exactly (most of them) keep their designed approach.
        exact = [c for c in selection.candidates if c.orientation_error <= 1e-4]
        assert len(exact) >= 5
        assert not any("fingertips meet" in c.reason for c in exact)


class TestChest:
    def test_a_tilted_box_swung_into_the_chest_rejects_its_candidate(self):
        """Table 5's pose (c) tilts the sugar box by -25 deg: on the way to one candidate's
        handover the first arm would swing it into the chest (it did in the station)."""
        engine = engine_for("sugar_box", "left")
        X_H1O = object_pose_in_hand(
            engine.model, HandConfig(), "left", "lateral", math.radians(-25.0))
        selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        chest = [c for c in selection.candidates if "meets the chest" in c.reason]
        assert len(chest) >= 1
        assert all(c.solved and not c.feasible for c in chest)
        upright = object_pose_in_hand(engine.model, HandConfig(), "left", "lateral")
        assert not any("chest" in c.reason for c in engine.select(
            upright, HOME_ARM["first"], HOME_ARM["second"]).candidates)

    def test_chest_box_lies_between_the_shoulders(self):
        chain = engine_for("sugar_box", "left").chain
        shoulders = [chain.plant.GetFrameByName(f"{p}_shoulder_1").CalcPoseInWorld(
            chain.context).translation() for p in ("l", "r")]
        center = chain.chest_box.centers[0]
        assert np.all(chain.chest_box.half > 0.03)
        # Midway between the shoulders across the body, to within a box half-width.
        assert abs(center[1] - 0.5 * (shoulders[0][1] + shoulders[1][1])) < 0.02


class TestWorkers:
    def test_two_workers_give_the_same_selection(self, sugar):
        engine, X_H1O, selection = sugar
        config = PoseSelectionConfig(solve_rejected=True, workers=2)
        parallel = PoseSelectionEngine(engine.model, "left", config)
        every = PoseSelectionEngine(engine.model, "left", PoseSelectionConfig(solve_rejected=True))
        a = every.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        b = parallel.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        assert b.selected == a.selected == selection.selected
        # Pre-solves stepped together by Drake's kinematics (a few) or numpy's (more): equal
        # to rounding.
        for c, d in zip(a.candidates, b.candidates, strict=True):
            np.testing.assert_allclose(c.q, d.q, rtol=0.0, atol=1e-12)
            assert (c.feasible, c.reason) == (d.feasible, d.reason)
        np.testing.assert_allclose(b.q_second_waypoint, a.q_second_waypoint, rtol=0.0,
                                   atol=1e-12)


class TestPoseSelector:
    def test_ports(self, sugar):
        engine, X_H1O, selection = sugar
        builder = DiagramBuilder()
        system = builder.AddSystem(PoseSelector(engine))
        context = system.CreateDefaultContext()
        system.get_input_port(0).FixValue(context, X_H1O)
        system.GetInputPort("q_arms").FixValue(
            context, np.concatenate([HOME_ARM["first"], HOME_ARM["second"]])
        )
        assert system.GetOutputPort("selected").Eval(context)[0] == selection.selected
        np.testing.assert_allclose(
            system.GetOutputPort("q_second").Eval(context), selection.q_second, atol=1e-6
        )
        np.testing.assert_array_equal(
            system.GetOutputPort("q_first_waypoint").Eval(context), selection.q_first_waypoint
        )
        np.testing.assert_array_equal(
            system.GetOutputPort("q_second_waypoint").Eval(context), selection.q_second_waypoint
        )
        best = system.GetOutputPort("selection").Eval(context)
        assert len(best.candidates) == 8


class TestCli:
    def test_json(self, capsys, strict_loads):
        assert main(["select-pose", "--object", "sugar_box", "--json", "--seed", "1"]) == 0
        data = strict_loads(capsys.readouterr().out)
        assert set(data) >= {"selected", "seconds", "candidates"}
        assert len(data["candidates"]) == 8
        assert all(len(c["q"]) == 14 for c in data["candidates"])
        assert len(data["q_first_waypoint"]) == 7
        assert len(data["q_second_waypoint"]) == 7
        assert data["q_first_waypoint"] == data["q_first"]

    def test_bad_inputs_exit_2(self, tmp_path, capsys):
        assert main(["select-pose", "--object", "teapot"]) == 2
        bad = tmp_path / "pose.json"
        bad.write_text("{not json")
        assert main(["select-pose", "--object", "sugar_box", "--object-pose", str(bad)]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 2
