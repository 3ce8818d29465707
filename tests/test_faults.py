"""Fault injection (issue 23): each fault kind injected into the simulated pipeline is noticed
by the supervisor, which retries or aborts with the object still held, and never opens the
first hand unless the second holds; and the outcome of a fault trial is classified."""

import csv
import dataclasses
import math
import re

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from handover_drake.cli import main
from handover_drake.errors import UserInputError
from handover_drake.experiments.campaign import (
    FAULT_COLUMNS,
    FAULT_PRESETS,
    RESULTS,
    CampaignSettings,
    TrialSpec,
    parse_faults,
    read_results,
    run_campaign,
    trial_specs,
)
from handover_drake.experiments.classifier import outcome
from handover_drake.experiments.report import write_report
from handover_drake.grasp.stabilizer import GraspCommand
from handover_drake.handover.faults import SOLVE_FAILURE, offset_estimate
from handover_drake.handover.pipeline import run_handover
from handover_drake.handover.supervisor import (
    PerceptionResult,
    Plan,
    Stage,
    Supervisor,
    SupervisorConfig,
    Touch,
)
from handover_drake.localization.system import LocalizationEstimate
from handover_drake.scenario import SCENARIOS_DIR, load_scenario
from handover_drake.station.config import FaultConfig
from handover_drake.station.faults import (
    Corruption,
    SignalFault,
    corrupt,
    faulted_frame,
    push_forces,
)

Q_HOME = np.zeros(20)
FIRST_ARM, SECOND_ARM = np.arange(6, 13), np.arange(13, 20)
PLAN = Plan(q_waypoint=np.full(20, 0.1), q_final=np.full(20, 0.2))
DT = 0.02
ATTEMPTS = (2.14, 3.16, 4.18, 5.2)
"""When the default sugar box handover perceives, attempt by attempt (s): the first grasp
settles at 1.12 s, each look takes 1 s and a step of the 50 Hz supervisor."""


def at(attempt: int):
    return pytest.approx(ATTEMPTS[attempt], abs=0.03)


def window(kind: str, attempt: int, **fields) -> FaultConfig:
    """A fault of `kind` active for 1 s around perception attempt `attempt` (0-based)."""
    return FaultConfig(kind=kind, time=ATTEMPTS[attempt] - 0.5, duration=1.0, **fields)


class TestFaultConfig:
    @pytest.mark.parametrize(("fields", "message"), [
        ({"kind": "meteor"}, "faults[0].kind 'meteor' is not valid; choose one of"),
        ({"kind": "push", "size": 0.0},
         "faults[0].size must be positive and finite for push (N)"),
        ({"kind": "push", "size": math.inf}, "faults[0].size must be positive and finite"),
        ({"kind": "push", "time": math.inf, "size": 1.0}, "faults[0]: time must be >= 0"),
        ({"kind": "camera_black", "size": 1.0}, "faults[0].size must be 0 for camera_black"),
        ({"kind": "camera_black", "duration": 0.0}, "faults[0]: time must be >= 0 and"),
        ({"kind": "tactile_freeze", "finger": 3}, "faults[0].finger must be 0, 1 or 2"),
        ({"kind": "tactile_freeze", "hand": "left"}, "faults[0].hand 'left' is not valid"),
        ({"kind": "push", "size": 1.0, "direction": [0, 0, 0]},
         "faults[0].direction must be three finite numbers"),
        ({"kind": "push", "size": math.nan}, "faults[0].size must be positive"),
        ({"kind": "push", "size": 1.0, "direction": [math.inf, 0, 0]},
         "faults[0].direction must be three finite numbers"),
    ])
    def test_bad_fields_are_one_line_errors(self, fields: dict, message: str) -> None:
        with pytest.raises(UserInputError, match=message.replace("(", r"\(").replace(")", r"\)")
                           .replace("[", r"\[").replace("]", r"\]")) as error:
            FaultConfig(**fields).validate()
        assert "\n" not in str(error.value)

    def test_a_scenario_file_lists_its_faults(self, tmp_path) -> None:
        path = tmp_path / "push.scenario.yaml"
        path.write_text("faults:\n  - {kind: push, time: 3.0, size: 5.0}\n"
                        "  - {kind: camera_black, time: 1.0, duration: 2.0}\n")
        scenario = load_scenario(path)
        assert [(f.kind, f.time, f.duration, f.size) for f in scenario.faults] == [
            ("push", 3.0, 0.1, 5.0), ("camera_black", 1.0, 2.0, 0.0)]

    def test_the_example_scenario_loads(self) -> None:
        scenario = load_scenario(SCENARIOS_DIR / "faults.scenario.yaml")
        assert [f.kind for f in scenario.faults] == ["camera_black", "tactile_freeze", "push"]
        assert (scenario.faults[1].hand, scenario.faults[1].finger) == ("second", 1)

    def test_an_unknown_glitching_joint_is_refused_when_built(self) -> None:
        from handover_drake.station.builder import build_station

        scenario = load_scenario()
        scenario.faults = [FaultConfig(kind="encoder_glitch", size=0.1, joint="l_knee_x")]
        with pytest.raises(UserInputError, match="encoder_glitch joint 'l_knee_x' is not a joint"):
            build_station(scenario)


