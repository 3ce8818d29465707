"""The handover supervisor on faked inputs: every path, and the release safety rule."""

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import pytest

from handover_drake.grasp.stabilizer import GraspCommand
from handover_drake.handover.config import CorrectionConfig
from handover_drake.handover.supervisor import (
    PerceptionResult,
    Plan,
    Stage,
    Supervisor,
    SupervisorConfig,
    SupervisorState,
    Touch,
)
from handover_drake.handover.trajectory import Segment, evaluate

HOLDING = Touch(stabilized=True, in_contact=(True, True, True), forces=(2.0, 1.0, 1.0))
CONFIG_FORCE = SupervisorConfig().min_hold_force
OPEN = Touch(stabilized=False, in_contact=(False, False, False), forces=(0.0, 0.0, 0.0))
FIRST_ARM = np.arange(6, 13)
SECOND_ARM = np.arange(13, 20)
Q_HOME = np.zeros(20)
PLAN = Plan(q_waypoint=np.full(20, 0.1), q_final=np.full(20, 0.2))
DT = 0.01


def supervisor(**config) -> Supervisor:
    return Supervisor(SupervisorConfig(**config), Q_HOME, FIRST_ARM, SECOND_ARM)


def succeed(attempt: int) -> PerceptionResult:
    return PerceptionResult(ok=True, plan=PLAN, record={"attempt": attempt})


NECK = np.arange(3, 6)
GAZE_TARGET = np.array([-0.5, 0.0, 0.1])


class FakeServices:
    """Gaze turns the neck to GAZE_TARGET; perceive is the given function."""

    def __init__(self, perceive: Callable[[int], PerceptionResult]):
        self._perceive = perceive
        self.gazes = 0
        self.recentred = []

    def gaze(self, q_reference: np.ndarray) -> np.ndarray:
        self.gazes += 1
        q = q_reference.copy()
        q[NECK] = GAZE_TARGET
        return q

    def perceive(self, attempt: int) -> PerceptionResult:
        return self._perceive(attempt)

    def hand_travel(self, q_start: np.ndarray, q_end: np.ndarray) -> float:
        return 0.1 * float(np.linalg.norm(q_end - q_start))

    def recentre(self, plan: Plan, q_now: np.ndarray, second: Touch
                 ) -> tuple[Plan, np.ndarray, dict]:
        """The guarded approach's contact: the plan as it was, the step where the arms are."""
        self.recentred.append(q_now.copy())
        return plan, q_now, {"offset": [0.0, 0.0, 0.0]}


def live(touch: Touch, t: float) -> Touch:
    """The touch as a live sensor reads it: nonzero forces drift by a nano-newton per step,
    so that no reading repeats to the bit (the supervisor takes a repeat for a frozen
    sensor)."""
    drift = 1e-9 * round(t / DT)
    return dataclasses.replace(touch, forces=tuple(f + drift if f else f for f in touch.forces))


def run(
    sup: Supervisor,
    first: Callable[[float, SupervisorState], Touch],
    second: Callable[[float, SupervisorState], Touch],
    perceive: Callable[[int], PerceptionResult] = succeed,
    until: float = 30.0,
) -> list[tuple[float, SupervisorState, Touch]]:
    """Step the supervisor every DT; returns (t, state after the step, second touch) each step."""
    state = sup.initial()
    services = FakeServices(perceive)
    trace = []
    t = 0.0
    while t < until and not state.finished:
        touch_second = live(second(t, state), t)
        state = sup.step(state, t, live(first(t, state), t), touch_second, services)
        trace.append((t, state, touch_second))
        t = round(t + DT, 10)
    return trace


def second_follows_command(t: float, state: SupervisorState) -> Touch:
    return HOLDING if state.second_command == GraspCommand.GRASP else OPEN


def first_follows_command(t: float, state: SupervisorState) -> Touch:
    return HOLDING if state.first_command == GraspCommand.GRASP else OPEN


