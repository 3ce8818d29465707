"""Campaigns (Sec. 4, Tables 1-5): trial specs, CSV, resume, both backends, progress, report,
failure classifier, CLI; one real trial through the default trial function."""

import csv
import io
import os
import sys

import numpy as np
import pytest
import trimesh
from matplotlib.image import imread

from handover_drake.cli import main
from handover_drake.experiments.campaign import (
    COLUMNS,
    RESULTS,
    TRIALS_PER_WORKER,
    CampaignSettings,
    TrialSpec,
    handover_trial,
    read_results,
    run_campaign,
    trial_specs,
)
from handover_drake.experiments.classifier import (
    LOCALIZATION,
    NONE,
    OTHER,
    OVERLAP,
    SIMULATION,
    SLIPPERY,
    classify,
)
from handover_drake.experiments.report import tables_markdown, write_report
from handover_drake.scenario import SCENARIOS_DIR


def fake_trial(spec: TrialSpec, settings: CampaignSettings) -> dict:
    """Deterministic stand-in for a handover: fails without stabilization, on odd trials."""
    ok = spec.stabilization and spec.trial % 2 == 0
    return {
        "success": ok,
        "failure_reason": "" if ok else "dropped at release",
        "localization_error": 0.004,
        "selected_candidate": 3,
        "last_stage": "DONE" if ok else "ABORTED",
        "simulated_seconds": 12.5,
        "wall_seconds": 0.01,
        "real_time_factor": 1250.0,
        "localization_seconds": 0.25,
        "pose_selection_seconds": 0.125,
        "friction_scale": 1.0,
        "mass_scale": 1.0,
    }


def pid_trial(spec: TrialSpec, settings: CampaignSettings) -> dict:
    """Reports the worker process it ran in."""
    return {"success": True, "failure_reason": f"pid {os.getpid()}"}


def raising_trial(spec: TrialSpec, settings: CampaignSettings) -> dict:
    raise RuntimeError("no solver\nsecond line")


def sugar_specs(trials: int, stabilization: str = "on") -> list[TrialSpec]:
    return trial_specs(["sugar_box"], ["lateral"], ["a"], trials, stabilization)


def box_file(folder, extents: list[float]) -> str:
    """An object YAML file (0.2 kg) of a box mesh with these extents (m), as a user gives."""
    trimesh.creation.box(extents).export(folder / "box.stl")
    (folder / "box.yaml").write_text("name: box\nmesh: box.stl\nmass: 0.2\n")
    return str(folder / "box.yaml")


def campaign(tmp_path, specs, **kwargs):
    return run_campaign(specs, tmp_path, trial_fn=kwargs.pop("trial_fn", fake_trial),
                        progress=kwargs.pop("progress", False), **kwargs)


class TestTrialSpecs:
    def test_cross_product_trial_index_outermost(self):
        specs = trial_specs(["sugar_box", "little_cup"], None, ["a", "b"], 2, "both")
        assert len(specs) == 2 * (2 + 1) * 2 * 2
        assert [s.trial for s in specs] == [0] * 12 + [1] * 12
        assert [(s.object, s.grasp, s.initial_pose, s.stabilization) for s in specs[:4]] == [
            ("sugar_box", "lateral", "a", True), ("sugar_box", "lateral", "a", False),
            ("sugar_box", "lateral", "b", True), ("sugar_box", "lateral", "b", False),
        ]
        assert {(s.object, s.grasp) for s in specs} == {
            ("sugar_box", "lateral"), ("sugar_box", "top"), ("little_cup", "lateral")}

    def test_an_object_file_gets_grasp_auto_and_paper_objects_their_grasps(self, tmp_path):
        path = box_file(tmp_path, [0.04, 0.06, 0.1])
        specs = trial_specs([path, "chips_can"], None, ["a"], 1, "on")
        assert [(s.object, s.grasp) for s in specs] == [(path, "auto"), ("chips_can", "lateral")]

    def test_seeds_fixed_paired_and_distinct(self):
        on, off = sugar_specs(1, "both")
        assert on.seed == off.seed == 650359126
        assert TrialSpec("sugar_box", "lateral", "a", True, 0, base_seed=1).seed == 868264077
        assert len({s.seed for s in sugar_specs(50)}) == 50

    def test_bad_arguments(self):
        from handover_drake.errors import UserInputError

        with pytest.raises(UserInputError, match="--trials must be at least 1"):
            trial_specs(trials=0)
        with pytest.raises(UserInputError, match="--stabilization 'maybe'"):
            trial_specs(stabilization="maybe")