class TestInjection:
    """The injection cores and systems corrupt exactly their window and entries."""

    def test_signal_fault_drops_freezes_and_adds_in_its_window(self) -> None:
        drop = Corruption(FaultConfig("tactile_dropout", 1.0, 0.5), (0,), "drop", np.nan)
        freeze = Corruption(FaultConfig("tactile_freeze", 1.0, 0.5), (1,), "freeze")
        add = Corruption(FaultConfig("encoder_glitch", 1.0, 0.5, 0.2), (2,), "add", 0.2)
        held = [np.full(3, np.nan), np.array([9.0, 7.0, 9.0]), np.full(3, np.nan)]
        live = np.array([1.0, 2.0, 3.0])
        np.testing.assert_array_equal(corrupt(live, 0.99, [drop, freeze, add], held), live)
        np.testing.assert_array_equal(corrupt(live, 1.0, [drop, freeze, add], held),
                                      [np.nan, 7.0, 3.2])
        np.testing.assert_array_equal(corrupt(live, 1.5, [drop, freeze, add], held), live)

    def test_a_frozen_signal_holds_its_value_at_the_start(self) -> None:
        builder = DiagramBuilder()
        source = builder.AddSystem(ConstantVectorSource([1.0, 2.0, 3.0]))
        fault = builder.AddSystem(SignalFault(3, [Corruption(
            FaultConfig("tactile_freeze", 0.1, 0.2), (1,), "freeze")]))
        builder.Connect(source.get_output_port(), fault.get_input_port())
        diagram = builder.Build()
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()
        source_context = source.GetMyMutableContextFromRoot(context)
        fault_context = fault.GetMyContextFromRoot(context)
        simulator.AdvanceTo(0.15)
        source.get_mutable_source_value(source_context).SetFromVector([4.0, 5.0, 6.0])
        np.testing.assert_array_equal(fault.get_output_port().Eval(fault_context), [4, 2, 6])
        simulator.AdvanceTo(0.35)
        np.testing.assert_array_equal(fault.get_output_port().Eval(fault_context), [4, 5, 6])

    def test_camera_frames_empty_and_black(self) -> None:
        depth = np.full((2, 3, 1), 0.4, dtype=np.float32)
        rgba = np.full((2, 3, 4), 200, dtype=np.uint8)
        faults = [FaultConfig("camera_empty", 1.0, 1.0), FaultConfig("camera_black", 3.0, 1.0)]
        empty, colour = faulted_frame(depth, rgba, 1.5, faults)
        assert np.all(np.isinf(empty)) and np.all(colour == 200)
        kept, black = faulted_frame(depth, rgba, 3.5, faults)
        assert np.all(kept == np.float32(0.4))
        assert np.all(black[..., :3] == 0) and np.all(black[..., 3] == 200)

    def test_push_force_and_estimate_offset(self) -> None:
        push = FaultConfig("push", 2.0, 0.1, 6.0, direction=[0.0, 3.0, 4.0])
        np.testing.assert_allclose(push_forces([push], 2.05), [0.0, 3.6, 4.8])
        np.testing.assert_array_equal(push_forces([push], 2.1), [0.0, 0.0, 0.0])
        offset = FaultConfig("localization_offset", 0.0, 1.0, 0.02, direction=[0.0, 0.0, -2.0])
        moved = offset_estimate(LocalizationEstimate(ok=True), 0.5, [offset])
        np.testing.assert_allclose(moved.X_H1O.translation(), [0.0, 0.0, -0.02])
        assert offset_estimate(LocalizationEstimate(), 1.0, [offset]).X_H1O.translation()[2] == 0


