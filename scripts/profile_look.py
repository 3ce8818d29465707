"""Time one look of the handover pipeline (issue 24) offline, on the pipeline's own cloud.

`capture` runs the scenario's handover until its first PERCEIVE and saves what the
perception stage was given there: the camera's PointCloud (xyz, rgb), X_WC, X_WH1, the
first hand's shapes (registration: the hand model; filter: hand model and forearm), the
localizer's free space and the simulator's X_H1O. `time` replays the look on that capture
as the Diagram computes it (perception.acquisition.acquire, registration.register_cloud,
cloud_filter.filter_cloud, then the InHandLocalizer's MUPF call with the scenario's seed),
`--repeats` times, and prints per stage the median wall and CPU seconds, the cloud sizes
and the estimate's ADD-S against the truth; `--profile` adds cProfile's top entries per
stage. With `--baseline REV` the same replay also runs on the package of git revision REV
(`git archive` into a temporary directory, a subprocess with it on PYTHONPATH, one after the
other), so old and new are timed on the same capture in one run.

    PYTHONPATH=$PWD .venv/bin/python scripts/profile_look.py capture [--out out/look.npz]
    PYTHONPATH=$PWD .venv/bin/python scripts/profile_look.py time [--capture out/look.npz]
        [--repeats 5] [--profile] [--baseline main] [--json]
"""

import argparse
import cProfile
import io
import json
import os
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SHAPE_FIELDS = ("box_poses", "box_half_extents", "capsule_starts", "capsule_ends",
                "capsule_radii", "sphere_centers", "sphere_radii")
SHAPES = ("registration_shapes", "filter_shapes", "free_space")
STAGES = ("acquisition", "registration", "filter", "localization")


def _scenario(path: str | None, seed: int | None):
    from handover_drake.scenario import load_scenario

    return load_scenario(path, seed=seed)


def capture(args: argparse.Namespace) -> None:
    """Simulate the handover to its first perception and save the look's inputs."""
    from pydrake.systems.analysis import Simulator

    from handover_drake.grasp.gmm import DEFAULT_GMM, GraspGMM
    from handover_drake.grasp.wiring import set_grasp_start
    from handover_drake.handover.pipeline import build_handover

    scenario = _scenario(args.scenario, args.seed)
    gmm = GraspGMM.load(DEFAULT_GMM) if DEFAULT_GMM.is_file() else None
    setup = build_handover(scenario, None, gmm)
    diagram = setup.diagram
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    set_grasp_start(setup.station, setup.station.plant.GetMyMutableContextFromRoot(root), 0.0)
    simulator.Initialize()
    acquisition = diagram.GetSubsystemByName("perception.acquisition")
    registration = diagram.GetSubsystemByName("perception.hand_registration")
    cloud_filter = diagram.GetSubsystemByName("perception.cloud_filter")
    saved: dict[str, np.ndarray] = {}
    perceive = setup.supervisor.perceive

    def grab(context, attempt):
        if not saved:
            def port(system, name):
                return system.GetInputPort(name).Eval(system.GetMyContextFromRoot(root))

            start = time.perf_counter()
            cloud = port(acquisition, "point_cloud")
            saved["render_seconds"] = np.array(time.perf_counter() - start)
            saved["xyzs"] = np.array(cloud.xyzs())
            saved["rgbs"] = np.array(cloud.rgbs())
            saved["X_WC"] = port(acquisition, "X_WC").GetAsMatrix4()
            saved["X_WH1"] = port(acquisition, "X_WH1").GetAsMatrix4()
            shapes = {"registration_shapes": port(registration, "hand_shapes"),
                      "filter_shapes": port(cloud_filter, "hand_shapes"),
                      "free_space": setup.localizer.free_space}
            for name, value in shapes.items():
                for field in SHAPE_FIELDS:
                    saved[f"{name}.{field}"] = getattr(value, field)
                saved[f"{name}.frame"] = np.array(value.frame)
            saved["X_H1O_true"] = setup.supervisor.GetInputPort("X_H1O_true").Eval(
                context).GetAsMatrix4()
            saved["time"] = np.array(root.get_time())
        return perceive(context, attempt)

    setup.supervisor.perceive = grab
    while not saved and root.get_time() < 10.0:
        simulator.AdvanceTo(root.get_time() + 0.1)
    if not saved:
        raise SystemExit("no perception within 10 simulated seconds")
    saved["scenario"] = np.array(args.scenario or "")
    saved["seed"] = np.array(scenario.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **saved)
    print(f"captured the look at t = {float(saved['time']):.2f} s "
          f"({saved['xyzs'].shape[1]} camera points, render {float(saved['render_seconds']):.3f}"
          f" s wall) to {args.out}")