class TestProcessBackend:
    def test_two_trials_write_csv_and_tables(self, tmp_path):
        summary = campaign(tmp_path, sugar_specs(2), workers=2)
        assert (summary.ran, summary.skipped) == (2, 0)
        with (tmp_path / RESULTS).open() as stream:
            assert tuple(next(csv.reader(stream))) == COLUMNS
        rows = sorted(read_results(tmp_path), key=lambda r: r["trial"])
        assert [(r["trial"], r["success"], r["failure_reason"], r["cause"]) for r in rows] == [
            ("0", "1", "", NONE), ("1", "0", "dropped at release", SLIPPERY)]
        assert rows[0]["seed"] == "650359126"
        assert rows[0]["localization_error"] == "0.004"
        assert rows[0]["real_time_factor"] == "1250"
        tables = write_report(tmp_path, rows).read_text()
        assert "| Sugar box | lateral | 50 % (1/2; 9-91 %) | 90 % (9/10; 60-98 %) |" in tables
        assert "| Sugar box | lateral | - | 50 % (5/10; 24-76 %) |" in tables
        assert "| Sugar box | 0.12 ± 0.00 | 3.10 | 8 | 0.25 ± 0.00 |" in tables
        assert "| Sugar box | lateral | 1/2 | slippery surface 1 | uninformative point cloud |" \
            in tables
        assert "| Sugar box | (a) +0 deg | 50 % (1/2; 9-91 %) | 90 % (9/10; 60-98 %) |" in tables
        for name in ("success_rates.png", "initial_poses.png"):  # drawn plots, not blank
            image = imread(tmp_path / name)
            assert image.ndim == 3 and min(image.shape[:2]) >= 200
            assert len(np.unique(image.reshape(-1, image.shape[2]), axis=0)) > 10

    def test_same_seeds_same_results(self, tmp_path):
        campaign(tmp_path / "one", sugar_specs(2), workers=1)
        campaign(tmp_path / "two", sugar_specs(2), workers=2)

        def content(directory):
            rows = read_results(directory)
            return sorted(tuple(r[c] for c in COLUMNS) for r in rows)

        assert content(tmp_path / "one") == content(tmp_path / "two")

    def test_workers_are_replaced_after_their_share_of_trials(self, tmp_path):
        campaign(tmp_path, sugar_specs(2 * TRIALS_PER_WORKER + 1), workers=1, trial_fn=pid_trial)
        pids = [row["failure_reason"] for row in read_results(tmp_path)]
        assert len(pids) == 2 * TRIALS_PER_WORKER + 1
        assert sorted(pids.count(pid) for pid in set(pids)) == [1, TRIALS_PER_WORKER,
                                                               TRIALS_PER_WORKER]

    def test_a_raising_trial_is_recorded(self, tmp_path):
        campaign(tmp_path, sugar_specs(1), trial_fn=raising_trial)
        (row,) = read_results(tmp_path)
        assert row["success"] == "0"
        assert row["failure_reason"] == "trial raised RuntimeError: no solver second line"
        assert row["cause"] == OTHER


class TestResume:
    def test_finished_trials_are_skipped(self, tmp_path):
        campaign(tmp_path, sugar_specs(2))
        before = (tmp_path / RESULTS).read_text()
        summary = campaign(tmp_path, sugar_specs(3))
        assert (summary.ran, summary.skipped) == (1, 2)
        after = (tmp_path / RESULTS).read_text()
        assert after.startswith(before)
        assert sorted(r["trial"] for r in read_results(tmp_path)) == ["0", "1", "2"]
        assert (campaign(tmp_path, sugar_specs(3)).ran, len(read_results(tmp_path))) == (0, 3)

    def test_partial_last_line_is_rerun(self, tmp_path):
        campaign(tmp_path, sugar_specs(2))
        path = tmp_path / RESULTS
        lines = path.read_text().splitlines(keepends=True)
        path.write_text("".join(lines[:2]) + lines[2][:10])  # killed while writing trial 1
        assert len(read_results(tmp_path)) == 1
        summary = campaign(tmp_path, sugar_specs(2))
        assert (summary.ran, summary.skipped) == (1, 1)
        assert len(path.read_text().splitlines()) == 3
        assert sorted(r["trial"] for r in read_results(tmp_path)) == ["0", "1"]


