"""The second hand's closed-loop corrections (issue 22) on synthetic cases with known offsets."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handover_drake.grasp.stabilizer import GraspCommand
from handover_drake.handover.config import CorrectionConfig, SupervisorConfig
from handover_drake.handover.corrections import (
    deeper_by,
    off_surface,
    recentre_offset,
    shift_hand,
    shifted_plan,
)
from handover_drake.handover.supervisor import (
    PerceptionResult,
    Plan,
    Stage,
    Supervisor,
    Touch,
)
from handover_drake.handover.trajectory import evaluate
from handover_drake.perception.config import HandRegistrationConfig
from handover_drake.perception.synthetic import HAND_RGB, TOY_HAND_GRASP, sample_surface, toy_hand
from handover_drake.perception.two_hands import register_two_hands

X_H1H2 = np.eye(4)
X_H1H2[:3, :3] = Rotation.from_euler("z", 180.0, degrees=True).as_matrix()
X_H1H2[:3, 3] = (0.17, 0.02, 0.03)
"""Where the encoders' kinematics put the second toy hand in H1 (facing the first)."""
KINEMATIC_ERROR = np.array([0.009, -0.007, 0.006])
"""Where the second hand truly is, minus where the kinematics put it (m, H1)."""


def calibration_error() -> np.ndarray:
    """A rigid error of the cloud: 5 deg about a tilted axis through a point 0.35 m ahead of
    the first hand (the camera's), then 40 mm."""
    R = Rotation.from_rotvec(np.radians(5.0) * np.array([1.0, 1.0, 0.5]) / 1.5).as_matrix()
    c = np.array([0.0, -0.1, 0.35])
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, c - R @ c + np.array([0.03, -0.02, 0.02])
    return X


def two_hand_scene():
    """The grey cloud of both toy hands, the second where it truly is, all moved by the
    calibration error; and both hands' shapes where the kinematics put them."""
    rng = np.random.default_rng(seed=3)
    first = toy_hand(TOY_HAND_GRASP)
    second = first.transformed(X_H1H2)
    X_true = X_H1H2.copy()
    X_true[:3, 3] += KINEMATIC_ERROR
    points = np.concatenate([sample_surface(first, 0.005, rng),
                             sample_surface(first.transformed(X_true), 0.005, rng)])
    X_E = calibration_error()
    points = points @ X_E[:3, :3].T + X_E[:3, 3]
    colors = np.tile(np.array(HAND_RGB, dtype=np.uint8), (len(points), 1))
    return points, colors, first, second


CONFIGS = (CorrectionConfig().first_registration, CorrectionConfig().second_registration)


class TestRegisterTwoHands:
    def test_the_first_fit_is_rigid_and_the_second_a_translation(self):
        """The first hand's rotation is its registration config's (on by default); the
        second's offset is a translation, so its rotation switch is refused."""
        assert (CONFIGS[0].rotation, CONFIGS[1].rotation) == (True, False)
        from handover_drake.errors import UserInputError
        rigid = dataclasses.replace(CONFIGS[1], rotation=True)
        with pytest.raises(UserInputError,
                           match=r"^supervisor.corrections.second_registration.rotation = true"):
            CorrectionConfig(second_registration=rigid).validate()

    def test_the_offset_undoes_the_kinematic_error_despite_the_calibration(self):
        points, colors, first, second = two_hand_scene()
        fit = register_two_hands(points, colors, first, second, *CONFIGS)
        assert fit.ok, fit.reason
        # The second hand's target moves by -KINEMATIC_ERROR to end where it was meant to.
        assert np.linalg.norm(fit.offset + KINEMATIC_ERROR) < 1e-3
        angle = np.degrees(Rotation.from_matrix(fit.X_first[:3, :3]).magnitude())
        assert abs(angle - 5.0) < 0.3

    def test_translations_alone_leave_the_rotations_lever_arm(self):
        """Without the rotation the 5 deg at 17 cm stays in the offset (about 15 mm)."""
        points, colors, first, second = two_hand_scene()
        translation = dataclasses.replace(CONFIGS[0], rotation=False)
        fit = register_two_hands(points, colors, first, second, translation, CONFIGS[1])
        assert fit.ok, fit.reason
        assert np.linalg.norm(fit.offset + KINEMATIC_ERROR) > 0.008

    def test_a_failed_first_fit_gives_no_offset(self):
        points, colors, first, second = two_hand_scene()
        strict = dataclasses.replace(CONFIGS[0], min_points=10**6)
        fit = register_two_hands(points, colors, first, second, strict, CONFIGS[1])
        assert not fit.ok
        np.testing.assert_array_equal(fit.offset, np.zeros(3))
        assert fit.reason.startswith("first hand: ")

    def test_coloured_points_are_not_fitted(self):
        points, colors, first, second = two_hand_scene()
        colors[:] = (200, 40, 40)
        fit = register_two_hands(points, colors, first, second, *CONFIGS)
        assert not fit.ok
        assert "fewer than registration.min_points" in fit.reason


