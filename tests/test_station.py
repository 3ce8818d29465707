"""The simulated station: build, camera, held object, scenario errors, CLI."""

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Role
from pydrake.math import RigidTransform

from handover_drake.errors import UserInputError
from handover_drake.objects import registered_objects
from handover_drake.scenario import load_scenario
from handover_drake.station.builder import build_station
from handover_drake.station.hands import FINGERS, HandConfig, HandDirections, behind_palm
from handover_drake.station.icub import (
    ICUB_MODEL,
    SIDES,
    controlled_joints,
    hand_frame,
    icub_urdf,
    urdf_pose,
)
from handover_drake.station.noise import draw_noise
from handover_drake.station.sim import simulate_station

REPO = Path(__file__).resolve().parent.parent


class TestBuild:
    @pytest.mark.parametrize("first_hand", SIDES)
    @pytest.mark.parametrize("name", registered_objects())
    def test_every_object_and_hand(self, name: str, first_hand: str) -> None:
        station = build_station(load_scenario(object=name, first_hand=first_hand))
        context = station.diagram.CreateDefaultContext()
        X_WH = station.diagram.GetOutputPort(f"{first_hand}_hand.X_WH").Eval(context)
        X_WO = station.diagram.GetOutputPort("object.X_WO").Eval(context)
        # The object starts in front of the first hand's palm, within a hand's reach.
        assert np.linalg.norm(X_WO.translation() - X_WH.translation()) < 0.15
        assert station.diagram.GetInputPort("icub.desired_state").size() == 2 * len(
            controlled_joints()
        )
        assert station.diagram.GetInputPort(f"{first_hand}_hand.finger_effort").size() == 3

    def test_exported_ports(self) -> None:
        diagram = build_station(load_scenario()).diagram
        outputs = {diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())}
        for port in (
            "icub.state",
            "left_hand.state",
            "right_hand.X_WH",
            "object.X_WO",
            "contact_results",
            "camera.rgb_image",
            "camera.depth_image",
            "camera.label_image",
            "camera.point_cloud",
            "camera.X_WC",
        ):
            assert port in outputs


class TestStartAtRest:
    """With encoder offsets the joints start where their servos hold the home command, and the
    object sits in that true hand: the reading is the command, and nothing moves at the
    start."""

    def test_joints_object_and_reading(self) -> None:
        scenario = load_scenario("handover_drake/experiments/icub.scenario.yaml", seed=7)
        station = build_station(scenario)
        offsets = draw_noise(scenario.noise, scenario.seed, controlled_joints()).encoder_offsets
        assert np.abs(offsets).max() > 0.01
        context = station.diagram.CreateDefaultContext()
        plant_context = station.plant.GetMyContextFromRoot(context)
        n = len(controlled_joints())
        command = station.home_desired_state[:n]
        true = [station.plant.GetJointByName(name).get_angle(plant_context)
                for name in controlled_joints()]
        np.testing.assert_allclose(true, command - offsets, rtol=0, atol=1e-12)
        reading = station.diagram.GetOutputPort("icub.state").Eval(context)
        starts = list(station.plant.GetPositionsFromArray(
            station.icub, np.arange(station.plant.num_positions(), dtype=float)))
        local = [starts.index(station.plant.GetJointByName(name, station.icub).position_start())
                 for name in controlled_joints()]
        np.testing.assert_allclose(reading[local], command, rtol=0, atol=1e-12)
        X_WH = station.diagram.GetOutputPort(f"{scenario.first_hand}_hand.X_WH").Eval(context)
        X_WO = station.diagram.GetOutputPort("object.X_WO").Eval(context)
        assert (X_WH.inverse() @ X_WO).IsNearlyEqualTo(station.X_H1O_start, 1e-12)


class TestIcubModel:
    def test_only_the_hand_frames_are_bare_links(self) -> None:
        robot = ET.parse(icub_urdf()).getroot()
        parents = {joint.find("parent").get("link") for joint in robot.findall("joint")}
        bare = {
            link.get("name") for link in robot.findall("link")
            if link.get("name") not in parents
            and all(link.find(tag) is None for tag in ("inertial", "visual", "collision"))
        }
        assert bare == {hand_frame(side) for side in SIDES}

    def test_plant_size(self) -> None:
        station = build_station(load_scenario())
        assert len(station.plant.GetBodyIndices(station.icub)) == 25
        assert station.plant.num_positions() == 39

    def test_the_legs_are_part_of_the_welded_root(self) -> None:
        """The leg links are gone and their visuals hang from the root link at the poses the
        original model's chains of (fixed) leg joints gave them."""
        import icub_models

        original = ET.parse(icub_models.get_model_file(ICUB_MODEL)).getroot()
        parent_joint = {j.find("child").get("link"): j for j in original.findall("joint")}

        def X_root(link: str) -> RigidTransform:
            X = RigidTransform()
            while link != "root_link":
                joint = parent_joint[link]
                X = urdf_pose(joint) @ X
                link = joint.find("parent").get("link")
            return X

        legs = {link.get("name"): link for link in original.findall("link")
                if any(word in link.get("name") for word in ("hip", "leg", "ankle", "foot"))
                and link.find("visual") is not None}
        expected = {
            Path(v.find("geometry/mesh").get("filename")).stem:
                (X_root(name) @ urdf_pose(v)).GetAsMatrix4()
            for name, link in legs.items() for v in link.findall("visual")}
        robot = ET.parse(icub_urdf()).getroot()
        assert not {link.get("name") for link in robot.findall("link")} & set(legs)
        root = robot.find("link[@name='root_link']")
        merged = {Path(v.find("geometry/mesh").get("filename")).stem: urdf_pose(v).GetAsMatrix4()
                  for v in root.findall("visual")}
        assert len(expected) == 16 and set(expected) <= set(merged)
        for stem, X in expected.items():
            np.testing.assert_allclose(merged[stem], X, atol=1e-8)