HOLDING = (2.0, 1.0, 1.0)


def live_touch(t: float, forces: tuple = HOLDING) -> Touch:
    """A holding hand as a live sensor reads it: forces drifting by a nano-newton per step."""
    drift = 1e-9 * round(t / DT)
    return Touch(True, (True, True, True), tuple(f + drift for f in forces))


OPEN = Touch(False, (False, False, False), (0.0, 0.0, 0.0))


class FakeServices:
    def gaze(self, q_reference: np.ndarray) -> np.ndarray:
        return q_reference

    def perceive(self, attempt: int) -> PerceptionResult:
        return PerceptionResult(ok=True, plan=PLAN)


def run_core(second, until: float = 20.0, q_measured=None):
    """Step the supervisor core at 50 Hz with a live holding first hand; `second(t, state)`
    gives the second hand's touch."""
    sup = Supervisor(SupervisorConfig(), Q_HOME, FIRST_ARM, SECOND_ARM)
    state, t, trace = sup.initial(), 0.0, []
    while t < until and not state.finished:
        first = live_touch(t) if state.first_command == GraspCommand.GRASP else OPEN
        state = sup.step(state, t, first, second(t, state), FakeServices(),
                         None if q_measured is None else q_measured(t, state))
        trace.append((t, state))
        t = round(t + DT, 10)
    return trace


class TestReleaseWithFaultedSensors:
    """Sensor faults on the second hand, on the supervisor core with live readings."""

    def test_a_frozen_reading_never_fakes_the_second_hands_hold(self) -> None:
        """The second hand held for 0.1 s, then its sensor froze there while the hand lost
        the object: the repeats mark the sensor frozen, the first hand never opens."""
        def second(t: float, state) -> Touch:
            if state.stage != Stage.SECOND_GRASP:
                return OPEN
            since = t - state.stage_start
            return live_touch(t) if since < 0.1 else live_touch(state.stage_start + 0.08)

        trace = run_core(second, until=60.0)
        assert all(s.first_command == GraspCommand.GRASP for _, s in trace)
        assert trace[-1][1].failure == "second grasp not stable"

    def test_the_release_waits_for_a_dropped_out_fingertip(self) -> None:
        """The index sensor of the second hand reads NaN for its first second of holding: the
        first hand opens only after it is back and has held stable_duration."""
        grasped = {}

        def second(t: float, state) -> Touch:
            if state.stage not in (Stage.SECOND_GRASP, Stage.RELEASE, Stage.RETRACT,
                                   Stage.CHECK):
                return OPEN
            start = grasped.setdefault("t", t)
            touch = live_touch(t)
            if t - start < 1.0:
                touch = dataclasses.replace(touch, forces=(touch.forces[0], math.nan,
                                                           touch.forces[2]))
            return touch

        trace = run_core(second)
        opened = next(t for t, s in trace if s.first_command == GraspCommand.RELEASE)
        assert opened >= grasped["t"] + 1.0 + SupervisorConfig().stable_duration
        assert trace[-1][1].stage == Stage.DONE


def perceptions(result) -> list[str]:
    """The retried and the final failure reasons of a run, in order."""
    return [reason for _, reason in result.retries] + [result.failure_reason]


@pytest.fixture(scope="class")
def deferred_run():
    """The default sugar box handover with four attempts, each met by a fault that makes the
    supervisor put its perception off: a frozen and a dropped-out fingertip of the first hand,
    an encoder glitch and an empty frame (no localization runs)."""
    scenario = load_scenario()
    scenario.supervisor.max_attempts = 4
    scenario.faults = [
        window("tactile_freeze", 0, finger=1),
        window("encoder_glitch", 1, size=0.2),
        window("camera_empty", 2),
        window("tactile_dropout", 3, finger=0),
    ]
    return run_handover(scenario, max_time=6.0)