def _shapes(data, name: str):
    from handover_drake.station.hand_shapes import HandShapes

    return HandShapes(frame=str(data[f"{name}.frame"]),
                      **{field: data[f"{name}.{field}"] for field in SHAPE_FIELDS})


def _timed(stats: dict, stage: str, profiler: cProfile.Profile | None, call):
    """call() timed (wall and CPU) into stats[stage], under the profiler when given."""
    start, clock = time.perf_counter(), time.process_time()
    if profiler is not None:
        profiler.enable()
    value = call()
    if profiler is not None:
        profiler.disable()
    stats.setdefault(stage, {"wall": [], "cpu": []})
    stats[stage]["wall"].append(time.perf_counter() - start)
    stats[stage]["cpu"].append(time.process_time() - clock)
    return value


def replay(capture_path: Path, repeats: int, profile: bool) -> dict:
    """The look replayed `repeats` times on a capture: medians per stage, sizes, the estimate."""
    from handover_drake.localization.model import MeshDistanceModel, surface_samples
    from handover_drake.localization.mupf import MemoryUnscentedParticleFilter, split_finite
    from handover_drake.localization.views import add_s
    from handover_drake.objects import load_object
    from handover_drake.perception.acquisition import acquire
    from handover_drake.perception.cloud_filter import filter_cloud
    from handover_drake.perception.registration import register_cloud

    data = np.load(capture_path)
    scenario = _scenario(str(data["scenario"]) or None, int(data["seed"]))
    perception = scenario.perception
    mesh = load_object(scenario.object).mesh
    model = MeshDistanceModel(mesh)
    mupf = MemoryUnscentedParticleFilter(model, scenario.localization)
    free_space = _shapes(data, "free_space") if scenario.localization.free_space else None
    registration_shapes, filter_shapes = (_shapes(data, n) for n in SHAPES[:2])
    profilers = {stage: cProfile.Profile() if profile else None for stage in STAGES}
    stats: dict = {}
    for _ in range(repeats):
        cloud = _timed(stats, "acquisition", profilers["acquisition"], lambda: acquire(
            data["xyzs"].T, data["rgbs"].T, data["X_WC"], data["X_WH1"], perception.acquisition))
        registered = _timed(stats, "registration", profilers["registration"], lambda c=cloud:
                            register_cloud(c, registration_shapes, perception.registration))
        filtered = _timed(stats, "filter", profilers["filter"], lambda r=registered: filter_cloud(
            r, perception.cloud_filter, scenario.first_hand, filter_shapes))
        points, _ = split_finite(filtered.points)
        found = _timed(stats, "localization", profilers["localization"], lambda p=points:
                       mupf.localize(p, np.random.default_rng(scenario.seed), None, free_space))
    result = {
        "medians": {stage: {kind: float(np.median(values)) for kind, values in s.items()}
                    for stage, s in stats.items()},
        "sizes": {"camera": int(data["xyzs"].shape[1]), "blob": len(cloud),
                  "filtered": len(filtered)},
        "hand_shift_mm": [1000 * float(v) for v in registered.hand_shift],
        "X_H1O": found.X_CO.tolist(),
        "add_s_mm": 1000 * add_s(model, surface_samples(mesh), found.X_CO, data["X_H1O_true"]),
        "render_seconds_at_capture": float(data["render_seconds"]),
        "profiles": {},
    }
    for stage, profiler in profilers.items():
        if profiler is not None:
            stream = io.StringIO()
            pstats.Stats(profiler, stream=stream).sort_stats("tottime").print_stats(18)
            result["profiles"][stage] = stream.getvalue()
    return result


