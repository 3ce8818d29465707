"""Benchmark of the in-hand localization (issue 5): our MUPF against Open3D RANSAC(FPFH)+ICP.

For each object and run: a random pose 0.5 m ahead of a camera, a ray-cast partial view
with 1.5 mm noise (handover_drake.localization.views), then on the same cloud
- MUPF: our defaults (L = 100 points), with and without our final refinement, and
  (first --paper-runs runs) the paper's parameters (MupfConfig.paper());
- Open3D: voxel down-sampling, FPFH features, RANSAC on feature matches, point-to-plane ICP
  (model features computed once per object, outside the timing).
ADD-S is the mean distance of the model's surface samples at the estimated pose to the
surface at the true pose (zero for any symmetric equivalent). Second table: clouds that
show a single face (an object axis square to the camera), vision only versus vision plus
three fingertip contacts on the far side (tactile fusion).

Run: .venv/bin/python scripts/bench_localization.py [--runs 20] [--out out/bench_localization.md]
"""

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import open3d as o3d
from scipy.spatial.transform import Rotation

from handover_drake.localization.config import MupfConfig
from handover_drake.localization.model import MeshDistanceModel, surface_samples
from handover_drake.localization.mupf import AXIS_PERMUTATIONS, MemoryUnscentedParticleFilter
from handover_drake.localization.views import add_s, far_side_contacts, random_pose, render_view
from handover_drake.objects import load_object, registered_objects

VOXEL = 0.005


class Open3DBaseline:
    """What a user would try first: RANSAC on FPFH matches, then point-to-plane ICP."""

    def __init__(self, mesh) -> None:
        self.model = self._features(np.asarray(mesh.sample(5000, seed=0)))

    @staticmethod
    def _features(points: np.ndarray):
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        cloud = cloud.voxel_down_sample(VOXEL)
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * VOXEL, max_nn=30))
        fpfh = o3d.pipelines.registration.compute_fpfh_feature(
            cloud, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * VOXEL, max_nn=100)
        )
        return cloud, fpfh

    def localize(self, points: np.ndarray) -> np.ndarray:
        registration = o3d.pipelines.registration
        source, source_fpfh = self.model
        target, target_fpfh = self._features(points)
        ransac = registration.registration_ransac_based_on_feature_matching(
            source,
            target,
            source_fpfh,
            target_fpfh,
            True,
            1.5 * VOXEL,
            registration.TransformationEstimationPointToPoint(False),
            3,
            [
                registration.CorrespondenceCheckerBasedOnEdgeLength(0.9),
                registration.CorrespondenceCheckerBasedOnDistance(1.5 * VOXEL),
            ],
            registration.RANSACConvergenceCriteria(100000, 0.999),
        )
        icp = registration.registration_icp(
            source,
            target,
            VOXEL,
            ransac.transformation,
            registration.TransformationEstimationPointToPlane(),
        )
        return np.asarray(icp.transformation)