class TestFaultsBeforeLooking:
    def test_a_frozen_fingertip_puts_the_perception_off(self, deferred_run) -> None:
        assert deferred_run.retries[0] == (
            at(0), "first hand's fingertip sensor dropped out or frozen")
        # Noticed stale_samples steps (0.1 s) after it froze, and no other alarm but the
        # dropout's, at once.
        assert deferred_run.alarms == [
            (pytest.approx(ATTEMPTS[0] - 0.5 + 0.1, abs=0.03),
             "first hand's fingertip 1 sensor frozen"),
            (pytest.approx(ATTEMPTS[3] - 0.5, abs=0.03),
             "first hand's fingertip 0 sensor dropped out")]

    def test_an_encoder_glitch_puts_the_perception_off(self, deferred_run) -> None:
        t, reason = deferred_run.retries[1]
        assert t == at(1)
        error = re.fullmatch(r"encoder reading (\S+) rad off its command \(> 0.05 rad\)", reason)
        assert 0.15 < float(error[1]) <= 0.2  # the 0.2 rad jump less the elbow's sag

    def test_an_empty_frame_fails_the_acquisition(self, deferred_run) -> None:
        t, reason = deferred_run.retries[2]
        assert t == at(2)
        assert reason.startswith("acquisition failed")

    def test_a_dropped_out_fingertip_ends_the_run_holding(self, deferred_run) -> None:
        assert deferred_run.failure_reason == "first hand's fingertip sensor dropped out or frozen"
        assert deferred_run.history[-1] == (at(3), "ABORTED")
        assert deferred_run.held_by == "first"
        assert outcome(deferred_run.success, deferred_run.held_by,
                       [name for _, name in deferred_run.history]) == "aborted_holding"


@pytest.fixture(scope="class")
def rejected_run():
    """The default sugar box handover whose three perceptions meet a black frame, an estimate
    moved 2 cm and a failing solve."""
    scenario = load_scenario()
    scenario.faults = [
        window("camera_black", 0),
        window("localization_offset", 1, size=0.02, direction=[0.0, 1.0, 0.0]),
        window("solve_failure", 2),
    ]
    return run_handover(scenario, max_time=5.0)


class TestFaultsInThePerception:
    def test_a_black_frame_is_rejected(self, rejected_run) -> None:
        assert rejected_run.retries[0] == (at(0), "camera frame black")

    def test_an_estimate_moved_by_centimetres_does_not_fit_its_cloud(self, rejected_run):
        t, reason = rejected_run.retries[1]
        assert t == at(1)
        fit = re.fullmatch(r"estimate does not fit the cloud: mean distance (\S+) mm > 6.0 mm",
                           reason)
        assert float(fit[1]) > 6.0

    def test_a_failed_solve_is_a_failed_attempt_and_the_object_stays_held(self, rejected_run):
        assert rejected_run.failure_reason == f"pose selection failed: {SOLVE_FAILURE}"
        assert rejected_run.history[-1] == (at(2), "ABORTED")
        assert rejected_run.held_by == "first"


class TestPush:
    def test_a_push_out_of_the_first_hand_ends_the_run_before_the_approach(self) -> None:
        """30 N upward for 0.1 s while the robot looks at the object: it
        leaves the first hand, the supervisor notices after lost_grace and aborts; the
        second hand never closed, so nothing was released."""
        scenario = load_scenario()
        scenario.faults = [FaultConfig("push", 1.2, 0.1, 30.0, direction=[0.0, 0.0, 1.0])]
        result = run_handover(scenario, max_time=2.0)
        assert result.failure_reason == "object lost from the first hand"
        stages = [name for _, name in result.history]
        assert stages == ["FIRST_GRASP", "GAZE", "ABORTED"]
        assert 1.2 + 0.3 < result.history[-1][0] < 1.2 + 0.1 + 0.3 + 0.1  # lost_grace
        assert result.held_by == ""
        assert outcome(result.success, result.held_by, stages) == "fell"


