"""`handover localize`: output, file formats, bad inputs (one-line error, exit code 2)."""

import time

import numpy as np
import open3d as o3d
import pytest

from handover_drake.cli import main
from handover_drake.cli.localize import load_mesh
from handover_drake.localization.config import MupfConfig
from handover_drake.localization.model import MeshDistanceModel, surface_samples
from handover_drake.localization.mupf import MemoryUnscentedParticleFilter
from handover_drake.localization.views import random_pose, render_view
from handover_drake.objects import load_object


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("localize")
    obj = load_object("sugar_box")
    rng = np.random.default_rng(2)
    X_CO = random_pose(rng)
    cloud = render_view(obj.mesh, X_CO, rng)
    for suffix in ("obj", "ply", "stl", "off"):
        obj.mesh.export(folder / f"box.{suffix}")
    np.save(folder / "cloud.npy", cloud)
    with_nan = cloud.copy()
    with_nan[[3, 7, 11]] = [np.nan, np.inf, -np.inf]
    np.save(folder / "nan.npy", with_nan)
    o3d.io.write_point_cloud(
        str(folder / "cloud.pcd"), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud))
    )
    (folder / "text.obj").write_text("this is not a mesh\n")
    return folder, obj, X_CO


def localize(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["localize", *args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


class TestJsonOutput:
    def test_pose_seconds_likelihood(self, capsys, files, strict_loads):
        folder, obj, X_CO = files
        start = time.perf_counter()
        code, out, _ = localize(
            capsys,
            "--mesh",
            str(folder / "box.obj"),
            "--cloud",
            str(folder / "cloud.npy"),
            "--json",
        )
        elapsed = time.perf_counter() - start
        assert code == 0
        result = strict_loads(out)
        pose = np.array(result["pose"])
        assert pose.shape == (4, 4)
        np.testing.assert_array_equal(pose[3], [0, 0, 0, 1])
        assert 0.0 < result["seconds"] <= elapsed  # the filter's time, within the command's
        # The filter's own estimate of the same files with the default seed 0.
        mupf = MemoryUnscentedParticleFilter(MeshDistanceModel(load_mesh(folder / "box.obj")))
        estimate = mupf.localize(np.load(folder / "cloud.npy"), np.random.default_rng(0))
        np.testing.assert_array_equal(pose, estimate.X_CO)
        assert result["log_likelihood"] == estimate.log_likelihood
        assert result["mean_distance"] == estimate.mean_distance
        # At the true pose the points lie off the surface by the view's noise (1.5 mm per
        # axis): its mean absolute normal component, 1.5 mm * sqrt(2 / pi).
        assert result["mean_distance"] == pytest.approx(0.0015 * np.sqrt(2 / np.pi), rel=0.15)
        assert result["dropped_points"] == 0
        np.testing.assert_allclose(pose[:3, 3], X_CO[:3, 3], atol=0.003)
        R = X_CO[:3, :3].T @ pose[:3, :3]
        traces = np.einsum("kij,ij->k", obj.symmetry_rotations(), R)
        assert traces.max() > 1 + 2 * np.cos(np.radians(3))

    def test_seed_reproducible_and_particles(self, capsys, files, strict_loads):
        folder = files[0]
        args = ["--mesh", str(folder / "box.stl"), "--cloud", str(folder / "cloud.pcd"), "--json"]
        runs = [strict_loads(localize(capsys, *args, "--seed", "4", "--particles", "40")[1])]
        runs.append(strict_loads(localize(capsys, *args, "--seed", "4", "--particles", "40")[1]))
        assert runs[0]["pose"] == runs[1]["pose"]
        assert runs[0]["particles"] == 40 and runs[0]["seed"] == 4

    def test_held_by_keeps_the_estimate_in_front_of_the_palm(
        self, capsys, tmp_path, held_bottle, strict_loads
    ):
        scene = held_bottle(bias=0.006)
        scene.obj.mesh.export(tmp_path / "bottle.obj")
        np.save(tmp_path / "cloud.npy", scene.cloud_H1)
        args = ["--mesh", str(tmp_path / "bottle.obj"), "--cloud", str(tmp_path / "cloud.npy")]
        samples = surface_samples(scene.obj.mesh)
        plain = strict_loads(localize(capsys, *args, "--json")[1])
        held = strict_loads(localize(capsys, *args, "--held-by", "left", "--json")[1])
        assert plain["held_by"] is None and held["held_by"] == "left"
        assert scene.penetration(np.array(plain["pose"]), samples) > 0.004
        assert scene.penetration(np.array(held["pose"]), samples) < 0.0005

    def test_viewpoint_is_the_filters(self, capsys, files, strict_loads):
        folder, obj, _ = files
        args = ["--mesh", str(folder / "box.obj"), "--cloud", str(folder / "cloud.npy"),
                "--particles", "20", "--json"]
        plain = strict_loads(localize(capsys, *args)[1])
        seen = strict_loads(localize(capsys, *args, "--viewpoint", "0", "-0.0", "0")[1])
        assert plain["viewpoint"] is None and seen["viewpoint"] == [0.0, 0.0, 0.0]
        config = MupfConfig(num_particles=20)
        estimate = MemoryUnscentedParticleFilter(MeshDistanceModel(obj.mesh), config).localize(
            np.load(folder / "cloud.npy"), np.random.default_rng(0), viewpoint_C=np.zeros(3))
        np.testing.assert_array_equal(seen["pose"], estimate.X_CO)

    def test_nan_points_dropped_and_counted(self, capsys, files, strict_loads):
        folder = files[0]
        code, out, err = localize(
            capsys, "--mesh", str(folder / "box.off"), "--cloud", str(folder / "nan.npy"), "--json"
        )
        assert code == 0
        assert strict_loads(out)["dropped_points"] == 3
        assert "dropped 3 non-finite cloud points" in err

    def test_text_output(self, capsys, files):
        folder = files[0]
        code, out, _ = localize(
            capsys, "--mesh", str(folder / "box.ply"), "--cloud", str(folder / "cloud.npy")
        )
        assert code == 0
        assert out.startswith("X_CO (mesh frame in cloud frame):")


class TestBadInput:
    def check(self, capsys, args: list[str], message: str) -> None:
        code, out, err = localize(capsys, *args)
        assert code == 2
        assert out == ""
        assert err.count("\n") == 1
        assert err.startswith("handover localize: error: ")
        assert message in err

    def test_missing_mesh(self, capsys, files):
        folder = files[0]
        args = ["--mesh", str(folder / "nope.obj"), "--cloud", str(folder / "cloud.npy")]
        self.check(capsys, args, "does not exist")

    def test_missing_cloud(self, capsys, files):
        folder = files[0]
        args = ["--mesh", str(folder / "box.obj"), "--cloud", str(folder / "nope.npy")]
        self.check(capsys, args, "does not exist")

    @pytest.mark.parametrize("mesh", ["cloud.npy", "text.obj"])
    def test_not_a_mesh(self, capsys, files, mesh):
        folder = files[0]
        args = ["--mesh", str(folder / mesh), "--cloud", str(folder / "cloud.npy")]
        self.check(capsys, args, "not a")

    def test_too_few_finite_points(self, capsys, files, tmp_path):
        points = np.full((15, 3), np.nan)
        points[:9] = np.random.default_rng(0).uniform(size=(9, 3))
        np.save(tmp_path / "few.npy", points)
        args = ["--mesh", str(files[0] / "box.obj"), "--cloud", str(tmp_path / "few.npy")]
        self.check(capsys, args, "9 finite points (6 NaN/inf dropped); need at least 10")

    def test_wrong_shape(self, capsys, files, tmp_path):
        np.save(tmp_path / "flat.npy", np.zeros((20, 2)))
        args = ["--mesh", str(files[0] / "box.obj"), "--cloud", str(tmp_path / "flat.npy")]
        self.check(capsys, args, "N x 3")

    def test_unknown_cloud_format(self, capsys, files, tmp_path):
        (tmp_path / "cloud.txt").write_text("1 2 3\n")
        args = ["--mesh", str(files[0] / "box.obj"), "--cloud", str(tmp_path / "cloud.txt")]
        self.check(capsys, args, "give .npy, .ply or .pcd")

    @pytest.mark.parametrize(
        ("values", "message"),
        [
            (["0", "0"], "--viewpoint takes three numbers X Y Z, got 2: 0 0"),
            (["0", "0", "0", "1"], "--viewpoint takes three numbers X Y Z, got 4"),
            (["0", "zero", "0"], "--viewpoint takes three numbers X Y Z, got 0 zero 0"),
            (["0", "nan", "0"], "--viewpoint must be finite, got 0 nan 0"),
        ],
        ids=["two", "four", "word", "NaN"],
    )
    def test_bad_viewpoint(self, capsys, files, values, message):
        folder = files[0]
        args = ["--mesh", str(folder / "box.obj"), "--cloud", str(folder / "cloud.npy"),
                "--json", "--viewpoint", *values]
        self.check(capsys, args, message)

    def test_viewpoint_amid_the_cloud(self, capsys, files):
        folder = files[0]
        centre = np.load(folder / "cloud.npy").mean(axis=0)
        args = ["--mesh", str(folder / "box.obj"), "--cloud", str(folder / "cloud.npy"),
                "--viewpoint", *[str(v) for v in centre]]
        self.check(capsys, args, "the viewpoint must see every cloud point on one side")

    def test_bad_particles(self, capsys, files):
        folder = files[0]
        args = ["--mesh", str(folder / "box.obj"), "--cloud", str(folder / "cloud.npy")]
        self.check(capsys, [*args, "--particles", "0"], "--particles must be at least 1")
