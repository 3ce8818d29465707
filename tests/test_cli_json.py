"""Every `--json` output is strict JSON (null for what a run does not define), on success and on
failure; bad input prints one line on stderr, nothing on stdout, and exits with 2."""

import dataclasses
import json
import math

import numpy as np
import pytest

from handover_drake.apps.hold import HoldResult
from handover_drake.cli import main
from handover_drake.cli._common import strict_json
from handover_drake.objects import load_object
from handover_drake.perception.scores import object_scores


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_bad_input(capsys, *argv: str) -> None:
    code, out, err = run_cli(capsys, *argv)
    assert (code, out) == (2, "")
    assert len(err.strip().splitlines()) == 1


def test_strict_json_nulls_non_finite_and_converts_numpy(strict_loads):
    payload = {"a": math.nan, "b": [1.5, math.inf, -math.inf], "c": np.float64("nan"),
               "d": np.array([[1.0, np.nan]]), "e": (np.int64(3), True, None, "x")}
    assert strict_json(payload) == {"a": None, "b": [1.5, None, None], "c": None,
                                    "d": [[1.0, None]], "e": [3, True, None, "x"]}
    assert strict_loads(json.dumps(strict_json(payload), allow_nan=False))["b"] == [1.5, None, None]
    with pytest.raises(ValueError, match="NaN is not JSON"):
        strict_loads(json.dumps(payload["a"]))


def test_nothing_kept_scores_are_null():
    scores = object_scores(np.array([], int), np.array([0, 1]), np.array([5, 5]), 5)
    assert math.isnan(scores.precision)
    assert strict_json(dataclasses.asdict(scores)) == {
        "kept": 0, "object_kept": 0, "object_reference": 2, "precision": None, "recall": 0.0}


@pytest.fixture(scope="module")
def box_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("json")
    mesh = load_object("sugar_box").mesh
    mesh.export(folder / "box.obj")
    np.save(folder / "cloud.npy", mesh.sample(300, seed=1))
    return folder


def test_localize(capsys, box_files, strict_loads):
    code, out, _ = run_cli(capsys, "localize", "--mesh", str(box_files / "box.obj"), "--cloud",
                           str(box_files / "cloud.npy"), "--particles", "8", "--json")
    assert code == 0
    assert np.asarray(strict_loads(out)["pose"]).shape == (4, 4)
    assert_bad_input(capsys, "localize", "--mesh", str(box_files / "box.obj"), "--cloud",
                     str(box_files / "none.npy"), "--json")


def test_select_pose_nothing_feasible(capsys, tmp_path, strict_loads):
    pose = tmp_path / "far.json"
    pose.write_text('{"xyz": [0.0, 0.0, 2.0], "rpy": [0, 0, 0]}')
    code, out, _ = run_cli(capsys, "select-pose", "--object", "sugar_box", "--object-pose",
                           str(pose), "--json")
    data = strict_loads(out)
    assert (code, data["selected"]) == (1, -1)
    assert data["waypoint_position_error"] is None
    assert data["waypoint_orientation_error"] is None
    assert not any(c["feasible"] for c in data["candidates"])
    assert_bad_input(capsys, "select-pose", "--object", "teapot", "--json")


def test_sim_and_run(capsys, strict_loads):
    code, out, _ = run_cli(capsys, "sim", "--duration", "0.02", "--json")
    assert code == 0
    assert strict_loads(out)["fell"] is False
    code, out, _ = run_cli(capsys, "run", "--max-time", "0.02", "--json")
    data = strict_loads(out)
    assert (code, data["success"], data["localization_error"]) == (1, False, None)
    assert data["failure_reason"].startswith("not finished after 0.02 s")
    assert_bad_input(capsys, "sim", "--duration", "0", "--json")
    assert_bad_input(capsys, "run", "--max-time", "0", "--json")
    assert_bad_input(capsys, "cloud", "--out", "x.txt", "--json")


def hold_result(status: str) -> HoldResult:
    """A HoldResult as hold_object returns it: alpha_o and alpha_target NaN until the
    stabilization starts."""
    return HoldResult(
        object="sugar_box", first_hand="left", motion="handover", stabilization=True,
        status=status, displacement_mm=0.4, rotation_deg=0.1, fell=status == "fell",
        grip_strength_target=6.2, final_grip_strength=6.1, duration=4.0, wall_seconds=9.0,
        series={"t": [0.0, 0.01], "alpha_o": [math.nan, 0.2], "alpha_target": [math.nan, 0.1]},
    )


@pytest.mark.parametrize(("status", "expected"), [("held", 0), ("fell", 1)])
def test_hold_summary_and_series(capsys, monkeypatch, tmp_path, status, expected, strict_loads):
    monkeypatch.setattr("handover_drake.apps.hold.hold_object",
                        lambda *args, **kwargs: hold_result(status))
    plot = str(tmp_path / "hold.png")
    code, out, _ = run_cli(capsys, "hold", "--plot", plot, "--json")
    summary = strict_loads(out)
    assert (code, summary["status"]) == (expected, status)
    assert "series" not in summary
    code, out, _ = run_cli(capsys, "hold", "--plot", plot, "--json", "--series")
    assert strict_loads(out)["series"]["alpha_o"] == [None, 0.2]
    assert_bad_input(capsys, "hold", "--plot", "x.svg", "--json")