class TestProgress:
    def test_bar_counts_skipped_and_new_trials(self, tmp_path):
        campaign(tmp_path, sugar_specs(1))
        stream = io.StringIO()
        campaign(tmp_path, sugar_specs(3), progress=stream)
        frames = stream.getvalue().split("\r")[1:]
        assert [f.split("]")[1].split(",")[0] for f in frames] == [
            " 1/3 trials", " 2/3 trials", " 3/3 trials"]
        assert "1 of 2 new succeeded" in frames[-1]
        assert stream.getvalue().endswith("\n")


class TestRayBackend:
    def test_two_trials_on_a_local_ray(self, tmp_path):
        ray = pytest.importorskip("ray")
        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
        ray.init(num_cpus=2, include_dashboard=False)
        try:
            summary = campaign(tmp_path, sugar_specs(2), backend="ray", workers=2)
            assert (summary.ran, summary.skipped) == (2, 0)
            rows = sorted(read_results(tmp_path), key=lambda r: r["trial"])
            assert [(r["trial"], r["success"], r["cause"]) for r in rows] == [
                ("0", "1", NONE), ("1", "0", SLIPPERY)]
            assert campaign(tmp_path, sugar_specs(2), backend="ray").skipped == 2
            tables = write_report(tmp_path, rows).read_text()
            assert "| Sugar box | lateral | 50 % (1/2; 9-91 %) | 90 % (9/10; 60-98 %) |" in tables
        finally:
            ray.shutdown()


class TestClassifier:
    RECORDED = [
        ("", None, NONE),
        ("simulation failed: SAP solver failed to converge", None, SIMULATION),
        ("acquisition failed: nearest blob has 812 points, fewer than min_blob_points = 1750; "
         "try another acquisition pose", None, LOCALIZATION),
        ("31 points left after the coarse (410) and color hand filters, fewer than "
         "min_points = 50", None, LOCALIZATION),
        ("12 finite cloud points, need at least 20", None, LOCALIZATION),
        ("low localization likelihood: mean distance 7.3 mm > 6.0 mm", 0.004, LOCALIZATION),
        ("no feasible candidate", 0.003, OVERLAP),
        ("second grasp not stable", 0.004, OVERLAP),
        ("second grasp not stable", 0.025, LOCALIZATION),
        ("object lost from the first hand", 0.0038448305672970948, SLIPPERY),
        ("first grasp not stable", None, SLIPPERY),
        ("dropped at release", 0.002, SLIPPERY),
        ("object fell from the second hand", 0.03, LOCALIZATION),
        ("object not in the second hand at the end", None, SLIPPERY),
        ("not finished after 30 s (stage SECOND_GRASP)", 0.002, OTHER),
    ]

    @pytest.mark.parametrize(("reason", "error", "cause"), RECORDED)
    def test_recorded_failures(self, reason, error, cause):
        assert classify(reason, error) == cause


class TestReport:
    def test_tables_of_both_settings(self):
        rows = [
            {"object": "little_cup", "grasp": "lateral", "initial_pose": "a",
             "stabilization": stab, "trial": str(i), "success": ok, "cause": cause,
             "pose_selection_seconds": "1.5", "localization_seconds": ""}
            for stab, i, ok, cause in [("on", 0, "1", NONE), ("on", 1, "0", OVERLAP),
                                       ("off", 0, "0", SLIPPERY), ("on", 2, "1", NONE)]
        ]
        tables = tables_markdown(rows)
        assert "4 trials, 2 succeeded." in tables
        assert "| Little cup | lateral | 0 % (0/1; 0-79 %) | 20 % (2/10; 6-51 %) |" in tables
        assert "| Little cup | lateral | 67 % (2/3; 21-94 %) | 50 % (5/10; 24-76 %) |" in tables
        assert "| Little cup | 1.50 ± 0.00 | 7.02 | 16 | - |" in tables
        assert "| Little cup | lateral | 1/3 | fingers overlapping 1 | fingers overlapping |" \
            in tables
        assert "| Chocolate box | (e) +25 deg | - | 100 % (10/10; 72-100 %) |" in tables


