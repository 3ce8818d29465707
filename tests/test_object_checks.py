"""Object files are checked before anything is simulated: wrong units, open meshes, objects the
hand cannot pinch or lift; each a one-line error (exit 2 at the CLI), never a traceback."""

import logging

import pytest
import trimesh

from handover_drake.cli import main
from handover_drake.errors import UserInputError
from handover_drake.grasp.controllers import GRAVITY
from handover_drake.grasp.wiring import MAX_FIRST_GRIP, check_holdable
from handover_drake.objects import load_object
from handover_drake.station.hands import HandConfig, pinch_aperture


def object_file(folder, mesh: trimesh.Trimesh, extra: str = "", mass: float = 0.2,
                suffix: str = "stl"):
    mesh.export(folder / f"thing.{suffix}")
    path = folder / "thing.yaml"
    path.write_text(f"name: thing\nmesh: thing.{suffix}\nmass: {mass}\n{extra}")
    return path


BOX = trimesh.creation.box([0.04, 0.06, 0.1])


@pytest.mark.parametrize(("scale", "message"), [
    ("1000", r"is 100 m across \(mesh_scale 1000\), larger than 1 m; set mesh_scale: 1$"),
    ("0.01", r"is 0.001 m across \(mesh_scale 0.01\), smaller than 0.005 m; set mesh_scale: 1$"),
])
def test_wrong_units(tmp_path, scale, message):
    with pytest.raises(UserInputError, match=message):
        load_object(object_file(tmp_path, BOX, f"mesh_scale: {scale}\n"))


def test_mesh_exported_in_millimetres(tmp_path):
    mm = BOX.copy()
    mm.apply_scale(1000.0)
    with pytest.raises(UserInputError, match="is 100 m across .*set mesh_scale: 0.001$"):
        load_object(object_file(tmp_path, mm))
    huge = BOX.copy()
    huge.apply_scale(1e6)
    with pytest.raises(UserInputError, match="is 1e.05 m across .*; give the mesh in metres$"):
        load_object(object_file(tmp_path, huge))


def test_hole_filled_with_a_warning(tmp_path, caplog):
    holey = BOX.copy()
    holey.update_faces([i for i in range(len(holey.faces)) if i != 0])
    assert not holey.is_watertight
    with caplog.at_level(logging.WARNING):
        model = load_object(object_file(tmp_path, holey, suffix="obj"))
    assert model.mesh.is_watertight
    assert model.mesh.volume == pytest.approx(0.04 * 0.06 * 0.1, rel=1e-9)
    assert [r.getMessage() for r in caplog.records] == [
        f"warning: {tmp_path / 'thing.yaml'}: the mesh thing.obj had holes (3 open edges); "
        "filled them"]


def test_open_surface_refused(tmp_path):
    sheet = trimesh.Trimesh([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0.05, 0.05, 0]],
                            [[0, 1, 2], [1, 3, 2]])
    with pytest.raises(UserInputError, match=r"not closed \(4 open edges\) and its holes cannot"):
        load_object(object_file(tmp_path, sheet, suffix="obj"))


def test_hand_limits():
    hand = HandConfig()
    assert pinch_aperture(hand) == pytest.approx(hand.finger_base_f - hand.thumb_base_f)
    assert pinch_aperture(hand) == pytest.approx(0.08)
    # m g / (2 mu) <= MAX_FIRST_GRIP: 2.446 kg at mu 0.8.
    assert 2.0 * 0.8 * MAX_FIRST_GRIP / GRAVITY == pytest.approx(2.446, abs=1e-3)


@pytest.mark.parametrize(("mesh", "mass", "friction", "message"), [
    (BOX, 5.0, 0.8, r"mass 5 kg with friction 0.8 needs more grip than the hand's 15 N; "
                    r"give at most 2.45 kg"),
    (BOX, 2.0, 0.5, r"give at most 1.53 kg"),
    (trimesh.creation.box([0.09, 0.06, 0.1]), 0.2, 0.8,
     r"0.090 m wide along its x axis, the hand pinches at most 0.080 m"),
])
def test_beyond_the_hand_refused(tmp_path, mesh, mass, friction, message):
    model = load_object(object_file(tmp_path, mesh, f"friction: {friction}\n", mass))
    with pytest.raises(UserInputError, match=message):
        check_holdable(model, HandConfig())


def test_within_the_hand_accepted(tmp_path):
    check_holdable(load_object(object_file(tmp_path, BOX, mass=2.4)), HandConfig())
    for name in ("sugar_box", "chips_can", "mustard_bottle", "little_cup",
                 "chocolate_pudding_box"):
        check_holdable(load_object(name), HandConfig())


@pytest.mark.parametrize("command", [
    ["select-pose"], ["run", "--max-time", "0.01"], ["hold"], ["sim"], ["cloud"],
    ["diagram"], ["experiments", "--trials", "1"],
])
def test_cli_refuses_a_5_kg_object_before_simulating(tmp_path, capsys, command):
    path = object_file(tmp_path, BOX, mass=5.0)
    option = "--objects" if command[0] == "experiments" else "--object"
    extra = ["--out", str(tmp_path / "out")] if command[0] == "experiments" else []
    assert main([*command, option, str(path), *extra]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1
    assert "needs more grip than the hand's 15 N" in captured.err