AXES = np.array([[0, 0, 1], [0, 1, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 0], [0, 1, 0]],
                dtype=float)
LINK = np.array([0.0, 0.0, 0.08])


def toy_arm_pose(q: np.ndarray) -> np.ndarray:
    """A 7-joint arm: joint i turns about AXES[i], links of 8 cm along z between joints."""
    X = np.eye(4)
    for axis, angle in zip(AXES, q, strict=True):
        step = np.eye(4)
        step[:3, :3] = Rotation.from_rotvec(angle * axis).as_matrix()
        step[:3, 3] = LINK
        X = X @ step
    return X


def toy_arm_jacobian(q: np.ndarray) -> np.ndarray:
    """The spatial Jacobian (angular rows first) by central differences."""
    J = np.zeros((6, len(q)))
    X0 = toy_arm_pose(q)
    for i in range(len(q)):
        dq = np.zeros(len(q))
        dq[i] = 1e-6
        plus, minus = toy_arm_pose(q + dq), toy_arm_pose(q - dq)
        J[:3, i] = Rotation.from_matrix(plus[:3, :3] @ minus[:3, :3].T).as_rotvec() / 2e-6
        J[3:, i] = (plus[:3, 3] - minus[:3, 3]) / 2e-6
    assert np.allclose(X0, toy_arm_pose(q))
    return J


class TestShiftHand:
    Q = np.array([0.3, -0.5, 0.2, 1.1, -0.4, 0.6, 0.1])
    LIMITS = (np.full(7, -3.0), np.full(7, 3.0))

    def test_the_hand_translates_by_the_offset_and_keeps_its_orientation(self):
        delta = np.array([0.012, -0.02, 0.008])
        q = shift_hand(self.Q, delta, toy_arm_pose, toy_arm_jacobian, *self.LIMITS)
        before, after = toy_arm_pose(self.Q), toy_arm_pose(q)
        np.testing.assert_allclose(after[:3, 3] - before[:3, 3], delta, atol=1e-6)
        np.testing.assert_allclose(after[:3, :3], before[:3, :3], atol=1e-6)

    def test_the_joint_limits_hold(self):
        upper = self.Q + 0.01
        q = shift_hand(self.Q, np.array([0.05, 0.05, -0.05]), toy_arm_pose, toy_arm_jacobian,
                       self.LIMITS[0], upper)
        assert np.all(q <= upper)


FIRST_ARM, SECOND_ARM = np.arange(6, 13), np.arange(13, 20)
PLAN = Plan(q_waypoint=np.full(20, 0.1), q_final=np.full(20, 0.2),
            q_retreat=np.concatenate([np.full(13, 0.3), np.full(7, 0.2)]),
            approach=(np.full(20, 0.15),))


class TestShiftedPlan:
    def test_the_approach_after_the_waypoint_moves_with_the_second_arm(self):
        plan = shifted_plan(PLAN, SECOND_ARM, lambda q: q + 0.01)
        np.testing.assert_array_equal(plan.q_waypoint, PLAN.q_waypoint)
        np.testing.assert_allclose(plan.q_final[SECOND_ARM], 0.21)
        np.testing.assert_array_equal(plan.q_final[FIRST_ARM], PLAN.q_final[FIRST_ARM])
        np.testing.assert_allclose(plan.approach[0][SECOND_ARM], 0.16)
        np.testing.assert_allclose(plan.q_retreat[SECOND_ARM], 0.21)
        np.testing.assert_array_equal(plan.q_retreat[FIRST_ARM], PLAN.q_retreat[FIRST_ARM])


def holding(step: int) -> Touch:
    """A hand holding, its forces drifting by a nano-newton per step as a live sensor's do (the
    supervisor takes a reading that repeats to the bit for a frozen sensor)."""
    drift = 1e-9 * step
    return Touch(stabilized=True, in_contact=(True, True, True),
                 forces=(2.0 + drift, 1.0 + drift, 1.0 + drift))


OPEN_HAND = Touch(False, (False, False, False), (0.0, 0.0, 0.0))


