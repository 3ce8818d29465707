"""Acquisition and hand filtering on the simulated station, scored with the label image."""

import dataclasses
import functools
import subprocess
import sys

import numpy as np
import pytest

from handover_drake.apps.cloud import CloudRun, run_cloud
from handover_drake.objects import registered_objects
from handover_drake.perception.cloud_filter import filter_cloud
from handover_drake.perception.color import saturation
from handover_drake.perception.filters import coarse_box_filter
from handover_drake.perception.scores import object_scores
from handover_drake.scenario import load_scenario

OBJECTS = registered_objects()


@functools.cache
def kinematic_run(name: str) -> CloudRun:
    scenario = load_scenario(object=name)
    scenario.perception.cloud_filter.method = "kinematic"
    return run_cloud(scenario)


def in_coarse_box(run: CloudRun):
    box = load_scenario().perception.cloud_filter.coarse.box(run.first_hand)
    return run.raw.subset(coarse_box_filter(run.raw.points, box))


class TestScores:
    def test_counts_and_ratios(self):
        labels = np.array([[7, 7, 1], [7, 2, 7]])  # a 2x3 label image; the object is 7
        scores = object_scores(np.array([0, 2, 3]), np.array([0, 1, 2, 3, 5]), labels, 7)
        assert (scores.kept, scores.object_kept, scores.object_reference) == (3, 2, 4)
        assert scores.precision == 2 / 3 and scores.recall == 0.5

    def test_nothing_kept_is_nan(self):
        scores = object_scores(np.zeros(0, int), np.zeros(0, int), np.zeros(4), 7)
        assert np.isnan(scores.precision) and np.isnan(scores.recall)


class TestKinematicFilterOnStation:
    @pytest.mark.parametrize("name", OBJECTS)
    def test_every_hand_point_is_removed(self, name: str):
        run = kinematic_run(name)
        assert run.filtered.ok, run.filtered.reason
        inside = in_coarse_box(run)
        robot = run.labels[inside.indices] != run.object_label
        assert robot.sum() > 1000  # the hand and forearm are in the box
        assert not np.isin(inside.indices[robot], run.filtered.indices).any()
        assert run.scores.precision == 1.0
        assert run.scores.recall > 0.97

    def test_counts_follow_the_stages(self):
        run = kinematic_run("sugar_box")
        counts = run.filtered.counts
        assert counts["blob"] == counts["input"] == len(run.raw)
        assert counts["coarse"] == run.coarse and counts["hand"] == len(run.filtered)
        # The coarse box drops the forearm, the hand filter the hand.
        assert counts["hand"] < counts["coarse"] < counts["input"]
        # The scores' reference: the object's points among the registered cloud's in the box.
        box = load_scenario().perception.cloud_filter.coarse.box(run.first_hand)
        inside = run.registered.indices[coarse_box_filter(run.registered.points, box)]
        assert len(inside) == run.coarse
        assert run.scores.object_reference == np.count_nonzero(
            run.labels[inside] == run.object_label)
        assert run.scores.object_kept == np.count_nonzero(
            run.labels[run.filtered.indices] == run.object_label)
        assert run.scores.recall == run.scores.object_kept / run.scores.object_reference


class TestColorFilterOnStation:
    @pytest.mark.parametrize("name", ["sugar_box", "chips_can"])
    def test_grey_bands_are_lost_by_color_kept_by_kinematic(self, name: str):
        run = kinematic_run(name)
        config = dataclasses.replace(load_scenario().perception.cloud_filter, method="color")
        color = filter_cloud(run.raw, config, run.first_hand)
        assert color.ok, color.reason
        inside = in_coarse_box(run)
        grey = (run.labels[inside.indices] == run.object_label) & (
            saturation(inside.colors) <= config.saturation.mu
        )
        assert grey.sum() > 300
        assert np.isin(inside.indices[grey], color.indices).mean() < 0.5
        assert np.isin(inside.indices[grey], run.filtered.indices).mean() > 0.98


class TestCloudCli:
    def run(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "handover_drake.cli", "cloud", *args],
            capture_output=True,
            text=True,
            check=False,
        )

    def test_json_and_ply_files(self, tmp_path, strict_loads):
        import open3d as o3d

        out = tmp_path / "cup.ply"
        done = self.run(
            "--object", "little_cup", "--filter", "kinematic", "--out", str(out), "--json"
        )
        assert done.returncode == 0, done.stderr
        payload = strict_loads(done.stdout)
        assert payload["method"] == "kinematic" and payload["ok"]
        assert payload["scores"]["precision"] == 1.0
        assert payload["files"] == {"filtered": str(out), "raw": str(tmp_path / "cup.raw.ply")}
        filtered = o3d.io.read_point_cloud(str(out))
        raw = o3d.io.read_point_cloud(str(tmp_path / "cup.raw.ply"))
        assert len(filtered.points) == payload["counts"]["filtered"]
        assert len(raw.points) == payload["counts"]["raw"] and raw.has_colors()

    def test_bad_out_exits_2(self, tmp_path):
        done = self.run("--out", str(tmp_path / "cloud.pcd"))
        assert done.returncode == 2
        assert done.stderr.strip().endswith("the clouds are PLY; give a .ply path")