class TestHappyPath:
    def test_all_stages_in_order(self) -> None:
        trace = run(supervisor(), first_follows_command, second_follows_command)
        final = trace[-1][1]
        assert final.stage == Stage.DONE
        assert final.failure == ""
        assert [name for _, name in final.history] == [
            "FIRST_GRASP", "GAZE", "PERCEIVE", "APPROACH", "SECOND_GRASP",
            "RELEASE", "RETRACT", "CHECK", "DONE",
        ]

    def test_gaze_then_approach_through_the_waypoint(self) -> None:
        trace = run(supervisor(), first_follows_command, second_follows_command)
        segments = trace[-1][1].segments
        np.testing.assert_array_equal(segments[0].q_end[NECK], GAZE_TARGET)
        np.testing.assert_array_equal(segments[1].q_end, PLAN.q_waypoint)
        np.testing.assert_array_equal(segments[2].q_start, PLAN.q_waypoint)
        np.testing.assert_array_equal(segments[2].q_end, PLAN.q_final)
        # Without a retreat in the plan, the check sends both arms home at once.
        assert len(segments) == 4
        np.testing.assert_array_equal(segments[3].q_start, PLAN.q_final)
        np.testing.assert_array_equal(segments[3].q_end[FIRST_ARM], Q_HOME[FIRST_ARM])
        np.testing.assert_array_equal(segments[3].q_end[SECOND_ARM], Q_HOME[SECOND_ARM])

    def test_the_second_hand_follows_the_approach_there_and_back(self) -> None:
        """The final approach passes the plan's via points; backing off after a failed
        second grasp passes them in reverse, the other joints at the waypoint's."""
        via = []
        for value in (0.13, 0.17):
            q = PLAN.q_waypoint.copy()
            q[SECOND_ARM] = value
            via.append(q)
        plan = Plan(PLAN.q_waypoint, PLAN.q_final, approach=tuple(via))
        trace = run(supervisor(max_attempts=2), first_follows_command, lambda t, s: OPEN,
                    lambda attempt: PerceptionResult(ok=True, plan=plan))
        segments = trace[-1][1].segments
        final = next(s for s in segments if np.array_equal(s.q_end, PLAN.q_final))
        assert [q[SECOND_ARM][0] for q in final.via] == [0.13, 0.17]
        back = segments[segments.index(final) + 1]
        np.testing.assert_array_equal(back.q_end, PLAN.q_waypoint)
        assert [q[SECOND_ARM][0] for q in back.via] == [0.17, 0.13]
        assert all(np.array_equal(q[FIRST_ARM], PLAN.q_waypoint[FIRST_ARM]) for q in back.via)
        # The abort after the last attempt backs off the same way.
        abort = segments[-2]
        np.testing.assert_array_equal(abort.q_end[SECOND_ARM], PLAN.q_waypoint[SECOND_ARM])
        assert [q[SECOND_ARM][0] for q in abort.via] == [0.17, 0.13]

    def test_first_hand_backs_off_before_going_home(self) -> None:
        q_retreat = PLAN.q_final.copy()
        q_retreat[FIRST_ARM] = 0.3
        plan = Plan(PLAN.q_waypoint, PLAN.q_final, q_retreat=q_retreat)
        trace = run(
            supervisor(retreat_duration=0.8, check_duration=2.0), first_follows_command,
            second_follows_command, lambda attempt: PerceptionResult(ok=True, plan=plan),
        )
        final = trace[-1][1]
        assert final.stage == Stage.DONE
        history = dict((name, t) for t, name in final.history)
        retreat, home = final.segments[3], final.segments[4]
        assert retreat.t_start == pytest.approx(history["RETRACT"])
        assert retreat.t_end - retreat.t_start == pytest.approx(0.8)
        np.testing.assert_array_equal(retreat.q_end, q_retreat)
        # Then both arms go home together, the second carrying the object: the check.
        assert home.t_start == pytest.approx(history["CHECK"])
        assert history["CHECK"] >= retreat.t_end - 1e-9
        np.testing.assert_array_equal(home.q_start, q_retreat)
        np.testing.assert_array_equal(home.q_end[FIRST_ARM], Q_HOME[FIRST_ARM])
        np.testing.assert_array_equal(home.q_end[SECOND_ARM], Q_HOME[SECOND_ARM])
        assert history["DONE"] - history["CHECK"] == pytest.approx(2.0, abs=2 * DT)

    def test_perception_waits_for_the_gaze(self) -> None:
        trace = run(supervisor(gaze_duration=0.5), first_follows_command, second_follows_command)
        history = dict((name, t) for t, name in trace[-1][1].history)
        # The neck moves for gaze_duration, then rests for gaze_duration.
        assert history["PERCEIVE"] - history["GAZE"] >= 1.0 - 1e-9

    def test_second_hand_grasps_only_after_arriving(self) -> None:
        trace = run(supervisor(), first_follows_command, second_follows_command)
        grasp_time = next(t for t, s, _ in trace if s.second_command == GraspCommand.GRASP)
        arrival = trace[-1][1].segments[2].t_end
        assert grasp_time >= arrival