class TestBehindPalm:
    @pytest.mark.parametrize("side", SIDES)
    def test_the_space_behind_the_palm_face(self, side: str) -> None:
        hand = HandConfig()
        n, f = HandDirections.of(side).n, HandDirections.of(side).f
        face = hand.palm_half_extents[2]
        space = behind_palm(hand, side, reach=0.2)
        points = np.array([
            (face + 0.003) * n,  # 3 mm in front of the palm
            (face - 0.005) * n,  # 5 mm into the palm
            (face - 0.005) * n + (hand.palm_half_extents[0] + 0.002) * f,  # beside the palm
            (face - 0.25) * n,  # farther behind than the reach
        ])
        np.testing.assert_allclose(
            space.signed_distance(points), [0.003, -0.005, 0.002, 0.05], atol=1e-12
        )

    def test_reach_must_be_positive(self) -> None:
        with pytest.raises(ValueError, match="reach = 0.0 m"):
            behind_palm(HandConfig(), "left", reach=0.0)


class TestCamera:
    def test_depth_image_sees_the_hand_and_object(self) -> None:
        station = build_station(load_scenario())
        diagram = station.diagram
        context = diagram.CreateDefaultContext()
        depth = diagram.GetOutputPort("camera.depth_image").Eval(context).data[:, :, 0]
        labels = diagram.GetOutputPort("camera.label_image").Eval(context).data[:, :, 0]
        assert depth.shape == (240, 320)
        X_WC = diagram.GetOutputPort("camera.X_WC").Eval(context)
        X_WH = diagram.GetOutputPort("left_hand.X_WH").Eval(context)
        p_C = X_WC.inverse() @ X_WH.translation()
        u = int(257.0 * p_C[0] / p_C[2] + 159.5)
        v = int(257.0 * p_C[1] / p_C[2] + 119.5)
        window = depth[max(v - 20, 0) : v + 20, max(u - 20, 0) : u + 20]
        assert np.isfinite(window).sum() > 100
        object_pixels = int((labels == station.object_body_index).sum())
        assert object_pixels > 2000

    def test_renders_in_its_own_scene_graph(self) -> None:
        station = build_station(load_scenario())
        render = station.diagram.GetSubsystemByName("camera.scene_graph")
        assert station.scene_graph.RendererCount() == 0
        assert render.RendererCount() == 1
        assert render.model_inspector().NumGeometriesWithRole(Role.kPerception) == (
            station.scene_graph.model_inspector().NumGeometriesWithRole(Role.kPerception))

    def test_the_picture_follows_the_arm(self) -> None:
        station = build_station(load_scenario())
        diagram, plant = station.diagram, station.plant
        context = diagram.CreateDefaultContext()

        def object_pixel_centre() -> np.ndarray:
            labels = diagram.GetOutputPort("camera.label_image").Eval(context).data[:, :, 0]
            return np.argwhere(labels == station.object_body_index).mean(axis=0)

        before = object_pixel_centre()
        plant_context = plant.GetMyMutableContextFromRoot(context)
        joint = plant.GetJointByName("l_shoulder_yaw")
        joint.set_angle(plant_context, joint.get_angle(plant_context) + 0.1)
        body = plant.GetBodyByName(station.object_model.name, station.object_instance)
        X_WO = plant.EvalBodyPoseInWorld(plant_context, body)
        X_WH = diagram.GetOutputPort("left_hand.X_WH").Eval(context)
        # Carry the object with the hand, as the grasp would: the whole blob moves.
        X_WO_carried = X_WH @ station.X_H1O_start
        plant.SetFreeBodyPose(plant_context, body, X_WO_carried)
        assert np.linalg.norm(X_WO.translation() - X_WO_carried.translation()) > 0.01
        assert np.linalg.norm(object_pixel_centre() - before) > 5.0

    def test_depth_noise_is_seeded(self) -> None:
        def depth(seed: int) -> np.ndarray:
            scenario = load_scenario(seed=seed)
            scenario.noise.depth_std = 0.002
            diagram = build_station(scenario).diagram
            context = diagram.CreateDefaultContext()
            return np.array(diagram.GetOutputPort("camera.depth_image").Eval(context).data)

        first, again, other = depth(1), depth(1), depth(2)
        finite = np.isfinite(first)
        np.testing.assert_array_equal(first[finite], again[finite])
        assert np.abs(first[finite] - other[finite]).mean() > 5e-4


