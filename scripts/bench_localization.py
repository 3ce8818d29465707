"""Benchmark of the in-hand localization (issue 5): our MUPF against Open3D RANSAC(FPFH)+ICP.

For each object and run: a random pose 0.5 m ahead of a camera, a ray-cast partial view
with 1.5 mm noise (handover_drake.localization.views), then on the same cloud
- MUPF: our defaults (L = 100 points) given the camera's position (the line-of-sight term),
  with and without our final refinement, and
  (first --paper-runs runs) the paper's parameters (MupfConfig.paper());
- Open3D: voxel down-sampling, FPFH features, RANSAC on feature matches, point-to-plane ICP
  (model features computed once per object, outside the timing).
ADD-S is the mean distance of the model's surface samples at the estimated pose to the
surface at the true pose (zero for any symmetric equivalent). Second table: clouds that
show a single face (an object axis square to the camera), vision only versus vision plus
three fingertip contacts on the far side (tactile fusion).

Third table, the stress set (issue 24): shapes that are not the shipped objects (boxes of
several aspect ratios, solids of revolution, asymmetric ones: an L, a wedge, a mug), made
here with trimesh; ray-cast partial views at several noise levels, three fingertip-sized
patches hidden, residual hand points at several shares scattered 5-25 mm around the
surface (localization.views). Ours given the camera's position (the line-of-sight term),
ours without it (the call `handover localize` makes) and Open3D on the same clouds; the
error is ADD for the asymmetric shapes, ADD-S for the others. The views' seeds are
--stress-seed (default --seed), so that a set not tuned on can be run.

Fourth table: the time of one look on a campaign cloud of the pipeline, by cloud size and
with parts of the localizer switched off.

With `--baseline REV` the shipped and stress sections also localize every view with ours
(the defaults, given the camera's position) on the package of git revision REV (`git
archive` into a temporary directory, a child process with it on PYTHONPATH, which waits
while this one runs): old and new on the same clouds in one run, as the row "MUPF (ours)
at REV".

Run: .venv/bin/python scripts/bench_localization.py [--runs 20] [--stress-runs 2]
     [--sections shipped faces stress pipeline] [--stress-seed S] [--baseline REV]
     [--out out/bench_localization.md]
"""

import argparse
import dataclasses
import itertools
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import open3d as o3d
import trimesh
from scipy.spatial.transform import Rotation

from handover_drake.localization.config import MupfConfig
from handover_drake.localization.model import MeshDistanceModel, surface_samples
from handover_drake.localization.mupf import AXIS_PERMUTATIONS, MemoryUnscentedParticleFilter
from handover_drake.localization.views import (
    add,
    add_residual_points,
    add_s,
    far_side_contacts,
    hide_patches,
    random_pose,
    render_view,
)
from handover_drake.objects import load_object, registered_objects
from handover_drake.station.hands import HandConfig, behind_palm

VOXEL = 0.005
CAMERA_C = np.zeros(3)
"""The views' camera in their frame C (localization.views): ours is given it (viewpoint_C)."""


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


class Baseline:
    """Ours with the defaults on another package, in a child process (this script with
    --serve): one view per request, the pose and the child's own wall and CPU seconds back."""

    def __init__(self, tree: str) -> None:
        command = [sys.executable, str(Path(__file__).resolve()), "--serve"]
        self.child = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True, cwd=tree, env=dict(os.environ, PYTHONPATH=tree))

    def localize(self, mesh: str, cloud: np.ndarray, seed: int) -> tuple[np.ndarray, float, float]:
        """(X_CO, wall s, CPU s) of the view `cloud` of the shipped object or stress shape
        named `mesh`, localized with np.random.default_rng(seed)."""
        self.child.stdin.write(json.dumps({"mesh": mesh, "cloud": cloud.tolist(), "seed": seed})
                               + "\n")
        self.child.stdin.flush()
        answer = json.loads(self.child.stdout.readline())
        return np.asarray(answer["X_CO"]), answer["wall"], answer["cpu"]

    def close(self) -> None:
        self.child.stdin.close()
        self.child.wait()