class LookServices:
    """Perceive returns PLAN; correct moves the second arm's final target by 0.05 rad."""

    def __init__(self):
        self.looks = []

    def gaze(self, q_reference: np.ndarray) -> np.ndarray:
        return q_reference

    def perceive(self, attempt: int) -> PerceptionResult:
        return PerceptionResult(ok=True, plan=PLAN, record={})

    def correct(self, plan: Plan) -> tuple[Plan, dict]:
        self.looks.append(plan)
        return shifted_plan(plan, SECOND_ARM, lambda q: q + 0.05), {"ok": True}


class TestSupervisorLook:
    def run(self, look: bool):
        config = SupervisorConfig(corrections=CorrectionConfig(second_hand_look=look))
        sup = Supervisor(config, np.zeros(20), FIRST_ARM, SECOND_ARM)
        services, state, step = LookServices(), sup.initial(), 0
        t = 0.0
        while state.stage not in (Stage.SECOND_GRASP, Stage.ABORTED) and t < 20.0:
            state = sup.step(state, t, holding(step), OPEN_HAND, services)
            step += 1
            t = round(step * 0.01, 10)
        return state, services, t

    def test_the_approach_stops_at_its_last_via_point_for_the_look(self):
        state, services, t = self.run(look=True)
        assert state.stage == Stage.SECOND_GRASP
        assert state.second_command == GraspCommand.GRASP
        assert len(services.looks) == 1
        waypoint, look, final = state.segments[-3:]
        np.testing.assert_array_equal(waypoint.q_end, PLAN.q_waypoint)
        np.testing.assert_array_equal(look.q_start, PLAN.q_waypoint)
        np.testing.assert_array_equal(look.q_end, PLAN.approach[-1])
        assert look.via == ()
        assert final.t_start >= look.t_end + CorrectionConfig().look_settle
        np.testing.assert_array_equal(final.q_start, PLAN.approach[-1])
        np.testing.assert_allclose(final.q_end[SECOND_ARM], 0.25)
        np.testing.assert_allclose(state.perception.plan.q_final[SECOND_ARM], 0.25)
        np.testing.assert_allclose(state.perception.plan.approach[-1][SECOND_ARM], 0.2)
        assert state.perception.record["second_hand_look"] == {"ok": True}
        assert t >= final.t_end + SupervisorConfig().arrive_settle

    def test_without_the_look_the_plan_is_as_perceived(self):
        state, services, _ = self.run(look=False)
        assert state.stage == Stage.SECOND_GRASP
        assert services.looks == []
        np.testing.assert_array_equal(state.segments[-1].q_end, PLAN.q_final)

    def test_the_look_lengthens_the_longest_run_by_its_stop(self):
        on = SupervisorConfig(corrections=CorrectionConfig(second_hand_look=True))
        assert on.longest_run() - SupervisorConfig().longest_run() == pytest.approx(
            on.max_attempts * (on.final_duration + CorrectionConfig().look_settle))


class TestConfig:
    def test_a_bad_registration_knob_names_the_field(self):
        from handover_drake.errors import UserInputError
        config = CorrectionConfig(second_registration=HandRegistrationConfig(max_shift=0.0))
        with pytest.raises(UserInputError, match=r"^supervisor\.corrections\."
                           r"second_registration\.max_shift = 0\.0: must be positive"):
            config.validate()

    def test_the_cameras_registration_names_its_own_block(self):
        from handover_drake.errors import UserInputError
        with pytest.raises(UserInputError, match=r"^perception\.registration\.refine = 0:"):
            HandRegistrationConfig(refine=0).validate()

    def test_a_non_positive_touch_speed_names_the_field(self):
        from handover_drake.errors import UserInputError
        with pytest.raises(UserInputError, match=r"corrections.touch_speed = 0.0: must be > 0"):
            CorrectionConfig(touch_speed=0.0).validate()

    def test_a_slow_move_lasts_its_length_over_the_speed_up_to_the_budget(self):
        config = CorrectionConfig(touch_speed=0.02, touch_travel=0.04)
        assert config.touch_duration(0.01) == pytest.approx(0.5)
        assert config.touch_duration(0.1) == pytest.approx(2.0)
        assert config.touch_duration(0.0) == pytest.approx(0.01)


PINCH_AXIS = np.array([0.0, 1.0, 0.0])
"""The toy pinch's axis in the hand frame: the thumb's contact normal; the index's is -y."""
HALF_WIDTH = 0.025
"""The toy object's half width along the pinch axis (m): a slab |y| <= 0.025 at the plan."""
ALL_AXES = np.eye(3)


