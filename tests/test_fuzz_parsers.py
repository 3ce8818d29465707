"""Property-based tests of every input parser (hypothesis): object YAML, scenario YAML, cloud
files (.npy, .ply, .pcd), pose JSON and candidate files. Each generated input either loads or
raises a one-line UserInputError (exit 2 at the CLI): never another exception, never a hang."""

import contextlib
import io
import json
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from handover_drake.cli import main
from handover_drake.cli.localize import load_points
from handover_drake.cli.select_pose import _read_pose
from handover_drake.errors import UserInputError
from handover_drake.objects import load_object
from handover_drake.pose_selection.candidates import load_candidates
from handover_drake.scenario import SCENARIOS_DIR, load_scenario

FUZZ = settings(max_examples=40, deadline=timedelta(seconds=30), database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

SCALARS = (st.none() | st.booleans() | st.integers(-10**9, 10**9) | st.floats()
           | st.text(max_size=12))
VALUES = st.recursive(
    SCALARS, lambda inner: st.lists(inner, max_size=4)
    | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=8)
"""Any YAML-representable value: numbers (nan and inf too), strings, lists, mappings."""
# The deadline is a hang detector: on a shared 2-core machine a parse can take seconds.


def one_line_error(call) -> None:
    """Run call(); a UserInputError must be one line (any other exception fails the test)."""
    try:
        call()
    except UserInputError as error:
        assert "\n" not in str(error), str(error)
        assert str(error).strip()


def dump(value) -> str:
    return yaml.safe_dump(value, allow_unicode=True)


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """Meshes an object file may name: closed, with a hole, an open sheet, millimetres, text."""
    path = tmp_path_factory.mktemp("fuzz")
    box = trimesh.creation.box([0.04, 0.06, 0.1])
    box.export(path / "box.stl")
    holey = box.copy()
    holey.update_faces(np.arange(1, len(box.faces)))
    holey.export(path / "holey.obj")
    trimesh.Trimesh([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0]], [[0, 1, 2]]).export(
        path / "sheet.obj")
    (path / "garbage.obj").write_text("v 1 2\nf 1 2 3 4 5\nnot a mesh\n")
    (path / "empty.ply").write_bytes(b"")
    return path


MESHES = st.sampled_from(["box.stl", "holey.obj", "sheet.obj", "garbage.obj", "empty.ply",
                          "missing.obj", "", "box.stl/"])
NUMBERS = st.floats() | st.integers(-5, 5) | st.sampled_from([0.001, 1000.0, 0.2, 5.0])
OBJECT_FIELDS = {
    "name": st.sampled_from(["thing", "", "a b", "../up"]) | st.text(max_size=8),
    "mesh": MESHES,
    "mass": NUMBERS,
    "mesh_scale": NUMBERS,
    "friction": NUMBERS,
    "rgba": st.lists(NUMBERS, max_size=5),
    "symmetry": st.fixed_dictionaries({}, optional={
        "axis": st.sampled_from(["x", "y", "z", "w"]), "order": st.integers(-2, 8),
        "flip": st.booleans(), "continuous": st.booleans() | st.text(max_size=3)}),
    "color_bands": st.lists(st.fixed_dictionaries({}, optional={
        "axis": st.sampled_from(["x", "z", "q"]), "lower": NUMBERS, "upper": NUMBERS,
        "rgba": st.lists(NUMBERS, max_size=5)}), max_size=3),
}
VALID_OBJECT = {"name": "thing", "mesh": "box.stl", "mass": 0.2}
OBJECT_YAML = (
    st.fixed_dictionaries(
        {key: st.just(value) | OBJECT_FIELDS[key] for key, value in VALID_OBJECT.items()},
        optional={k: v for k, v in OBJECT_FIELDS.items() if k not in VALID_OBJECT}).map(dump)
    | st.dictionaries(st.sampled_from(list(OBJECT_FIELDS)) | st.text(max_size=6), VALUES,
                      max_size=5).map(dump)
    | st.text(max_size=80)
)


