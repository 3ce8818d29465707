"""The whole handover in simulation (paper Fig. 1): both directions, the CLI, the Diagram."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator

from handover_drake.grasp.wiring import automatic_grip_strength, set_grasp_start
from handover_drake.handover.pipeline import build_handover, camera_origin, run_handover
from handover_drake.handover.system import plan_from
from handover_drake.localization.model import MeshDistanceModel
from handover_drake.objects import load_object
from handover_drake.perception.results import CloudResult
from handover_drake.pose_selection.engine import PoseSelectionEngine
from handover_drake.scenario import load_scenario
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.hands import HandConfig, HandDirections
from handover_drake.station.placement import object_pose_in_hand

REPO = Path(__file__).resolve().parent.parent
STAGES = [
    "FIRST_GRASP", "GAZE", "PERCEIVE", "APPROACH", "SECOND_GRASP",
    "RELEASE", "RETRACT", "CHECK", "DONE",
]
RUN_STEP = 0.1
"""run_handover advances the simulation this long (s) between checks of the supervisor."""
SLACK = 0.05
"""A timed stage may overrun its duration by a few supervisor updates (s)."""


def assert_clocks(result: dict) -> None:
    """The stages tile the simulated time; the real-time factor is simulated over wall."""
    stages = {name.lower() for _, name in result["history"]}
    assert sum(result["stage_seconds"][name] for name in stages) == pytest.approx(
        result["simulated_seconds"], abs=1e-9)
    assert result["real_time_factor"] == pytest.approx(
        result["simulated_seconds"] / result["wall_seconds"], rel=1e-12)


def assert_stage_timings(result: dict, config) -> None:
    """A handover without retries: each stage as long as the supervisor's config makes it."""
    seconds = result["stage_seconds"]
    assert seconds["gaze"] == pytest.approx(2 * config.gaze_duration, abs=SLACK)
    assert seconds["approach"] == pytest.approx(
        config.approach_duration + config.final_duration + config.arrive_settle, abs=SLACK)
    assert seconds["release"] == pytest.approx(config.release_duration, abs=SLACK)
    assert seconds["retract"] == pytest.approx(config.retreat_duration, abs=SLACK)
    assert seconds["check"] == pytest.approx(config.check_duration, abs=SLACK)
    assert config.settle <= seconds["first_grasp"] < config.first_grasp_timeout
    assert config.stable_duration <= seconds["second_grasp"] < config.second_grasp_timeout
    assert seconds["perceive"] < SLACK  # one supervisor update pulls the whole perception
    assert seconds["done"] <= RUN_STEP + 1e-9
    # Each perception step took wall time, all of it within the run's.
    walls = [seconds[f"{name}_wall"] for name in ("perception", "localization", "pose_selection")]
    assert min(walls) > 0.0
    assert sum(walls) < result["wall_seconds"]