def slab_contacts(offset: np.ndarray, thumb_depth: float = 0.0, index_depth: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thumb (+y side) and index (-y side) contact points on the slab moved by `offset` (the
    true object), the planned slab's closest points to them and its normals; the middle
    finger's row is a contact point nowhere near (it must not count unless touching)."""
    y = HALF_WIDTH + offset[1]
    points = np.array([[0.01, y + thumb_depth, 0.03],
                       [0.0, -HALF_WIDTH + offset[1] - (index_depth or 0.0), 0.03],
                       [0.5, 0.5, 0.5]])
    planned = points.copy()
    planned[0, 1], planned[1, 1] = HALF_WIDTH, -HALF_WIDTH
    planned[2] = (0.5, HALF_WIDTH, 0.5)
    normals = np.array([PINCH_AXIS, -PINCH_AXIS, PINCH_AXIS])
    return points, planned, normals


class TestRecentreOffset:
    """corrections.recentre_offset on a slab whose true offset is known."""

    def test_the_thumb_alone_recovers_the_offset_along_the_pinch_axis(self):
        points, planned, normals = slab_contacts(np.array([0.0, 0.008, 0.0]))
        offset = recentre_offset(points, planned, normals, np.array([True, False, False]),
                                 ALL_AXES, 0.02)
        np.testing.assert_allclose(offset, [0.0, 0.008, 0.0], atol=1e-12)

    def test_a_sensed_point_a_millimetre_off_gives_the_offset_within_that(self):
        points, planned, normals = slab_contacts(np.array([0.0, -0.006, 0.0]),
                                                 index_depth=0.001)
        offset = recentre_offset(points, planned, normals, np.array([False, True, False]),
                                 ALL_AXES, 0.02)
        assert np.linalg.norm(offset - [0.0, -0.006, 0.0]) <= 0.001 + 1e-12

    def test_symmetric_contacts_move_nothing(self):
        """Thumb and index both 3 mm outside the plan: a wider object, not a moved one."""
        points, planned, normals = slab_contacts(np.zeros(3), 0.003, 0.003)
        offset = recentre_offset(points, planned, normals, np.array([True, True, False]),
                                 ALL_AXES, 0.02)
        np.testing.assert_allclose(offset, 0.0, atol=1e-12)

    def test_contacts_at_their_planned_points_move_nothing(self):
        points, planned, normals = slab_contacts(np.zeros(3))
        offset = recentre_offset(points, planned, normals, np.array([True, True, False]),
                                 ALL_AXES, 0.02)
        np.testing.assert_allclose(offset, 0.0, atol=1e-12)

    def test_only_the_given_axes_move(self):
        """The contact's normal is tilted between y and z: restricted to z, only z moves."""
        normal = np.array([0.0, 0.6, 0.8])
        points, planned = np.array([[0.0, 0.0, 0.01]]), np.zeros((1, 3))
        offset = recentre_offset(points, planned, normal[None], np.array([True]),
                                 np.array([[0.0, 0.0, 1.0]]), 0.02)
        np.testing.assert_allclose(offset, [0.0, 0.0, 0.008 / 0.8], atol=1e-12)

    def test_the_max_correction_bounds_the_offset(self):
        """Thumb 15 mm out along y, a contact 15 mm out along z: 21 mm, clipped to 20."""
        points, planned, normals = slab_contacts(np.array([0.0, 0.015, 0.0]))
        points[2], planned[2], normals[2] = (0.0, 0.0, 0.065), (0.0, 0.0, 0.05), (0, 0, 1)
        offset = recentre_offset(points, planned, normals, np.array([True, False, True]),
                                 ALL_AXES, 0.02)
        np.testing.assert_allclose(offset, 0.02 * np.array([0.0, 1.0, 1.0]) / np.sqrt(2.0),
                                   atol=1e-12)

    def test_a_contact_beyond_the_max_correction_is_left_out(self):
        """The middle finger reads a contact 0.475 m outside (as a noise reading's point at the
        world origin does): only the thumb counts."""
        points, planned, normals = slab_contacts(np.array([0.0, 0.008, 0.0]))
        offset = recentre_offset(points, planned, normals, np.array([True, False, True]),
                                 ALL_AXES, 0.02)
        np.testing.assert_allclose(offset, [0.0, 0.008, 0.0], atol=1e-12)

    def test_no_touching_fingertip_or_a_nan_point_moves_nothing(self):
        points, planned, normals = slab_contacts(np.array([0.0, 0.008, 0.0]))
        np.testing.assert_array_equal(recentre_offset(
            points, planned, normals, np.zeros(3, bool), ALL_AXES, 0.02), np.zeros(3))
        points[0, 1] = np.nan
        np.testing.assert_array_equal(recentre_offset(
            points, planned, normals, np.array([True, False, False]), ALL_AXES, 0.02),
            np.zeros(3))


class TestTouchContacts:
    """Touch.contacts: which fingertips the slow approach stops on."""

    def test_a_force_above_the_threshold_touches(self):
        touch = Touch(False, (True, True, False), (0.3, 0.06, 0.0))
        assert touch.contacts(0.1).tolist() == [True, False, False]

    def test_nan_and_invalid_readings_never_touch(self):
        touch = Touch(False, (True, True, True), (float("nan"), 0.4, 0.4),
                      valid=(True, False, True))
        assert touch.contacts(0.1).tolist() == [False, False, True]


TOUCH_AT = 0.185
"""The fake object: the second hand's fingertips meet it once the second arm's commanded angle
passes this (rad); PLAN's approach runs 0.15 -> 0.2 on its last segment."""


class TouchServices(LookServices):
    """hand_travel: 0.1 m per rad of the second arm's first joint; recentre moves the grasp
    target by -0.01 rad and steps the arm from where it is by -0.005 rad (off the object),
    recording where it was called."""

    def __init__(self):
        super().__init__()
        self.recentred = []

    def hand_travel(self, q_start: np.ndarray, q_end: np.ndarray) -> float:
        return 0.1 * abs(float(q_end[SECOND_ARM[0]] - q_start[SECOND_ARM[0]]))

    def recentre(self, plan: Plan, q_now: np.ndarray, second: Touch) -> tuple[Plan, dict]:
        self.recentred.append((q_now.copy(), second))
        q_from = q_now.copy()
        q_from[SECOND_ARM] -= 0.005
        return (shifted_plan(plan, SECOND_ARM, lambda q: q - 0.01), q_from,
                {"offset": [0.0, 0.0, 0.0]})


def run_to_second_grasp(config: SupervisorConfig, touches: bool, frozen: bool = False):
    """Step a supervisor with `config` every 10 ms until SECOND_GRASP (or abort): the second
    hand's thumb reads 0.3 N during APPROACH while the commanded arm is past TOUCH_AT
    (drifting like a live sensor), or from the start of APPROACH repeating to the bit
    (frozen). Returns the state, the services and the trace (t, commanded angle, state)."""
    sup = Supervisor(config, np.zeros(20), FIRST_ARM, SECOND_ARM)
    services, state, step = TouchServices(), sup.initial(), 0
    t, trace = 0.0, []
    while state.stage not in (Stage.SECOND_GRASP, Stage.ABORTED) and t < 30.0:
        q, _ = evaluate(state.segments, np.zeros(20), t)
        reached = state.stage == Stage.APPROACH and (
            frozen or (touches and q[SECOND_ARM[0]] >= TOUCH_AT))
        thumb = 0.3 + (0.0 if frozen else 1e-9 * step)
        second = Touch(False, (True, False, False), (thumb, 0.0, 0.0)) if reached else OPEN_HAND
        state = sup.step(state, t, holding(step), second, services)
        trace.append((t, q[SECOND_ARM[0]], state))
        step += 1
        t = round(step * 0.01, 10)
    return state, services, trace


class TestSupervisorTactileSecondGrasp:
    def run(self, touches: bool, frozen: bool = False, look: bool = False):
        """Step until SECOND_GRASP; the second hand's thumb reads 0.3 N (drifting like a live
        sensor, or repeating to the bit: frozen) while the commanded arm is past TOUCH_AT."""
        config = SupervisorConfig(corrections=CorrectionConfig(
            tactile_second_grasp=True, second_hand_look=look))
        return run_to_second_grasp(config, touches, frozen)

    def test_the_last_segment_is_slow_and_stops_at_the_first_contact(self):
        state, services, trace = self.run(touches=True)
        speed = CorrectionConfig().touch_speed
        assert state.stage == Stage.SECOND_GRASP
        assert len(services.recentred) == 1
        q_now, touch = services.recentred[0]
        assert touch.forces[0] > CorrectionConfig().contact_force
        via, slow, rest = state.segments[-3:]
        np.testing.assert_array_equal(via.q_end, PLAN.approach[-1])
        np.testing.assert_array_equal(slow.q_start, PLAN.approach[-1])
        np.testing.assert_array_equal(slow.q_end, PLAN.q_final)
        assert slow.t_end - slow.t_start == pytest.approx(0.1 * 0.05 / speed)
        # The stop: the rest starts at the step the commanded angle first passed TOUCH_AT,
        # from where the arm was commanded then.
        first = next(i for i, (_, q, _) in enumerate(trace) if q >= TOUCH_AT)
        assert rest.t_start == trace[first][0] < slow.t_end
        np.testing.assert_array_equal(rest.q_start, q_now)
        assert q_now[SECOND_ARM[0]] == trace[first][1]
        assert trace[first - 1][1] < TOUCH_AT
        # Off the surface first, then to the re-centred grasp pose.
        (q_from,) = rest.via
        np.testing.assert_allclose(q_from[SECOND_ARM], q_now[SECOND_ARM] - 0.005)
        np.testing.assert_allclose(rest.q_end[SECOND_ARM], 0.19)
        np.testing.assert_allclose(state.perception.plan.q_final[SECOND_ARM], 0.19)
        assert rest.t_end - rest.t_start == pytest.approx(
            0.1 * (0.005 + abs(0.19 - q_from[SECOND_ARM[0]])) / speed)
        assert state.perception.record["tactile_second_grasp"]["contact"] is True
        assert state.perception.record["tactile_second_grasp"]["touched"] == [
            True, False, False]
        assert not state.touching

    def test_without_contact_it_reaches_the_planned_end_and_closes(self):
        state, services, _ = self.run(touches=False)
        assert state.stage == Stage.SECOND_GRASP
        assert services.recentred == []
        np.testing.assert_array_equal(state.segments[-1].q_end, PLAN.q_final)
        assert state.perception.record["tactile_second_grasp"] == {"contact": False}

    def test_a_reading_frozen_before_the_slow_segment_does_not_stop_it(self):
        """The thumb repeats 0.3 N to the bit from the start of APPROACH: invalid by the time
        the slow segment starts, so the approach runs to its planned end."""
        state, services, _ = self.run(touches=False, frozen=True)
        assert state.stage == Stage.SECOND_GRASP
        assert services.recentred == []
        np.testing.assert_array_equal(state.segments[-1].q_end, PLAN.q_final)
        assert state.perception.record["tactile_second_grasp"] == {"contact": False}

    def test_with_the_look_the_slow_segment_follows_it(self):
        state, services, _ = self.run(touches=True, look=True)
        assert state.stage == Stage.SECOND_GRASP
        assert len(services.looks) == 1 and len(services.recentred) == 1
        slow, rest = state.segments[-2:]
        np.testing.assert_allclose(slow.q_end[SECOND_ARM], 0.25)
        np.testing.assert_allclose(rest.q_end[SECOND_ARM], 0.24)

    def test_the_longest_run_budgets_the_slow_moves(self):
        on = SupervisorConfig(corrections=CorrectionConfig(tactile_second_grasp=True))
        off = SupervisorConfig(corrections=CorrectionConfig(guarded_approach=False))
        c = on.corrections
        assert on.longest_run() - off.longest_run() == pytest.approx(
            on.max_attempts * 2.0 * c.touch_travel / c.touch_speed)


class TestSupervisorGuardedApproach:
    """The default approach (corrections.guarded_approach): at its usual pace, watched for the
    second hand's first contact."""

    def run(self, touches: bool, guarded: bool = True):
        """Step until SECOND_GRASP; the thumb reads 0.3 N while the commanded arm is past
        TOUCH_AT (the first contact on the way, as a hand the kinematic error puts into
        the object's path)."""
        config = SupervisorConfig(corrections=CorrectionConfig(guarded_approach=guarded))
        return run_to_second_grasp(config, touches)

    def test_a_contact_on_the_way_steps_off_and_goes_to_the_recentred_pose(self):
        state, services, trace = self.run(touches=True)
        assert state.stage == Stage.SECOND_GRASP
        assert len(services.recentred) == 1
        final, rest = state.segments[-2:]
        # The usual approach from the waypoint, through its via point, in final_duration...
        np.testing.assert_array_equal(final.q_start, PLAN.q_waypoint)
        assert len(final.via) == 1
        np.testing.assert_array_equal(final.via[0], PLAN.approach[0])
        assert final.t_end - final.t_start == pytest.approx(SupervisorConfig().final_duration)
        # ...stopped at the first contact: off the surface, then to the re-centred pose.
        first = next(i for i, (_, q, _) in enumerate(trace) if q >= TOUCH_AT)
        q_now, _ = services.recentred[0]
        assert rest.t_start == trace[first][0] < final.t_end
        np.testing.assert_array_equal(rest.q_start, q_now)
        np.testing.assert_allclose(rest.via[0][SECOND_ARM], q_now[SECOND_ARM] - 0.005)
        np.testing.assert_allclose(rest.q_end[SECOND_ARM], 0.19)
        speed = CorrectionConfig().touch_speed
        assert rest.t_end - rest.t_start == pytest.approx(
            0.1 * (0.005 + abs(0.19 - rest.via[0][SECOND_ARM[0]])) / speed)
        assert state.perception.record["tactile_second_grasp"]["touched"] == [
            True, False, False]
        assert not state.touching

    def test_without_contact_it_arrives_as_planned_and_records_nothing(self):
        state, services, _ = self.run(touches=False)
        assert state.stage == Stage.SECOND_GRASP
        assert services.recentred == []
        np.testing.assert_array_equal(state.segments[-1].q_end, PLAN.q_final)
        assert "tactile_second_grasp" not in state.perception.record

    def test_unguarded_a_contact_does_not_stop_it(self):
        state, services, _ = self.run(touches=True, guarded=False)
        assert state.stage == Stage.SECOND_GRASP
        assert services.recentred == []
        np.testing.assert_array_equal(state.segments[-1].q_end, PLAN.q_final)

    def test_the_longest_run_budgets_one_slow_rest_per_attempt(self):
        on, off = SupervisorConfig(), SupervisorConfig(
            corrections=CorrectionConfig(guarded_approach=False))
        c = on.corrections
        assert on.longest_run() - off.longest_run() == pytest.approx(
            on.max_attempts * c.touch_travel / c.touch_speed)

    @pytest.mark.parametrize("clearance", [-0.001, math.inf, math.nan])
    def test_a_negative_or_infinite_clearance_names_the_field(self, clearance):
        from handover_drake.errors import UserInputError
        with pytest.raises(UserInputError, match=(
                rf"corrections.touch_clearance = {clearance}: must be finite and >= 0")):
            CorrectionConfig(touch_clearance=clearance).validate()


class TestOffSurface:
    def test_the_touching_fingertips_mean_normal(self):
        normals = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        np.testing.assert_allclose(off_surface(normals, np.array([True, True, False])),
                                   np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0))

    def test_opposite_contacts_or_none_give_no_step(self):
        normals = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [np.nan, 0.0, 0.0]])
        np.testing.assert_array_equal(off_surface(normals, np.array([True, True, True])),
                                      np.zeros(3))
        np.testing.assert_array_equal(off_surface(normals, np.zeros(3, bool)), np.zeros(3))