@FUZZ
@given(text=OBJECT_YAML)
def test_object_yaml(folder, text):
    path = folder / "thing.yaml"
    path.write_text(text)
    one_line_error(lambda: load_object(path))


SCENARIO_FIELDS = {
    "object": st.sampled_from(["sugar_box", "teapot", "thing.yaml", ""]) | st.text(max_size=6),
    "first_hand": st.sampled_from(["left", "right", "middle"]),
    "grasp": st.sampled_from(["lateral", "top", "sideways"]),
    "initial_pose": st.sampled_from(["a", "f", "z", ""]),
    "time_step": NUMBERS,
    "seed": NUMBERS,
    "stabilization": st.booleans() | NUMBERS,
    "squeeze_effort": NUMBERS,
    "contact_model": st.sampled_from(["point", "hydroelastic_with_fallback", "soft"]),
    "noise": st.dictionaries(st.sampled_from(["friction_variation", "mass_variation", "x"]),
                             NUMBERS, max_size=2),
    "perception": st.fixed_dictionaries({}, optional={"cloud_filter": st.fixed_dictionaries(
        {}, optional={"method": st.sampled_from(["color", "kinematic", "magic"])})}),
    "localization": st.dictionaries(st.sampled_from(["num_particles", "bogus"]), NUMBERS,
                                    max_size=1),
}
SCENARIO_YAML = (
    st.fixed_dictionaries({}, optional=SCENARIO_FIELDS).map(dump)
    | st.dictionaries(st.sampled_from(list(SCENARIO_FIELDS)) | st.text(max_size=6), VALUES,
                      max_size=4).map(dump)
    | st.text(max_size=80)
)


@FUZZ
@given(text=SCENARIO_YAML)
def test_scenario_yaml(folder, text):
    path = folder / "fuzz.scenario.yaml"
    path.write_text(text)
    one_line_error(lambda: load_scenario(path))


ARRAYS = hnp.arrays(
    st.sampled_from([np.float64, np.float32, np.int16, np.bool_, np.complex64, "U3"]),
    hnp.array_shapes(min_dims=0, max_dims=3, max_side=5))
PLY_HEADER = "ply\nformat ascii 1.0\nelement vertex {n}\nproperty float x\nproperty float y\n" \
             "property float z\nend_header\n"
PCD_HEADER = "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n" \
             "WIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA ascii\n"


def cloud_text(header: str):
    rows = st.lists(st.lists(st.floats(width=32) | st.text(max_size=3), min_size=0,
                             max_size=4).map(lambda r: " ".join(map(str, r))), max_size=6)
    return st.tuples(st.integers(-1, 8), rows).map(
        lambda nr: header.format(n=nr[0]) + "\n".join(nr[1]) + "\n")


@FUZZ
@given(array=ARRAYS)
def test_npy_cloud(folder, array):
    path = folder / "cloud.npy"
    np.save(path, array)
    one_line_error(lambda: load_points(path, "cloud"))


@FUZZ
@given(suffix=st.sampled_from([".npy", ".ply", ".pcd"]),
       data=st.binary(max_size=200) | st.text(max_size=200).map(str.encode))
def test_garbage_cloud(folder, suffix, data):
    path = folder / f"garbage{suffix}"
    path.write_bytes(data)
    one_line_error(lambda: load_points(path, "cloud"))


@FUZZ
@given(suffix=st.sampled_from([".ply", ".pcd"]), data=st.data())
def test_text_cloud(folder, suffix, data):
    text = data.draw(cloud_text(PLY_HEADER if suffix == ".ply" else PCD_HEADER))
    path = folder / f"text{suffix}"
    path.write_text(text)
    one_line_error(lambda: load_points(path, "cloud"))