class TestDiagram:
    def test_every_stage_is_a_named_system(self) -> None:
        diagram = build_handover(load_scenario()).diagram
        names = {system.get_name() for system in diagram.GetSystems()}
        for name in (
            "station", "left_hand.tactile", "left_hand.stabilizer", "right_hand.tactile",
            "right_hand.stabilizer", "perception.acquisition", "perception.hand_registration",
            "perception.cloud_filter",
            "localizer", "pose_selector", "supervisor",
        ):
            assert name in names

    def test_the_supervisor_reads_its_inputs_only_on_its_updates(self) -> None:
        """No output of the supervisor is direct feedthrough of an input: the plant's contact
        results, computed from the current state and inputs, reach its desired state only
        through its periodic update, which keeps the diagram free of algebraic loops."""
        diagram = build_handover(load_scenario()).diagram
        supervisor = next(s for s in diagram.GetSystems() if s.get_name() == "supervisor")
        assert supervisor.num_input_ports() > 0 and supervisor.num_output_ports() > 0
        assert not any(
            supervisor.HasDirectFeedthrough(i, o)
            for i in range(supervisor.num_input_ports())
            for o in range(supervisor.num_output_ports()))

    def test_the_second_hand_holds_alpha_on_fingertip_pinches_only(self) -> None:
        """The supervisor's plan says whether the selected candidate is a fingertip pinch,
        and its port tells the second hand's stabilizer."""
        for name, fingertip in (("sugar_box", False), ("little_cup", True)):
            model = load_object(name)
            selection = PoseSelectionEngine(model, "left").select(
                object_pose_in_hand(model, HandConfig(), "left", "lateral"),
                HOME_ARM["first"], HOME_ARM["second"])
            assert selection.candidates[selection.selected].fingertip is fingertip
            plan = plan_from(selection, np.zeros(20), np.arange(6, 13), np.arange(13, 20))
            assert plan.second_holds_alpha is fingertip
        setup = build_handover(load_scenario())
        stabilizer = setup.controllers["right"].stabilizer
        assert setup.diagram.connection_map()[
            (stabilizer, stabilizer.GetInputPort("hold_alpha").get_index())
        ] == (setup.supervisor, setup.supervisor.GetOutputPort("second_hold_alpha").get_index())

    def test_the_localizer_keeps_the_object_in_front_of_the_first_palm(self) -> None:
        scenario = load_scenario(first_hand="right")
        space = build_handover(scenario).localizer.free_space
        n = HandDirections.of("right").n
        face = scenario.hand.palm_half_extents[2]
        np.testing.assert_allclose(
            space.signed_distance(np.array([(face + 0.002) * n, (face - 0.005) * n])),
            [0.002, -0.005], atol=1e-12,
        )
        scenario.localization.free_space = False
        assert build_handover(scenario).localizer.free_space is None

    def test_tactile_contacts_reach_the_localizer_when_asked(self) -> None:
        scenario = load_scenario()
        setup = build_handover(scenario)
        names = {system.get_name() for system in setup.diagram.GetSystems()}
        assert "first_hand_contacts" not in names
        scenario.localization.tactile = True
        setup = build_handover(scenario)
        simulator = Simulator(setup.diagram)
        context = simulator.get_mutable_context()
        set_grasp_start(setup.station, setup.station.plant.GetMyMutableContextFromRoot(context),
                        jitter=0.0)
        simulator.AdvanceTo(1.0)  # the first hand has closed on the box
        localizer_context = setup.localizer.GetMyContextFromRoot(context)
        contacts = setup.localizer.GetInputPort("contacts").Eval(localizer_context)
        assert contacts.shape == (3, 3)
        # In H1, on the box where it truly is.
        station_context = setup.station_system.GetMyContextFromRoot(context)
        X_WH1 = setup.station_system.GetOutputPort("left_hand.X_WH").Eval(station_context)
        X_WO = setup.station_system.GetOutputPort("object.X_WO").Eval(station_context)
        p_O = (X_WO.inverse() @ X_WH1).multiply(contacts.T).T
        model = MeshDistanceModel(setup.station.object_model.mesh)
        assert np.all(model.distances(p_O) < 1e-3)