class TestRecentreOnTheModel:
    """HandoverSupervisor.recentre on the built pipeline's supervisor, its inputs fixed: a
    thumb contact 6 mm outside the planned object along its normal moves the grasp pose
    6 mm along that normal (the frames: palm to hand, estimate to second hand)."""

    def test_a_contact_outside_the_plan_moves_the_second_hand_by_it(self):
        from pydrake.math import RigidTransform

        from handover_drake.handover.pipeline import build_handover
        from handover_drake.localization.system import LocalizationEstimate
        from handover_drake.scenario import load_scenario

        setup = build_handover(load_scenario())
        system = setup.supervisor
        core = system._supervisor
        context = system.CreateDefaultContext()
        q = core.q_home.copy()
        plan = Plan(q_waypoint=q, q_final=q)
        X_H1O = RigidTransform(setup.station.X_H1O_start)
        estimate = dataclasses.replace(LocalizationEstimate(), X_H1O=X_H1O)
        perception = PerceptionResult(ok=True, plan=plan, record={"estimate": estimate})
        context.get_mutable_abstract_state(0).set_value(
            dataclasses.replace(core.initial(), perception=perception))
        X_H2O = system.planned_object(plan, X_H1O, q)
        # A point on the planned surface nearest the second hand's origin, then 6 mm out.
        p_O = np.linalg.inv(X_H2O)[:3, 3]
        closest_O, normal_O = system._distances.closest_points_and_normals(p_O[None])
        normal_H2 = X_H2O[:3, :3] @ normal_O[0]
        touch_H2 = X_H2O[:3, :3] @ closest_O[0] + X_H2O[:3, 3] + 0.006 * normal_H2
        points = np.zeros(9)
        points[:3] = touch_H2  # the palm frame is welded to H2 with no offset
        system.GetInputPort("second_contact_points").FixValue(context, points)
        thumb = Touch(False, (True, False, False), (0.5, 0.0, 0.0))
        moved, q_from, record = system.recentre(context, plan, q, thumb)
        np.testing.assert_allclose(record["offset"], 0.006 * normal_H2, atol=1e-6)
        clearance = CorrectionConfig().touch_clearance
        np.testing.assert_allclose(record["step"], (0.006 + clearance) * normal_H2, atol=1e-6)
        assert record["outside_mm"][0] == pytest.approx(6.0, abs=1e-3)
        np.testing.assert_allclose(record["intended"], X_H2O[:3, 3], atol=1e-12)
        X_WH2 = system._second_hand_pose(q, core.second_arm, q[core.second_arm])
        X_WH2_moved = system._second_hand_pose(moved.q_final, core.second_arm,
                                                moved.q_final[core.second_arm])
        np.testing.assert_allclose(X_WH2_moved[:3, 3] - X_WH2[:3, 3],
                                   X_WH2[:3, :3] @ (0.006 * normal_H2), atol=2e-4)
        # The rest of the approach starts by stepping the hand that much and the clearance
        # more along the normal: off the surface the thumb met.
        X_WH2_from = system._second_hand_pose(q_from, core.second_arm, q_from[core.second_arm])
        np.testing.assert_allclose(X_WH2_from[:3, 3] - X_WH2[:3, 3],
                                   X_WH2[:3, :3] @ ((0.006 + clearance) * normal_H2), atol=2e-4)