POSES = (
    st.fixed_dictionaries({"xyz": st.lists(NUMBERS | st.text(max_size=2), max_size=4),
                           "rpy": st.lists(NUMBERS | st.none(), max_size=4)}).map(json.dumps)
    | VALUES.map(json.dumps)
    | st.text(max_size=40)
)


@FUZZ
@given(text=POSES)
def test_pose_json(folder, text):
    path = folder / "pose.json"
    path.write_text(text)
    one_line_error(lambda: _read_pose(path))


@pytest.fixture(scope="module")
def sugar_box():
    return load_object("sugar_box")


CANDIDATES = Path(__file__).resolve().parent.parent / "models/candidates/sugar_box.right.yaml"
VALID_CANDIDATES = yaml.safe_load(CANDIDATES.read_text())


def candidate_changes():
    """The committed candidate file with one part replaced by a generated value."""
    paths = st.sampled_from([("object",), ("second_hand",), ("config", "max_weight_moment"),
                             ("config",), ("positions",), ("candidates",),
                             ("candidates", 0, "xyz"), ("candidates", 1, "base"),
                             ("candidates", 2, "symmetry"), ("candidates", 0, "rpy", 1),
                             ("bogus",)])
    return st.tuples(paths, VALUES | NUMBERS)


@settings(FUZZ, max_examples=25)
@given(change=candidate_changes())
def test_candidate_file(folder, sugar_box, change):
    (*parents, last), value = change
    data = yaml.safe_load(CANDIDATES.read_text())
    node = data
    for key in parents:
        node = node[key]
    node[last] = value
    path = folder / "candidates.yaml"
    path.write_text(dump(data))
    one_line_error(lambda: load_candidates(sugar_box, "right", path))


@FUZZ
@given(text=st.text(max_size=120))
def test_candidate_file_text(folder, sugar_box, text):
    path = folder / "candidates.yaml"
    path.write_text(text)
    one_line_error(lambda: load_candidates(sugar_box, "right", path))


def run_main(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, err.getvalue()


@pytest.fixture(scope="module")
def cli_imported(tmp_path_factory) -> None:
    """The commands' modules imported once, outside the examples' deadline."""
    run_main(["experiments", "--out", str(tmp_path_factory.mktemp("cli")), "--report-only"])
    run_main(["localize", "--mesh", "none.stl", "--cloud", "none.npy"])


@settings(FUZZ, max_examples=10)
@given(object_text=OBJECT_YAML, scenario_text=SCENARIO_YAML, cloud=st.binary(max_size=100))
def test_cli_refuses_in_one_line(cli_imported, folder, tmp_path, object_text, scenario_text,
                                 cloud):
    """At the CLI, where nothing gets to run (report-only without results; a cloud of at most
    100 bytes has fewer than 10 points): exit 2 with one line on stderr."""
    (folder / "thing.yaml").write_text(object_text)
    (folder / "fuzz.scenario.yaml").write_text(scenario_text)
    (folder / "cli.npy").write_bytes(cloud)
    report = ["--out", str(tmp_path), "--report-only"]
    for argv in (["experiments", "--objects", str(folder / "thing.yaml"), *report],
                 ["experiments", "--scenario", str(folder / "fuzz.scenario.yaml"), *report],
                 ["localize", "--mesh", str(folder / "box.stl"), "--cloud",
                  str(folder / "cli.npy")]):
        code, err = run_main(argv)
        assert code == 2
        assert err.count("\n") == 1, err


def test_the_generators_valid_ends_load(folder, sugar_box):
    """The generators start from files that load (so the properties are not vacuous)."""
    (folder / "valid.yaml").write_text(dump(VALID_OBJECT))
    assert load_object(folder / "valid.yaml").spec.mass == 0.2
    assert load_scenario(SCENARIOS_DIR / "default.scenario.yaml").object == "sugar_box"
    assert len(load_candidates(sugar_box, "right", CANDIDATES).candidates) == 8
    assert VALID_CANDIDATES["object"] == "sugar_box"