class TestFailures:
    @pytest.mark.parametrize(
        "reason",
        [
            "nearest blob has 100 points, fewer than min_blob_points = 1750",
            "filtered cloud is empty",
            "localization likelihood below threshold",
            "no feasible candidate",
        ],
    )
    def test_perception_failures_are_retried_then_abort(self, reason: str) -> None:
        calls = []

        def fail(attempt: int) -> PerceptionResult:
            calls.append(attempt)
            return PerceptionResult(ok=False, reason=reason)

        trace = run(supervisor(max_attempts=3), first_follows_command, second_follows_command, fail)
        final = trace[-1][1]
        assert final.stage == Stage.ABORTED
        assert final.failure == reason
        assert calls == [0, 1, 2]
        assert [why for _, why in final.retries] == [reason, reason]
        assert all(s.first_command == GraspCommand.GRASP for _, s, _ in trace)

    def test_retry_after_a_failure_can_succeed(self) -> None:
        def flaky(attempt: int) -> PerceptionResult:
            return succeed(attempt) if attempt == 1 else PerceptionResult(ok=False, reason="x")

        final = run(supervisor(), first_follows_command, second_follows_command, flaky)[-1][1]
        assert final.stage == Stage.DONE
        assert final.perception.record == {"attempt": 1}

    def test_first_grasp_never_stable(self) -> None:
        final = run(supervisor(), lambda t, s: OPEN, second_follows_command)[-1][1]
        assert final.stage == Stage.ABORTED
        assert final.failure == "first grasp not stable"

    def test_second_grasp_never_stable(self) -> None:
        trace = run(supervisor(max_attempts=2), first_follows_command, lambda t, s: OPEN)
        final = trace[-1][1]
        assert final.stage == Stage.ABORTED
        assert final.failure == "second grasp not stable"
        assert [why for _, why in final.retries] == ["second grasp not stable"]
        names = [name for _, name in final.history]
        assert names.count("SECOND_GRASP") == 2
        assert all(s.first_command == GraspCommand.GRASP for _, s, _ in trace)
        assert final.second_command == GraspCommand.RELEASE
        np.testing.assert_array_equal(final.segments[-1].q_end[SECOND_ARM], Q_HOME[SECOND_ARM])
        # Between the attempts: back to the waypoint, both arms home, then a fresh gaze.
        retry = names.index("SECOND_GRASP") + 1
        assert names[retry:retry + 2] == ["GAZE", "PERCEIVE"]
        ends = [segment.q_end for segment in final.segments]
        back = next(k for k, q in enumerate(ends) if np.array_equal(q, PLAN.q_final)) + 1
        np.testing.assert_array_equal(ends[back], PLAN.q_waypoint)
        np.testing.assert_array_equal(ends[back + 1][FIRST_ARM], Q_HOME[FIRST_ARM])
        np.testing.assert_array_equal(ends[back + 1][SECOND_ARM], Q_HOME[SECOND_ARM])

    def test_object_falls_during_the_check(self) -> None:
        def second(t: float, state: SupervisorState) -> Touch:
            if state.stage == Stage.CHECK and t - state.stage_start > 0.5:
                return OPEN
            return second_follows_command(t, state)

        final = run(supervisor(), first_follows_command, second)[-1][1]
        assert final.stage == Stage.ABORTED
        assert final.failure == "object fell from the second hand"

    def test_object_lost_from_the_first_hand_before_perceiving(self) -> None:
        def first(t: float, state: SupervisorState) -> Touch:
            return OPEN if state.stage == Stage.PERCEIVE else HOLDING

        final = run(supervisor(), first, second_follows_command)[-1][1]
        assert final.failure == "object lost from the first hand"