def single_face_pose(rng: np.random.Generator) -> np.ndarray:
    """A random object axis square to the camera (a random signed axis permutation, a spin
    about the view axis), tilted by up to 3 degrees."""
    X_CO = random_pose(rng, spread=0.02)
    spin = Rotation.from_rotvec([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
    tilt = Rotation.from_rotvec(np.radians(3.0) * rng.uniform(-1, 1, 3) / np.sqrt(3))
    permutation = AXIS_PERMUTATIONS[rng.integers(len(AXIS_PERMUTATIONS))]
    X_CO[:3, :3] = (tilt * spin).as_matrix() @ permutation
    return X_CO


def rate(values: list[float], bound: float) -> str:
    return f"{100 * np.mean(np.asarray(values) < bound):.0f} %"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20, help="random poses per object")
    parser.add_argument("--face-runs", type=int, default=10, help="single-face views per object")
    parser.add_argument(
        "--paper-runs", type=int, default=3, help="runs per object with the paper's parameters"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/bench_localization.md"))
    args = parser.parse_args()
    o3d.utility.random.seed(args.seed)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    methods = ["MUPF (ours)", "MUPF, no refinement", "MUPF, paper parameters", "Open3D RANSAC+ICP"]
    rows, totals = [], {m: {"t": [], "e": [], "d": []} for m in methods}
    face_rows, face_totals = [], {"vision": ([], []), "vision + contacts": ([], [])}
    for name in registered_objects():
        obj = load_object(name)
        model = MeshDistanceModel(obj.mesh)
        samples = surface_samples(obj.mesh)
        ours = MemoryUnscentedParticleFilter(model)
        plain = MemoryUnscentedParticleFilter(
            model, dataclasses.replace(MupfConfig(), refine_candidates=0)
        )
        paper = MemoryUnscentedParticleFilter(model, MupfConfig.paper())
        baseline = Open3DBaseline(obj.mesh)
        estimators = {
            methods[0]: lambda c, s, f=ours: f.localize(c, np.random.default_rng(s)).X_CO,
            methods[1]: lambda c, s, f=plain: f.localize(c, np.random.default_rng(s)).X_CO,
            methods[2]: lambda c, s, f=paper: f.localize(c, np.random.default_rng(s)).X_CO,
            methods[3]: lambda c, s, b=baseline: b.localize(c),
        }
        stats = {m: {"t": [], "c": [], "e": []} for m in methods}
        for run in range(args.runs):
            rng = np.random.default_rng([args.seed, run, len(name)])
            X_true = random_pose(rng)
            cloud = render_view(obj.mesh, X_true, rng)
            for method, estimate in estimators.items():
                if method == methods[2] and run >= args.paper_runs:
                    continue
                start, cpu = time.perf_counter(), time.process_time()
                X_est = estimate(cloud, run)
                stats[method]["t"].append(time.perf_counter() - start)
                stats[method]["c"].append(time.process_time() - cpu)
                stats[method]["e"].append(add_s(model, samples, X_est, X_true))
        for method in methods:
            s = stats[method]
            totals[method]["t"] += s["t"]
            totals[method]["e"] += s["e"]
            totals[method]["d"] += list(np.asarray(s["e"]) / obj.diameter)
            if not s["t"]:
                continue
            rows.append(
                f"| {name} | {method} | {len(s['t'])} | {np.median(s['t']):.3f} | "
                f"{np.median(s['c']):.3f} | "
                f"{1000 * np.median(s['e']):.2f} | {1000 * np.max(s['e']):.1f} | "
                f"{rate(s['e'], 0.1 * obj.diameter)} | {rate(s['e'], 0.005)} |"
            )
        errors = {"vision": [], "vision + contacts": []}
        for run in range(args.face_runs):
            rng = np.random.default_rng([args.seed, 1000 + run, len(name)])
            X_true = single_face_pose(rng)
            cloud = render_view(obj.mesh, X_true, rng)
            contacts = far_side_contacts(obj.mesh, X_true, rng)
            for label, extra in (("vision", None), ("vision + contacts", contacts)):
                X_est = ours.localize(cloud, np.random.default_rng(run), extra).X_CO
                errors[label].append(add_s(model, samples, X_est, X_true))
        for label, values in errors.items():
            face_totals[label][0].extend(values)
            face_totals[label][1].extend(np.asarray(values) / obj.diameter)
            face_rows.append(
                f"| {name} | {label} | {1000 * np.median(values):.2f} | "
                f"{1000 * np.max(values):.1f} | {rate(values, 0.1 * obj.diameter)} | "
                f"{rate(values, 0.005)} |"
            )
        print(f"{name} done", flush=True)
    for method in methods:
        t = totals[method]
        if not t["t"]:
            continue
        rows.append(
            f"| **all** | {method} | {len(t['t'])} | {np.median(t['t']):.3f} | | "
            f"{1000 * np.median(t['e']):.2f} "
            f"| {1000 * np.max(t['e']):.1f} | {rate(t['d'], 0.1)} | {rate(t['e'], 0.005)} |"
        )
    for label, (values, relative) in face_totals.items():
        face_rows.append(
            f"| **all** | {label} | {1000 * np.median(values):.2f} | {1000 * np.max(values):.1f} "
            f"| {rate(relative, 0.1)} | {rate(values, 0.005)} |"
        )
    table = "\n".join(
        [
            f"Random poses, ray-cast partial views, 1.5 mm noise, L = 100; {args.runs} runs per "
            f"object, seed {args.seed}.",
            "",
            "| object | method | runs | median s (wall) | median s (CPU) | median ADD-S mm | "
            "max ADD-S mm | ADD-S < 10 % diam. | ADD-S < 5 mm |",
            "|---|---|---|---|---|---|---|---|---|",
            *rows,
            "",
            f"Single-face views (an object axis square to the camera), {args.face_runs} runs per "
            "object; contacts: 3 points on the far side, sigma 1 cm.",
            "",
            "| object | measurements | median ADD-S mm | max ADD-S mm | ADD-S < 10 % diam. | "
            "ADD-S < 5 mm |",
            "|---|---|---|---|---|---|",
            *face_rows,
        ]
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table + "\n")
    print(table)
    print(f"\nwritten to {args.out}")


if __name__ == "__main__":
    main()