def serve() -> None:
    """For --baseline: localize one view per JSON line on stdin, one JSON line out."""
    shapes, filters = stress_shapes(), {}
    for line in sys.stdin:
        request = json.loads(line)
        name = request["mesh"]
        if name not in filters:
            mesh = shapes[name][1] if name in shapes else load_object(name).mesh
            filters[name] = MemoryUnscentedParticleFilter(MeshDistanceModel(mesh))
        cloud = np.asarray(request["cloud"])
        start, clock = time.perf_counter(), time.process_time()
        X_CO = filters[name].localize(
            cloud, np.random.default_rng(request["seed"]), viewpoint_C=CAMERA_C
        ).X_CO
        wall, cpu = time.perf_counter() - start, time.process_time() - clock
        print(json.dumps({"X_CO": X_CO.tolist(), "wall": wall, "cpu": cpu}), flush=True)


def clocked(estimate):
    """The estimator (cloud, seed) -> X_CO as one that returns (X_CO, wall s, CPU s)."""

    def run(cloud: np.ndarray, seed: int) -> tuple[np.ndarray, float, float]:
        start, clock = time.perf_counter(), time.process_time()
        X_CO = estimate(cloud, seed)
        return X_CO, time.perf_counter() - start, time.process_time() - clock

    return run


def with_baseline(estimators: dict, baseline: Baseline | None, label: str, name: str) -> dict:
    """The estimators clocked, after ours on the baseline's package when there is one."""
    clocked_ones = {method: clocked(estimate) for method, estimate in estimators.items()}
    if baseline is None:
        return clocked_ones
    return {label: lambda c, s: baseline.localize(name, c, s), **clocked_ones}