class TestLocalizerViewpoint:
    """The localizer is given the camera's origin in the frame of the cloud it localizes."""

    def test_the_rays_from_the_viewpoint_are_the_cameras(self) -> None:
        setup = build_handover(load_scenario())
        context = setup.diagram.CreateDefaultContext()
        set_grasp_start(setup.station, setup.station.plant.GetMyMutableContextFromRoot(context),
                        jitter=0.0)
        localizer_context = setup.localizer.GetMyContextFromRoot(context)
        viewpoint = setup.localizer.GetInputPort("viewpoint").Eval(localizer_context)
        points = setup.localizer.GetInputPort("cloud").Eval(localizer_context)
        station_context = setup.station_system.GetMyContextFromRoot(context)

        def port(name):
            return setup.station_system.GetOutputPort(name).Eval(station_context)

        cloud = setup.supervisor.GetInputPort("filtered_cloud").Eval(
            setup.supervisor.GetMyContextFromRoot(context))
        assert cloud.ok and cloud.frame == "H1" and len(points) == len(cloud) > 100
        assert np.linalg.norm(cloud.hand_shift) > 0.0
        # The camera believed by perception (its calibration), seen from the first hand.
        X_H1C = port("left_hand.X_WH").inverse() @ port("camera.X_WC")
        np.testing.assert_allclose(viewpoint, X_H1C.translation() + cloud.hand_shift,
                                   atol=1e-12)
        # Each point lies along its own pixel's ray from the viewpoint.
        points_C = port("camera.point_cloud").xyzs().T[cloud.indices]
        np.testing.assert_allclose((points - viewpoint) @ X_H1C.rotation().matrix(), points_C,
                                   atol=1e-6)

    def test_a_cloud_in_the_camera_frame_is_seen_from_its_origin(self) -> None:
        X_WC = RigidTransform(RollPitchYaw(0.1, 0.2, 0.3), [0.1, 0.2, 0.3])
        X_WH1 = RigidTransform(RollPitchYaw(-0.3, 0.0, 0.5), [0.4, -0.1, 0.2])
        shift = np.array([0.001, -0.002, 0.0005])
        in_C = CloudResult(ok=True, frame="C", points=np.ones((4, 3)), hand_shift=shift)
        np.testing.assert_array_equal(camera_origin(in_C, X_WC, X_WH1), shift)
        in_H1 = CloudResult(ok=True, frame="H1", points=np.ones((4, 3)))
        np.testing.assert_allclose(camera_origin(in_H1, X_WC, X_WH1),
                                   (X_WH1.inverse() @ X_WC).translation(), atol=1e-15)


class TestSugarBoxHandover:
    def test_left_to_right_from_the_cli_with_a_replay(
        self, tmp_path: Path, browser, strict_loads
    ) -> None:
        html = tmp_path / "handover.html"
        result = subprocess.run(
            [sys.executable, "-m", "handover_drake.cli", "run", "--seed", "0", "--json",
             "--record", str(html)],
            capture_output=True, text=True, cwd=REPO,
        )
        assert result.returncode == 0, result.stderr
        payload = strict_loads(result.stdout)
        assert payload["success"] is True
        assert payload["failure_reason"] == ""
        assert payload["localization_error"] < 0.005
        assert payload["selected_candidate"] >= 0
        assert [name for _, name in payload["history"]] == STAGES
        assert payload["retries"] == []
        assert_clocks(payload)
        assert_stage_timings(payload, load_scenario().supervisor)
        # The replay renders in Chromium, with the blue kept cloud / selected candidate.
        image = browser.rendered_scene(html, tmp_path / "handover.png")
        assert browser.distinct_colours(image) > 200
        blue = (image[:, :, 2] > 0.6) & (image[:, :, 0] < 0.3) & (image[:, :, 1] < 0.3)
        assert blue.sum() > 20

    def test_right_to_left(self) -> None:
        result = run_handover(load_scenario(first_hand="right", seed=0))
        assert result.success, result.failure_reason
        assert [name for _, name in result.history][-5:] == STAGES[-5:]
        assert result.localization_error < 0.005
        assert_clocks(result.as_dict())


class TestUserObjectHandover:
    def test_an_object_given_only_by_its_yaml_is_handed_over(self, tmp_path, user_object):
        """A box from an STL and a YAML (no candidate file, no localizer model on disk):
        the second hand's candidates are synthesized from the mesh (the default for an
        object YAML file), the localizer's model derived from it."""
        result = run_handover(load_scenario(object=str(user_object), seed=0))
        assert result.success, result.failure_reason
        assert result.object == "tea_box"
        assert result.localization_error < 0.005
        assert not list((tmp_path / "cache" / "candidates").glob("tea_box-*.right.yaml"))


class TestFingertipPinchHandover:
    def test_chocolate_box_pinched_at_its_end_is_held_by_its_moment(self):
        """The second hand pinches the box's end, 5 cm from its centre of mass: its grip
        strength comes from the weight's moment about the pinch axis, and it holds."""
        result = run_handover(load_scenario(object="chocolate_pudding_box", seed=0))
        assert result.success, result.failure_reason
        weight_only = automatic_grip_strength(load_object("chocolate_pudding_box"), "second")
        assert result.second_grip_strength > 2.0 * weight_only