class TestReleaseSafety:
    def test_flickering_second_hand_never_releases_the_first(self) -> None:
        def flicker(t: float, state: SupervisorState) -> Touch:
            if state.second_command != GraspCommand.GRASP:
                return OPEN
            return HOLDING if int(t / DT) % 20 < 15 else OPEN  # holds 0.15 s at most

        trace = run(supervisor(stable_duration=0.3), first_follows_command, flicker)
        assert all(s.first_command == GraspCommand.GRASP for _, s, _ in trace)
        assert trace[-1][1].failure == "second grasp not stable"

    def test_one_weak_fingertip_is_not_a_hold(self) -> None:
        weak = Touch(stabilized=True, in_contact=(True, True, True), forces=(2.0, 1.0, 0.05))

        def second(t: float, state: SupervisorState) -> Touch:
            return weak if state.second_command == GraspCommand.GRASP else OPEN

        trace = run(supervisor(min_hold_force=0.1), first_follows_command, second)
        assert all(s.first_command == GraspCommand.GRASP for _, s, _ in trace)
        final = trace[-1][1]
        assert final.failure == "second grasp not stable"
        assert [name for _, name in final.history].count("SECOND_GRASP") == 3  # max_attempts

    def test_grip_below_its_target_is_not_released_to(self) -> None:
        """Held by touch, but gripping at 80 % of the set-points: the first hand stays closed
        until the grip reaches min_grip_fraction of them."""
        setpoints = (3.0, 1.5, 1.5)
        weak = Touch(True, (True, True, True), (2.4, 1.2, 1.2), setpoints)
        firm = Touch(True, (True, True, True), (2.9, 1.45, 1.45), setpoints)

        def second(t: float, state: SupervisorState) -> Touch:
            if state.second_command != GraspCommand.GRASP:
                return OPEN
            return firm if t - state.stage_start > 1.0 else weak

        trace = run(supervisor(min_grip_fraction=0.9), first_follows_command, second)
        opened = next(t for t, s, _ in trace if s.first_command == GraspCommand.RELEASE)
        grasp = next(t for t, name in trace[-1][1].history if name == "SECOND_GRASP")
        assert opened >= grasp + 1.0
        assert trace[-1][1].stage == Stage.DONE

    def test_random_touch_never_opens_the_first_hand_unsafely(self) -> None:
        """Touch switching at random: in each of 20 runs the first hand opens once, and only
        after the second has held for stable_duration (0.3 s: 31 steps, both ends in). The
        approach is not guarded, so that a touch on the way does not slow it and every run
        reaches the grasp within the 20 s of switches."""
        rng = np.random.default_rng(7)
        sup = supervisor(stable_duration=0.3,
                         corrections=CorrectionConfig(guarded_approach=False))
        for _ in range(20):
            switches = np.sort(rng.uniform(0.0, 20.0, size=40))

            def second(t: float, state: SupervisorState, switches=switches) -> Touch:
                return HOLDING if np.searchsorted(switches, t) % 2 else OPEN

            trace = run(sup, first_follows_command, second, until=20.0)
            commands = [sup.initial().first_command] + [s.first_command for _, s, _ in trace]
            opened = [
                k for k in range(len(trace))
                if commands[k] == GraspCommand.GRASP and commands[k + 1] == GraspCommand.RELEASE
            ]
            assert len(opened) == 1
            held = [touch.holds(CONFIG_FORCE) for _, _, touch in trace[: opened[0] + 1]]
            steps_held = held[::-1].index(False) if False in held else len(held)
            assert steps_held >= round(0.3 / DT) + 1


