"""The whole handover in simulation (paper Fig. 1): both directions, the CLI, the Diagram."""

import subprocess
import sys
from pathlib import Path

import numpy as np
from browser import distinct_colours, rendered_scene
from jsonstrict import strict_loads
from pydrake.systems.analysis import Simulator
from test_pose_selection_user_object import user_object

from handover_drake.grasp.wiring import automatic_grip_strength, set_grasp_start
from handover_drake.handover.pipeline import build_handover, run_handover
from handover_drake.handover.system import plan_from
from handover_drake.localization.model import MeshDistanceModel
from handover_drake.objects import load_object
from handover_drake.pose_selection.system import PoseSelectionEngine
from handover_drake.scenario import load_scenario
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.hands import HandConfig, HandDirections
from handover_drake.station.placement import object_pose_in_hand

REPO = Path(__file__).resolve().parent.parent
STAGES = [
    "FIRST_GRASP", "GAZE", "PERCEIVE", "APPROACH", "SECOND_GRASP",
    "RELEASE", "RETRACT", "CHECK", "DONE",
]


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


class TestSugarBoxHandover:
    def test_left_to_right_from_the_cli_with_a_replay(self, tmp_path: Path) -> None:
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
        assert payload["real_time_factor"] > 0
        for stage in ("first_grasp", "perceive", "approach", "second_grasp", "check"):
            assert payload["stage_seconds"][stage] >= 0
        assert payload["history"][-1][1] == "DONE"
        # The replay renders in Chromium, with the blue kept cloud / selected candidate.
        image = rendered_scene(html, tmp_path / "handover.png")
        assert distinct_colours(image) > 200
        blue = (image[:, :, 2] > 0.6) & (image[:, :, 0] < 0.3) & (image[:, :, 1] < 0.3)
        assert blue.sum() > 20

    def test_right_to_left(self) -> None:
        result = run_handover(load_scenario(first_hand="right", seed=0))
        assert result.success, result.failure_reason
        assert [name for _, name in result.history][-5:] == STAGES[-5:]
        assert result.localization_error < 0.005


class TestUserObjectHandover:
    def test_an_object_given_only_by_its_yaml_is_handed_over(self, tmp_path, monkeypatch):
        """A box from an STL and a YAML (no candidate file, no localizer model on disk):
        candidates and the localizer's model are derived from the mesh."""
        monkeypatch.setenv("HANDOVER_DRAKE_CACHE", str(tmp_path / "cache"))
        result = run_handover(load_scenario(object=str(user_object(tmp_path)), seed=0))
        assert result.success, result.failure_reason
        assert result.object == "tea_box"
        assert result.localization_error < 0.005
        assert list((tmp_path / "cache" / "candidates").glob("tea_box-*.right.yaml"))


class TestFingertipPinchHandover:
    def test_chocolate_box_pinched_at_its_end_is_held_by_its_moment(self):
        """The second hand pinches the box's end, 5 cm from its centre of mass: its grip
        strength comes from the weight's moment about the pinch axis, and it holds."""
        result = run_handover(load_scenario(object="chocolate_pudding_box", seed=0))
        assert result.success, result.failure_reason
        weight_only = automatic_grip_strength(load_object("chocolate_pudding_box"), "second")
        assert result.second_grip_strength > 2.0 * weight_only