def single_face_pose(rng: np.random.Generator) -> np.ndarray:
    """A random object axis square to the camera (a random signed axis permutation, a spin
    about the view axis), tilted by up to 3 degrees."""
    X_CO = random_pose(rng, spread=0.02)
    spin = Rotation.from_rotvec([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
    tilt = Rotation.from_rotvec(np.radians(3.0) * rng.uniform(-1, 1, 3) / np.sqrt(3))
    permutation = AXIS_PERMUTATIONS[rng.integers(len(AXIS_PERMUTATIONS))]
    X_CO[:3, :3] = (tilt * spin).as_matrix() @ permutation
    return X_CO


def prism(outline: list[tuple[float, float]], thickness: float) -> trimesh.Trimesh:
    """The outline (counter-clockwise in x-y, star-shaped from its first vertex) extruded
    `thickness` along z, centred on z = 0; caps fanned from the first vertex."""
    ring = np.asarray(outline, dtype=float)
    n = len(ring)
    vertices = np.vstack(
        [np.c_[ring, np.full(n, -thickness / 2)], np.c_[ring, np.full(n, thickness / 2)]]
    )
    faces = [[0, k + 1, k] for k in range(1, n - 1)]
    faces += [[n, n + k, n + k + 1] for k in range(1, n - 1)]
    for k in range(n):
        j = (k + 1) % n
        faces += [[k, j, n + j], [k, n + j, n + k]]
    mesh = trimesh.Trimesh(vertices, np.asarray(faces))
    mesh.fix_normals()
    return mesh


def stress_shapes() -> dict[str, tuple[str, trimesh.Trimesh]]:
    """The stress set: name -> (class, mesh centred on its centroid), 10 shapes of 3 classes;
    class "asymmetric" has no rotational symmetry (its error is ADD)."""
    box = trimesh.creation.box
    handle = [
        box([0.022, 0.012, 0.008], trimesh.transformations.translation_matrix([0.051, 0, z]))
        for z in (-0.026, 0.026)
    ] + [box([0.008, 0.012, 0.044], trimesh.transformations.translation_matrix([0.058, 0, 0]))]
    cup = trimesh.creation.annulus(r_min=0.035, r_max=0.04, height=0.09, sections=40)
    bottom = trimesh.creation.cylinder(
        0.0349, 0.006, sections=40,
        transform=trimesh.transformations.translation_matrix([0, 0, -0.042]),
    )
    shapes = {
        "box 6x6x6 cm": ("box", box([0.06, 0.06, 0.06])),
        "box 12x8x3 cm": ("box", box([0.12, 0.08, 0.03])),
        "box 16x4.5x4.5 cm": ("box", box([0.16, 0.045, 0.045])),
        "box 10x10x1.5 cm": ("box", box([0.10, 0.10, 0.015])),
        "cylinder r4 h6 cm": ("revolution", trimesh.creation.cylinder(0.04, 0.06, sections=40)),
        "cylinder r3 h16 cm": ("revolution", trimesh.creation.cylinder(0.03, 0.16, sections=40)),
        "cone r4 h8 cm": ("revolution", trimesh.creation.cone(0.04, 0.08, sections=40)),
        "L 10x6x4 cm": (
            "asymmetric",
            prism([(0, 0), (0.1, 0), (0.1, 0.03), (0.03, 0.03), (0.03, 0.06), (0, 0.06)], 0.04),
        ),
        "wedge 9x5x4 cm": ("asymmetric", prism([(0, 0), (0.09, 0), (0, 0.05)], 0.04)),
        "mug r4 h9 cm": ("asymmetric", trimesh.util.concatenate([cup, bottom, *handle])),
    }
    for _, mesh in shapes.values():
        mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return shapes


def stress_view(
    mesh: trimesh.Trimesh, rng: np.random.Generator, noise: float, share: float
) -> tuple[np.ndarray, np.ndarray]:
    """(cloud, X_CO): a random pose's ray-cast view with `noise` (m), three fingertip patches
    hidden and residual hand points at `share` of the cloud."""
    X_CO = random_pose(rng)
    view = hide_patches(render_view(mesh, X_CO, rng, noise=noise), rng)
    return add_residual_points(view, share, rng), X_CO


def rate(values, bound: float) -> str:
    return f"{100 * np.mean(np.asarray(values) < bound):.0f} %"


@dataclasses.dataclass
class Tally:
    """Errors (m), errors over the diameter, wall and process CPU times (s) of one method on a
    group; CPU counts every thread, so a method that runs on several cores shows it."""

    errors: list[float] = dataclasses.field(default_factory=list)
    relative: list[float] = dataclasses.field(default_factory=list)
    seconds: list[float] = dataclasses.field(default_factory=list)
    cpu: list[float] = dataclasses.field(default_factory=list)

    def add(self, error: float, diameter: float, seconds: float, cpu: float) -> None:
        self.errors.append(error)
        self.relative.append(error / diameter)
        self.seconds.append(seconds)
        self.cpu.append(cpu)

    def row(self, *labels: str) -> str:
        e = np.asarray(self.errors)
        return (
            f"| {' | '.join(labels)} | {len(e)} | {1000 * np.median(e):.2f} | "
            f"{1000 * e.max():.1f} | {rate(self.relative, 0.1)} | {rate(e, 0.005)} | "
            f"{np.median(self.seconds):.3f} | {np.median(self.cpu):.3f} |"
        )


STRESS_HEADER = [
    "| {} | method | views | median error mm | max error mm | error < 10 % diam. | "
    "error < 5 mm | median s | median CPU s |",
    "|---|---|---|---|---|---|---|---|---|",
]


def stress_section(args: argparse.Namespace, baseline: Baseline | None) -> list[str]:
    """The stress set's tables: per shape class and residual share, per noise and share, and
    per shape at the goal share."""
    methods = ["MUPF (ours)", "MUPF, no camera position", "Open3D RANSAC+ICP"]
    by_class, by_noise, by_shape = {}, {}, {}
    for index, (name, (kind, mesh)) in enumerate(stress_shapes().items()):
        model = MeshDistanceModel(mesh)
        samples = surface_samples(mesh)
        ours = MemoryUnscentedParticleFilter(model)
        open3d = Open3DBaseline(mesh)
        estimators = with_baseline({
            methods[0]: lambda c, s, f=ours: f.localize(
                c, np.random.default_rng(s), viewpoint_C=CAMERA_C
            ).X_CO,
            methods[1]: lambda c, s, f=ours: f.localize(c, np.random.default_rng(s)).X_CO,
            methods[2]: lambda c, s, b=open3d: b.localize(c),
        }, baseline, f"MUPF (ours) at {args.baseline}", name)
        views = itertools.product(args.shares, args.noises, range(args.stress_runs))
        for share, noise, run in views:
            rng = np.random.default_rng([args.stress_seed, 2000 + run, index,
                                         int(1e3 * share), int(1e4 * noise)])
            cloud, X_true = stress_view(mesh, rng, noise, share)
            for method, estimate in estimators.items():
                X_est, seconds, cpu = estimate(cloud, run)
                error = (
                    add(samples, X_est, X_true) if kind == "asymmetric"
                    else add_s(model, samples, X_est, X_true)
                )
                for table, key in (
                    (by_class, (kind, share)), (by_class, ("**all**", share)),
                    (by_noise, (noise, share)), (by_shape, (name, share)),
                ):
                    table.setdefault(key + (method,), Tally()).add(
                        error, model.diameter, seconds, cpu)
        print(f"{name} done", flush=True)
    lines = [
        f"Stress set: {len(stress_shapes())} shapes, random poses, ray-cast views, three "
        f"fingertip patches (1 cm) hidden, residual points 5-25 mm off the surface; noise "
        f"{', '.join(f'{1000 * n:g}' for n in args.noises)} mm, {args.stress_runs} views per "
        f"shape, noise and share, seed {args.stress_seed}. Error: ADD (asymmetric), ADD-S "
        f"(others).",
        "",
        STRESS_HEADER[0].format("class | residual share"), STRESS_HEADER[1] + "---|",
    ]
    lines += [t.row(k[0], f"{100 * k[1]:g} %", k[2]) for k, t in by_class.items()]
    lines += ["", STRESS_HEADER[0].format("noise | residual share"), STRESS_HEADER[1] + "---|"]
    lines += [t.row(f"{1000 * k[0]:g} mm", f"{100 * k[1]:g} %", k[2])
              for k, t in sorted(by_noise.items())]
    lines += ["", STRESS_HEADER[0].format("shape | residual share"), STRESS_HEADER[1] + "---|"]
    lines += [t.row(k[0], f"{100 * k[1]:g} %", k[2]) for k, t in by_shape.items()]
    return lines


PIPELINE_CLOUD = (
    Path(__file__).parent.parent / "tests/data/mustard_bottle_bottom_333692299.cloud_H1.npy"
)
PIPELINE_X_H1O = np.array([
    [0.999037, -0.043163, -0.007916, -0.000758],
    [-0.041616, -0.989118, 0.141119, 0.003023],
    [-0.013921, -0.140654, -0.989961, -0.111773],
    [0.0, 0.0, 0.0, 1.0],
])
"""A campaign trial's cloud in H1 (the mustard bottle held from below by the left hand,
realistic noise) and its true pose, as in tests/test_localization.py."""

PIPELINE_VARIANTS = {
    "defaults": {},
    "no free space": {"free_space": False},
    "1 refinement start": {"refine_candidates": 1},
    "8 of the 48 starts after 3 iterations": {"refine_keep": 8},
    "filter only": {"refine_candidates": 0},
}


def pipeline_section(args: argparse.Namespace) -> list[str]:
    """CPU and wall time of one look on the pipeline's cloud (the call InHandLocalizer makes,
    with the first hand's free space), whole and thinned at random, and with parts of the
    localizer switched off: what the cloud size, the free-space term and the refinement
    starts cost."""
    obj = load_object("mustard_bottle")
    model = MeshDistanceModel(obj.mesh)
    samples = surface_samples(obj.mesh)
    hand = behind_palm(HandConfig(), "left", obj.diameter)
    full = np.load(PIPELINE_CLOUD)
    rows = []
    for size in (2000, 5000, len(full)):
        cloud = full[np.random.default_rng(size).permutation(len(full))[:size]]
        for label, change in PIPELINE_VARIANTS.items():
            if size != len(full) and change:
                continue
            if not all(hasattr(MupfConfig.robust(), key) for key in change):
                continue
            config = dataclasses.replace(MupfConfig.robust(), **change)
            mupf = MemoryUnscentedParticleFilter(model, config)
            wall, cpu, errors = [], [], []
            for seed in range(args.pipeline_runs):
                start, clock = time.perf_counter(), time.process_time()
                found = mupf.localize(
                    cloud, np.random.default_rng(seed), hand_C=hand if config.free_space else None
                )
                wall.append(time.perf_counter() - start)
                cpu.append(time.process_time() - clock)
                errors.append(add_s(model, samples, found.X_CO, PIPELINE_X_H1O))
            rows.append(
                f"| {size} | {label} | {np.median(cpu):.3f} | {np.median(wall):.3f} | "
                f"{1000 * np.median(errors):.2f} | {1000 * np.max(errors):.1f} |"
            )
        print(f"pipeline cloud {size} done", flush=True)
    return [
        f"One look on a campaign cloud in H1 (mustard bottle, realistic noise, "
        f"{len(full)} points, thinned at random to the size given), with the free space of "
        f"the left hand; {args.pipeline_runs} seeds.",
        "",
        "| cloud points | localizer | median CPU s | median wall s | median ADD-S mm | "
        "max ADD-S mm |",
        "|---|---|---|---|---|---|",
        *rows,
    ]


def shipped_section(args: argparse.Namespace, baseline: Baseline | None) -> list[str]:
    """The five shipped objects' clean views (and, with "faces", single-face views)."""
    o3d.utility.random.seed(args.seed)
    local = ["MUPF (ours)", "MUPF, no refinement", "MUPF, paper parameters", "Open3D RANSAC+ICP"]
    label = f"MUPF (ours) at {args.baseline}"
    methods = ([label] if baseline is not None else []) + local
    rows, totals = [], {m: {"t": [], "e": [], "d": []} for m in methods}
    face_rows, face_totals = [], {"vision": ([], []), "vision + contacts": ([], [])}
    for name in args.objects:
        obj = load_object(name)
        model = MeshDistanceModel(obj.mesh)
        samples = surface_samples(obj.mesh)
        ours = MemoryUnscentedParticleFilter(model)
        plain = MemoryUnscentedParticleFilter(
            model, dataclasses.replace(MupfConfig.robust(), refine_candidates=0)
        )
        paper = MemoryUnscentedParticleFilter(model, MupfConfig.paper())
        open3d = Open3DBaseline(obj.mesh)
        estimators = with_baseline({
            local[0]: lambda c, s, f=ours: f.localize(
                c, np.random.default_rng(s), viewpoint_C=CAMERA_C
            ).X_CO,
            local[1]: lambda c, s, f=plain: f.localize(c, np.random.default_rng(s)).X_CO,
            local[2]: lambda c, s, f=paper: f.localize(c, np.random.default_rng(s)).X_CO,
            local[3]: lambda c, s, b=open3d: b.localize(c),
        }, baseline, label, name)
        stats = {m: {"t": [], "c": [], "e": []} for m in methods}
        for run in range(args.runs):
            rng = np.random.default_rng([args.seed, run, len(name)])
            X_true = random_pose(rng)
            cloud = render_view(obj.mesh, X_true, rng)
            for method, estimate in estimators.items():
                if method == local[2] and run >= args.paper_runs:
                    continue
                X_est, seconds, cpu = estimate(cloud, run)
                stats[method]["t"].append(seconds)
                stats[method]["c"].append(cpu)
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
        for run in range(args.face_runs if "faces" in args.sections else 0):
            rng = np.random.default_rng([args.seed, 1000 + run, len(name)])
            X_true = single_face_pose(rng)
            cloud = render_view(obj.mesh, X_true, rng)
            contacts = far_side_contacts(obj.mesh, X_true, rng)
            for label, extra in (("vision", None), ("vision + contacts", contacts)):
                X_est = ours.localize(cloud, np.random.default_rng(run), extra).X_CO
                errors[label].append(add_s(model, samples, X_est, X_true))
        for label, values in errors.items() if "faces" in args.sections else ():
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
    for label, (values, relative) in face_totals.items() if face_rows else ():
        face_rows.append(
            f"| **all** | {label} | {1000 * np.median(values):.2f} | {1000 * np.max(values):.1f} "
            f"| {rate(relative, 0.1)} | {rate(values, 0.005)} |"
        )
    return [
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20, help="random poses per object")
    parser.add_argument("--face-runs", type=int, default=10, help="single-face views per object")
    parser.add_argument(
        "--paper-runs", type=int, default=0, help="runs per object with the paper's parameters"
    )
    parser.add_argument(
        "--stress-runs", type=int, default=2, help="views per stress shape, noise and share"
    )
    parser.add_argument("--shares", type=float, nargs="+", default=[0.0, 0.03, 0.1])
    parser.add_argument("--noises", type=float, nargs="+", default=[0.0005, 0.0015, 0.003])
    parser.add_argument(
        "--sections", nargs="+", default=["shipped", "faces", "stress", "pipeline"],
        choices=["shipped", "faces", "stress", "pipeline"],
    )
    parser.add_argument("--pipeline-runs", type=int, default=3, help="seeds per pipeline row")
    parser.add_argument(
        "--objects", nargs="+", default=registered_objects(), help="shipped objects to run"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--stress-seed", type=int, default=None,
        help="seed of the stress set's views (default: --seed); Open3D's stream stays --seed",
    )
    parser.add_argument("--baseline", help="also localize with ours on this git revision")
    parser.add_argument("--serve", action="store_true",
                        help="(for --baseline) localize one view per stdin line, as JSON")
    parser.add_argument("--out", type=Path, default=Path("out/bench_localization.md"))
    args = parser.parse_args()
    if args.serve:
        serve()
        return
    args.stress_seed = args.seed if args.stress_seed is None else args.stress_seed
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    lines = []
    with tempfile.TemporaryDirectory() as tree:
        baseline = None
        if args.baseline:
            root = Path(__file__).resolve().parent.parent
            archive = subprocess.run(["git", "-C", str(root), "archive", args.baseline,
                                      "handover_drake", "models"], capture_output=True)
            if archive.returncode:
                parser.error(f"--baseline {args.baseline}: git archive failed; give a commit "
                             "or branch of this repository")
            subprocess.run(["tar", "-x", "-C", tree], input=archive.stdout, check=True)
            baseline = Baseline(tree)
        if "shipped" in args.sections:
            lines += shipped_section(args, baseline) + [""]
        if "stress" in args.sections:
            o3d.utility.random.seed(args.seed)
            lines += stress_section(args, baseline) + [""]
        if baseline is not None:
            baseline.close()
    if "pipeline" in args.sections:
        lines += pipeline_section(args)
    table = "\n".join(lines)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table + "\n")
    print(table)
    print(f"\nwritten to {args.out}")


if __name__ == "__main__":
    main()