class TestCli:
    def test_report_only_rewrites_tables(self, tmp_path, capsys):
        campaign(tmp_path, sugar_specs(2))
        code = main(["experiments", "--objects", "sugar_box", "--out", str(tmp_path),
                     "--report-only"])
        assert code == 0
        assert capsys.readouterr().out == f"tables: {tmp_path / 'tables.md'}\n"
        assert "| Sugar box | lateral | 50 % (1/2; 9-91 %) | 90 % (9/10; 60-98 %) |" \
            in (tmp_path / "tables.md").read_text()

    def test_user_errors_exit_2(self, tmp_path, capsys):
        assert main(["experiments", "--out", str(tmp_path), "--report-only"]) == 2
        assert "has no trials; run a campaign first" in capsys.readouterr().err
        assert main(["experiments", "--address", "x:1", "--out", str(tmp_path)]) == 2
        assert "--address needs --backend ray" in capsys.readouterr().err
        assert main(["experiments", "--objects", "teapot", "--out", str(tmp_path)]) == 2
        assert "unknown object 'teapot'" in capsys.readouterr().err
        assert main(["experiments", "--max-time", "0", "--out", str(tmp_path)]) == 2
        assert "--max-time must be positive, got 0.0" in capsys.readouterr().err
        assert main(["run", "--max-time", "-1"]) == 2
        assert "--max-time must be positive, got -1.0" in capsys.readouterr().err


class TestUserObjects:
    def test_the_check_is_the_grasp_the_campaign_runs(self, tmp_path, capsys):
        # 10 cm across x_O: too wide for a named grasp, narrow enough across y_O for auto.
        path = box_file(tmp_path, [0.10, 0.05, 0.06])
        out = str(tmp_path / "out")
        assert main(["experiments", "--objects", path, "--grasps", "lateral", "--out", out,
                     "--report-only"]) == 2
        assert capsys.readouterr().err.endswith("or use --grasp auto\n")
        assert main(["experiments", "--objects", path, "--out", out, "--report-only"]) == 2
        assert capsys.readouterr().err.endswith("has no trials; run a campaign first\n")

    def test_grasp_auto_with_a_tilted_pose_exits_2_before_any_trial(self, tmp_path, capsys):
        path = box_file(tmp_path, [0.04, 0.06, 0.1])
        assert main(["experiments", "--objects", path, "--initial-poses", "b",
                     "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1
        assert "grasp auto takes a tilt-free initial pose (a or d)" in err
        assert not (tmp_path / "out" / RESULTS).exists()

    def test_a_trial_of_grasp_auto_starts_from_the_synthesized_grasp(self, tmp_path):
        # Unresolved, grasp auto has no in-hand pose and the station refuses to build.
        spec = TrialSpec(box_file(tmp_path, [0.04, 0.06, 0.1]), "auto", "a", True, 0)
        settings = CampaignSettings(scenario=str(SCENARIOS_DIR / "default.scenario.yaml"),
                                    max_time=0.1)
        result = handover_trial(spec, settings)
        assert result["simulated_seconds"] == pytest.approx(0.1)
        assert result["last_stage"] != "ABORTED"


class TestRealTrial:
    def test_sugar_box_handover(self):
        spec = TrialSpec("sugar_box", "lateral", "a", True, 0)
        settings = CampaignSettings(scenario=str(SCENARIOS_DIR / "default.scenario.yaml"))
        result = handover_trial(spec, settings)
        assert (result["success"], result["failure_reason"], result["last_stage"]) == (
            True, "", "DONE")
        assert (result["friction_scale"], result["mass_scale"]) == (1.0, 1.0)
        assert result["localization_error"] < 0.01