class TestLongestRun:
    """SupervisorConfig.longest_run bounds a run that takes every timeout and retry."""

    def test_the_slowest_success_ends_just_within_it(self) -> None:
        config = SupervisorConfig(corrections=CorrectionConfig(guarded_approach=False))
        q_retreat = PLAN.q_final.copy()
        q_retreat[FIRST_ARM] = 0.3
        plan = Plan(PLAN.q_waypoint, PLAN.q_final, q_retreat=q_retreat)
        late = 0.05  # each hand starts holding this long before its timeout would abort

        def first(t: float, state: SupervisorState) -> Touch:
            held = t >= config.first_grasp_timeout - config.settle - late
            return HOLDING if held and state.first_command == GraspCommand.GRASP else OPEN

        def second(t: float, state: SupervisorState) -> Touch:
            if state.stage in (Stage.RELEASE, Stage.RETRACT, Stage.CHECK):
                return HOLDING
            hold_from = config.second_grasp_timeout - config.stable_duration - late
            last = state.attempt == config.max_attempts
            grasping = state.stage == Stage.SECOND_GRASP and t - state.stage_start >= hold_from
            return HOLDING if last and grasping else OPEN

        trace = run(Supervisor(config, Q_HOME, FIRST_ARM, SECOND_ARM), first, second,
                    lambda attempt: PerceptionResult(ok=True, plan=plan), until=60.0)
        t_end, final, _ = trace[-1]
        assert final.stage == Stage.DONE
        assert [reason for _, reason in final.retries] == ["second grasp not stable"] * 2
        assert config.longest_run() - 0.5 < t_end <= config.longest_run()


class TestTrajectory:
    def test_minimum_jerk_rest_to_rest(self) -> None:
        segment = Segment(1.0, 3.0, np.zeros(2), np.array([1.0, -2.0]))
        q, v = segment.evaluate(1.0)
        np.testing.assert_array_equal(q, [0.0, 0.0])
        np.testing.assert_array_equal(v, [0.0, 0.0])
        q, v = segment.evaluate(2.0)
        np.testing.assert_allclose(q, [0.5, -1.0])
        # Peak speed of a minimum-jerk profile: 15/8 of the mean, 1.875 * delta / 2 s.
        np.testing.assert_allclose(v, [0.9375, -1.875])
        q, v = segment.evaluate(5.0)
        np.testing.assert_array_equal(q, [1.0, -2.0])
        np.testing.assert_array_equal(v, [0.0, 0.0])

    def test_sequence_uses_the_latest_started_segment(self) -> None:
        segments = (
            Segment(0.0, 1.0, np.zeros(1), np.ones(1)),
            Segment(2.0, 3.0, np.ones(1), np.full(1, 3.0)),
        )
        assert evaluate(segments, np.full(1, 9.0), -1.0)[0][0] == 9.0
        assert evaluate(segments, np.zeros(1), 1.5)[0][0] == 1.0
        assert evaluate(segments, np.zeros(1), 2.5)[0][0] == 2.0

    def test_via_points_are_passed_without_stopping(self) -> None:
        """Start (0, 0), via (1, 1), end (2, 0): two pieces of equal length, each half of the
        minimum-jerk distance; the motion reaches the via point at mid-time at peak speed."""
        segment = Segment(0.0, 2.0, np.zeros(2), np.array([2.0, 0.0]), via=(np.ones(2),))
        q, v = segment.evaluate(1.0)
        np.testing.assert_allclose(q, [1.0, 1.0])
        length = 2.0 * math.sqrt(2.0)
        # Peak speed 15/8 of the mean along the path, on the first piece's direction.
        np.testing.assert_allclose(np.linalg.norm(v), 1.875 * length / 2.0)
        for t in np.linspace(0.0, 2.0, 41):  # on the polyline: |q_x - 1| + q_y = 1
            q, v = segment.evaluate(t)
            assert abs(abs(q[0] - 1.0) + q[1] - 1.0) < 1e-12
            h = 1e-6  # the velocity is the derivative of the position
            if 0.0 < t < 2.0 and t != 1.0:  # not at the via point's kink
                numeric = (segment.evaluate(t + h)[0] - segment.evaluate(t - h)[0]) / (2 * h)
                np.testing.assert_allclose(v, numeric, atol=1e-5)
        np.testing.assert_array_equal(segment.evaluate(0.0)[1], [0.0, 0.0])
        np.testing.assert_allclose(segment.evaluate(2.0)[0], [2.0, 0.0])
        np.testing.assert_allclose(segment.evaluate(2.0)[1], [0.0, 0.0], atol=1e-12)

    def test_via_points_must_match_the_shape(self) -> None:
        with pytest.raises(ValueError, match="same shape"):
            Segment(0.0, 1.0, np.zeros(2), np.ones(2), via=(np.ones(3),))

    def test_segment_must_last(self) -> None:
        with pytest.raises(ValueError, match="segment must last"):
            Segment(1.0, 1.0, np.zeros(1), np.ones(1))