class TestHeldObject:
    @pytest.mark.parametrize("name", ["sugar_box", "little_cup"])
    def test_every_fingertip_presses_the_object(self, name: str) -> None:
        result = simulate_station(load_scenario(object=name), duration=0.5)
        assert not result.fell
        assert set(result.fingertip_forces) == set(FINGERS)
        assert all(force > 0.5 for force in result.fingertip_forces.values()), result


class TestContactResults:
    def test_read_from_the_current_state(self) -> None:
        """The plant computes its contact results when read, from the state it is in: before
        any step the three fingertips already press the object (sampled results would be
        empty until the first step)."""
        scenario = load_scenario()
        station = build_station(scenario)
        assert not station.plant.has_sampled_output_ports()
        diagram, context = station.diagram, station.diagram.CreateDefaultContext()
        diagram.GetInputPort("icub.desired_state").FixValue(context, station.home_desired_state)
        for side in station.hands:
            diagram.GetInputPort(f"{side}_hand.finger_effort").FixValue(context, np.zeros(3))
            diagram.GetInputPort(f"{side}_hand.distal_targets").FixValue(
                context, np.full(3, scenario.distal_angle))
        contacts = diagram.GetOutputPort("contact_results").Eval(context)
        plant, inspector = station.plant, station.scene_graph.model_inspector()
        tips = {int(plant.GetBodyByName(f"l_{finger}_distal").index()) for finger in FINGERS}
        touching = set()
        for i in range(contacts.num_hydroelastic_contacts()):
            surface = contacts.hydroelastic_contact_info(i).contact_surface()
            bodies = {int(plant.GetBodyFromFrameId(inspector.GetFrameId(g)).index())
                      for g in (surface.id_M(), surface.id_N())}
            assert station.object_body_index in bodies
            touching |= bodies & tips
        assert contacts.num_hydroelastic_contacts() == 3
        assert contacts.num_point_pair_contacts() == 0
        assert touching == tips


class TestScenarioErrors:
    def test_unknown_object_lists_choices(self) -> None:
        with pytest.raises(UserInputError, match="unknown object 'teapot'; choose one of chips"):
            load_scenario(object="teapot")

    def test_unknown_hand(self) -> None:
        with pytest.raises(UserInputError, match="first_hand 'middle' is not valid; choose one of"):
            load_scenario(first_hand="middle")

    def test_unknown_key(self, tmp_path: Path) -> None:
        path = tmp_path / "bad.scenario.yaml"
        path.write_text("object: sugar_box\ncolour: red\n")
        with pytest.raises(UserInputError, match=r"\['colour'\] were unknown .*valid top-level"):
            load_scenario(path)

    def test_bad_value(self, tmp_path: Path) -> None:
        path = tmp_path / "bad.scenario.yaml"
        path.write_text("grasp: sideways\n")
        with pytest.raises(UserInputError, match="grasp 'sideways' is not valid"):
            load_scenario(path)

    def test_missing_file(self, tmp_path: Path) -> None:
        with pytest.raises(UserInputError, match="does not exist"):
            load_scenario(tmp_path / "none.yaml")


class TestCli:
    def run(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "handover_drake.cli", *args],
            capture_output=True,
            text=True,
            cwd=REPO,
        )

    def test_sim_json(self, strict_loads) -> None:
        result = self.run("sim", "--object", "chips_can", "--duration", "0.3", "--json")
        assert result.returncode == 0, result.stderr
        payload = strict_loads(result.stdout)
        assert payload["object"] == "chips_can"
        assert payload["fell"] is False
        assert payload["duration"] == 0.3
        assert payload["real_time_factor"] == pytest.approx(
            payload["duration"] / payload["wall_seconds"], rel=1e-12)
        # Held: every fingertip presses (4 to 9 N here).
        assert set(payload["fingertip_forces"]) == set(FINGERS)
        assert min(payload["fingertip_forces"].values()) > 0.5

    def test_sim_unknown_object_exits_2(self) -> None:
        result = self.run("sim", "--object", "teapot", "--duration", "0.1")
        assert result.returncode == 2
        assert result.stderr.strip().splitlines() == [
            "handover sim: error: unknown object 'teapot'; choose one of chips_can, "
            "chocolate_pudding_box, little_cup, mustard_bottle, sugar_box or give an object .yaml"
        ]

    def test_sim_bad_duration_exits_2(self) -> None:
        result = self.run("sim", "--duration", "-1")
        assert result.returncode == 2
        assert "--duration must be positive" in result.stderr

    def test_diagram_svg(self, tmp_path: Path) -> None:
        out = tmp_path / "station.svg"
        result = self.run("diagram", "--out", str(out))
        assert result.returncode == 0, result.stderr
        assert "<svg" in out.read_text()
        assert "head_camera" in out.read_text()