class TestOutcome:
    @pytest.mark.parametrize(("success", "held_by", "stages", "expected"), [
        (True, "second", ["SECOND_GRASP", "RELEASE", "RETRACT", "CHECK", "DONE"], "recovered"),
        (False, "first", ["PERCEIVE", "ABORTED"], "aborted_holding"),
        (False, "second", ["SECOND_GRASP", "RELEASE", "RETRACT", "CHECK"], "aborted_holding"),
        (False, "", ["GAZE", "ABORTED"], "fell"),
        (False, "", ["RELEASE", "RETRACT", "CHECK", "ABORTED"], "fell"),
        (False, "", ["SECOND_GRASP", "RELEASE", "ABORTED"], "dropped_by_release"),
        (False, "", ["SECOND_GRASP", "RELEASE"], "dropped_by_release"),
    ])
    def test_outcomes(self, success: bool, held_by: str, stages: list, expected: str) -> None:
        assert outcome(success, held_by, stages) == expected


def fake_fault_trial(spec: TrialSpec, settings: CampaignSettings) -> dict:
    """A stand-in for a fault trial: the push knocks the object out of the first hand, the
    camera faults are retried and recovered from; the push's row also carries a sensor alarm."""
    if spec.fault == "push":
        return {"success": False, "failure_reason": "object lost from the first hand",
                "held_by": "", "stages": "FIRST_GRASP GAZE PERCEIVE APPROACH ABORTED",
                "retries": "", "alarms": "1.50 s first hand's fingertip 0 sensor frozen"}
    return {"success": True, "failure_reason": "", "held_by": "second",
            "stages": "FIRST_GRASP GAZE PERCEIVE GAZE PERCEIVE APPROACH SECOND_GRASP RELEASE "
                      "RETRACT CHECK DONE",
            "retries": "2.00 s camera frame black", "alarms": ""}


class TestFaultCampaign:
    def test_each_condition_meets_each_fault_on_the_same_seed(self) -> None:
        specs = trial_specs(["sugar_box", "little_cup"], ["lateral"], ["a"], 2, "on",
                            faults=parse_faults("push,camera_black"))
        assert [(s.object, s.trial, s.fault) for s in specs[:4]] == [
            ("sugar_box", 0, "push"), ("sugar_box", 0, "camera_black"),
            ("little_cup", 0, "push"), ("little_cup", 0, "camera_black")]
        assert specs[0].seed == specs[1].seed != specs[2].seed
        assert specs[0].key == ("sugar_box", "lateral", "a", "on", "0", "push")

    def test_fault_kinds_are_parsed(self) -> None:
        assert parse_faults("all") == list(FAULT_PRESETS)
        assert parse_faults(" push, push ,camera_empty") == ["push", "camera_empty"]
        with pytest.raises(UserInputError, match="--faults 'meteor': name kinds among"):
            parse_faults("meteor")
        for preset in FAULT_PRESETS.values():
            preset.validate()

    def test_results_have_an_outcome_column_and_resume(self, tmp_path) -> None:
        specs = trial_specs(["sugar_box"], ["lateral"], ["a"], 1, "on",
                            faults=["push", "camera_black"])
        run_campaign(specs, tmp_path, trial_fn=fake_fault_trial, progress=False)
        with (tmp_path / RESULTS).open() as stream:
            assert tuple(next(csv.reader(stream))) == FAULT_COLUMNS
        rows = {row["fault"]: row for row in read_results(tmp_path)}
        assert (rows["push"]["outcome"], rows["push"]["cause"]) == ("fell", "slippery surface")
        assert rows["camera_black"]["outcome"] == "recovered"
        assert rows["camera_black"]["retries"] == "2.00 s camera frame black"
        summary = run_campaign(specs, tmp_path, trial_fn=fake_fault_trial, progress=False)
        assert (summary.ran, summary.skipped) == (0, 2)
        tables = write_report(tmp_path, read_results(tmp_path)).read_text()
        assert "2 trials, 0 dropped because the first hand opened" in tables
        assert "| push | 1 | 0 | 0 | 1 | 0 | 0 | 0 | 1 |" in tables
        assert "| camera_black | 1 | 1 | 0 | 0 | 0 | 0 | 1 | 0 |" in tables
        assert "| Sugar box | 2 | 1 | 0 | 1 | 0 | 0 | 1 | 1 |" in tables

    def test_a_bad_fault_kind_exits_2_with_one_line(self, tmp_path, capsys) -> None:
        assert main(["experiments", "--faults", "meteor", "--out", str(tmp_path)]) == 2
        error = capsys.readouterr().err.strip()
        assert "--faults 'meteor': name kinds among tactile_dropout" in error
        assert "\n" not in error