def baseline(revision: str, capture_path: Path, repeats: int, profile: bool) -> dict:
    """:func:`replay` on the package of git revision `revision`, in a subprocess."""
    root = Path(__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as tree:
        archive = subprocess.run(["git", "-C", str(root), "archive", revision, "handover_drake",
                                  "models"], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", tree], input=archive, check=True)
        command = [sys.executable, str(Path(__file__).resolve()), "time", "--capture",
                   str(capture_path.resolve()), "--repeats", str(repeats), "--json"]
        if profile:
            command.append("--profile")
        env = dict(os.environ, PYTHONPATH=tree)
        answer = subprocess.run(command, check=True, capture_output=True, text=True, env=env,
                                cwd=tree)
    return json.loads(answer.stdout)


def _table(columns: dict[str, dict]) -> str:
    names = list(columns)
    lines = ["| stage | " + " | ".join(f"{n} wall s | {n} CPU s" for n in names) + " |",
             "|---|" + "---|---|" * len(names)]
    for stage in STAGES:
        cells = [f"{columns[n]['medians'][stage]['wall']:.3f} | "
                 f"{columns[n]['medians'][stage]['cpu']:.3f}" for n in names]
        lines.append(f"| {stage} | " + " | ".join(cells) + " |")
    total = [sum(columns[n]["medians"][s][k] for s in STAGES) for n in names for k in
             ("wall", "cpu")]
    lines.append("| **look** | " + " | ".join(f"{v:.3f}" for v in total) + " |")
    for n in names:
        c = columns[n]
        lines.append(f"\n{n}: sizes {c['sizes']}, hand shift {np.round(c['hand_shift_mm'], 2)}"
                     f" mm, ADD-S {c['add_s_mm']:.2f} mm")
    return "\n".join(lines)


def time_look(args: argparse.Namespace) -> None:
    result = replay(args.capture, args.repeats, args.profile)
    if args.json:
        print(json.dumps(result))
        return
    columns = {}
    if args.baseline:
        columns[args.baseline] = baseline(args.baseline, args.capture, args.repeats,
                                          args.profile)
    columns["this tree"] = result
    for name, column in columns.items():
        for stage, text in column["profiles"].items():
            print(f"--- {name}: {stage} (cProfile, by own time) ---\n{text}")
    if args.baseline:
        from handover_drake.localization.model import MeshDistanceModel, surface_samples
        from handover_drake.localization.views import add_s
        from handover_drake.objects import load_object

        data = np.load(args.capture)
        mesh = load_object(_scenario(str(data["scenario"]) or None, int(data["seed"])).object).mesh
        old, new = (np.asarray(c["X_H1O"]) for c in (columns[args.baseline], result))
        between = add_s(MeshDistanceModel(mesh), surface_samples(mesh), new, old)
        print(f"the two estimates are {1000 * between:.4f} mm apart (ADD-S), "
              f"{1000 * np.linalg.norm(old[:3, 3] - new[:3, 3]):.4f} mm in position")
    print(_table(columns))
    print(f"{args.repeats} repeats; load average {os.getloadavg()[0]:.2f} "
          f"{os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    grab = commands.add_parser("capture", help="run the handover to its first look and save it")
    grab.add_argument("--scenario", help="scenario file (default: the default scenario)")
    grab.add_argument("--seed", type=int, help="scenario seed (default: the file's)")
    grab.add_argument("--out", type=Path, default=Path("out/look.npz"))
    grab.set_defaults(func=capture)
    timing = commands.add_parser("time", help="replay a captured look, timed per stage")
    timing.add_argument("--capture", type=Path, default=Path("out/look.npz"))
    timing.add_argument("--repeats", type=int, default=5)
    timing.add_argument("--profile", action="store_true", help="cProfile each stage")
    timing.add_argument("--baseline", help="also replay on this git revision's package")
    timing.add_argument("--json", action="store_true", help="print the replay as JSON")
    timing.set_defaults(func=time_look)
    args = parser.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