class TestDeeperBy:
    """corrections.deeper_by: the margin, less whatever would bring the palm nearer than it."""

    @pytest.mark.parametrize(("room", "extra"), [
        (0.03, 0.01), (0.02, 0.01), (0.015, 0.005), (0.01, 0.0), (0.004, 0.0), (-0.002, 0.0),
        (math.inf, 0.0), (math.nan, 0.0)])
    def test_the_palm_keeps_the_margin(self, room, extra):
        assert deeper_by(room, 0.01) == pytest.approx(extra, abs=1e-15)

    def test_a_negative_or_infinite_margin_names_the_field(self):
        from handover_drake.errors import UserInputError
        for margin in (-0.001, math.inf, math.nan):
            with pytest.raises(UserInputError, match=(
                    rf"corrections.depth_margin = {margin}: must be finite and >= 0")):
                CorrectionConfig(depth_margin=margin).validate()


class TestDeepenedOnTheModel:
    """HandoverSupervisor.deepened on the built pipeline's supervisor (depth_margin 10 mm): the
    sugar box estimated square in front of the second palm, its near face a known gap off
    the palm's face; the grasp pose moves along the approach by deeper_by(gap), its
    orientation kept."""

    @pytest.fixture(scope="class")
    @staticmethod
    def setup():
        from handover_drake.handover.pipeline import build_handover
        from handover_drake.scenario import load_scenario

        scenario = load_scenario()
        scenario.supervisor.corrections.depth_margin = 0.01
        return build_handover(scenario)

    @staticmethod
    def pose(system, q):
        arm = system._supervisor.second_arm
        return system._second_hand_pose(q, arm, q[arm])

    def estimate(self, setup, q, gap: float):
        """X_H1O with the box's 38 mm side along the second hand's n, its 175 mm side along
        f (wider than the 90 mm palm) and its near face `gap` off the palm's face."""
        from pydrake.math import RigidTransform

        system = setup.supervisor
        X_H2O = np.eye(4)
        X_H2O[:3, :3] = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
        palm_face = setup.station.scenario.hand.palm_half_extents[2]
        X_H2O[2, 3] = palm_face + gap + 0.019
        system._set_posture(q)
        X_WH1 = system._first_hand_frame.CalcPoseInWorld(system._plant_context).GetAsMatrix4()
        return RigidTransform(np.linalg.inv(X_WH1) @ self.pose(system, q) @ X_H2O)

    @pytest.mark.parametrize(("gap", "extra"), [(0.03, 0.01), (0.015, 0.005), (0.006, 0.0)])
    def test_the_grasp_pose_goes_deeper_along_the_approach(self, setup, gap, extra):
        system = setup.supervisor
        core = system._supervisor
        q = core.q_home.copy()
        q_waypoint = q.copy()
        q_waypoint[core.second_arm[3]] -= 0.1  # the elbow: the approach's direction
        plan = Plan(q_waypoint=q_waypoint, q_final=q, q_retreat=q.copy())
        deeper, moved = system.deepened(plan, self.estimate(setup, q, gap))
        assert moved == pytest.approx(extra, abs=5e-4)
        X_start, X_end = self.pose(system, q_waypoint), self.pose(system, q)
        direction = X_end[:3, 3] - X_start[:3, 3]
        X_deeper = self.pose(system, deeper.q_final)
        np.testing.assert_allclose(X_deeper[:3, 3] - X_end[:3, 3],
                                   moved * direction / np.linalg.norm(direction), atol=2e-4)
        np.testing.assert_allclose(X_deeper[:3, :3], X_end[:3, :3], atol=1e-3)
        np.testing.assert_array_equal(deeper.q_retreat[core.second_arm],
                                      deeper.q_final[core.second_arm])
        np.testing.assert_array_equal(deeper.q_waypoint, plan.q_waypoint)
