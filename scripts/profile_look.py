"""Time one look of the handover pipeline (issue 24) offline, on the pipeline's own cloud.

`capture` runs the scenario's handover until its first PERCEIVE and saves what the
perception stage was given there: the camera's PointCloud (xyz, rgb), X_WC, X_WH1, the
first hand's shapes (registration: the hand model; filter: hand model and forearm), the
localizer's free space and the simulator's X_H1O. `time` replays the look on that capture
as the Diagram computes it (perception.acquisition.acquire, registration.register_cloud,
cloud_filter.filter_cloud, then the InHandLocalizer's MUPF call with the scenario's seed and,
where the package's pipeline gives it one, the camera's origin in the cloud's frame from the
capture's X_WC and X_WH1 and the registration's shift: handover.pipeline.camera_origin),
`--repeats` times, and prints per stage the median wall and CPU seconds (and the least
CPU seconds), the cloud sizes and the estimate's ADD-S against the truth; `--profile` adds
cProfile's top entries per stage (first repeat). With `--baseline REV` the same replay also
runs on the package of git revision REV (`git archive` into a temporary directory, a child
process with it on PYTHONPATH), the two alternating look by look so that a change of the
machine's load hits both, and the ADD-S between the two estimates is printed: old and new
are timed on the same capture in one run. The rendering and the hand shapes are timed once,
at the capture (they are not perception's code).

    PYTHONPATH=$PWD .venv/bin/python scripts/profile_look.py capture [--object NAME]
        [--out out/look.npz]
    PYTHONPATH=$PWD .venv/bin/python scripts/profile_look.py time [--capture out/look.npz]
        [--repeats 5] [--profile] [--baseline main]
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


def _scenario(path: str | None, seed: int | None, name: str | None):
    from handover_drake.scenario import load_scenario

    return load_scenario(path, seed=seed, object=name)


def _captured_scenario(data):
    return _scenario(str(data["scenario"]) or None, int(data["seed"]), str(data["object"]))


def capture(args: argparse.Namespace) -> None:
    """Simulate the handover to its first perception and save the look's inputs."""
    from pydrake.systems.analysis import Simulator

    from handover_drake.grasp.gmm import DEFAULT_GMM, GraspGMM
    from handover_drake.grasp.wiring import set_grasp_start
    from handover_drake.handover.pipeline import build_handover

    scenario = _scenario(args.scenario, args.seed, args.object)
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
            start = time.perf_counter()
            shapes = {"registration_shapes": port(registration, "hand_shapes"),
                      "filter_shapes": port(cloud_filter, "hand_shapes"),
                      "free_space": setup.localizer.free_space}
            saved["shapes_seconds"] = np.array(time.perf_counter() - start)
            for name, value in shapes.items():
                if value is None:  # localization.free_space off
                    continue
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
    saved["object"] = np.array(scenario.object)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, **saved)
    print(f"captured the look at t = {float(saved['time']):.2f} s "
          f"({saved['xyzs'].shape[1]} camera points, render {float(saved['render_seconds']):.3f}"
          f" s wall, hand shapes {float(saved['shapes_seconds']):.3f} s) to {args.out}")


def _shapes(data, name: str):
    from handover_drake.station.hand_shapes import HandShapes

    return HandShapes(frame=str(data[f"{name}.frame"]),
                      **{field: data[f"{name}.{field}"] for field in SHAPE_FIELDS})


class Replay:
    """The look on one capture, as the Diagram computes it, ready to run again and again."""

    def __init__(self, capture_path: Path) -> None:
        from handover_drake.localization.model import MeshDistanceModel
        from handover_drake.localization.mupf import MemoryUnscentedParticleFilter
        from handover_drake.objects import load_object

        self.data = np.load(capture_path)
        self.scenario = _captured_scenario(self.data)
        self.mesh = load_object(self.scenario.object).mesh
        self.model = MeshDistanceModel(self.mesh)
        self.mupf = MemoryUnscentedParticleFilter(self.model, self.scenario.localization)
        self.free_space = (_shapes(self.data, "free_space")
                           if self.scenario.localization.free_space else None)
        self.shapes = {name: _shapes(self.data, name) for name in SHAPES[:2]}
        from handover_drake.handover import pipeline

        self.camera_origin = getattr(pipeline, "camera_origin", None)
        """None for a --baseline package whose pipeline gives the localizer no viewpoint."""

    def localize(self, cloud):
        """The InHandLocalizer's MUPF call on the filtered cloud, given the camera's origin in
        H1 as the package's pipeline gives it."""
        from handover_drake.localization.mupf import split_finite

        points = split_finite(cloud.points)[0]
        rng = np.random.default_rng(self.scenario.seed)
        if self.camera_origin is None:
            return self.mupf.localize(points, rng, None, self.free_space)
        from pydrake.math import RigidTransform

        viewpoint = self.camera_origin(cloud, RigidTransform(self.data["X_WC"]),
                                       RigidTransform(self.data["X_WH1"]))
        return self.mupf.localize(points, rng, None, self.free_space, viewpoint)

    def once(self, profile: bool) -> dict:
        """One look: wall and CPU seconds per stage, sizes, the shift, the estimate, its ADD-S
        against the simulator's pose and (`profile`) cProfile's top entries per stage."""
        from handover_drake.localization.model import surface_samples
        from handover_drake.localization.views import add_s
        from handover_drake.perception.acquisition import acquire
        from handover_drake.perception.cloud_filter import filter_cloud
        from handover_drake.perception.registration import register_cloud

        data, scenario, perception = self.data, self.scenario, self.scenario.perception
        calls = {
            "acquisition": lambda _: acquire(data["xyzs"].T, data["rgbs"].T, data["X_WC"],
                                             data["X_WH1"], perception.acquisition),
            "registration": lambda cloud: register_cloud(
                cloud, self.shapes["registration_shapes"], perception.registration),
            "filter": lambda cloud: filter_cloud(cloud, perception.cloud_filter,
                                                 scenario.first_hand, self.shapes["filter_shapes"]),
            "localization": self.localize,
        }
        seconds, profiles, values, value = {}, {}, {}, None
        for stage, call in calls.items():
            profiler = cProfile.Profile() if profile else None
            start, clock = time.perf_counter(), time.process_time()
            if profiler is not None:
                profiler.enable()
            value = call(value)
            if profiler is not None:
                profiler.disable()
                stream = io.StringIO()
                pstats.Stats(profiler, stream=stream).sort_stats("tottime").print_stats(18)
                profiles[stage] = stream.getvalue()
            seconds[stage] = {"wall": time.perf_counter() - start,
                              "cpu": time.process_time() - clock}
            values[stage] = value
        found = values["localization"]
        return {
            "seconds": seconds,
            "sizes": {"camera": int(data["xyzs"].shape[1]), "blob": len(values["acquisition"]),
                      "filtered": len(values["filter"])},
            "hand_shift_mm": [1000 * float(v) for v in values["registration"].hand_shift],
            "X_H1O": found.X_CO.tolist(),
            "add_s_mm": 1000 * add_s(self.model, surface_samples(self.mesh), found.X_CO,
                                     data["X_H1O_true"]),
            "render_seconds_at_capture": float(data["render_seconds"]),
            "shapes_seconds_at_capture": float(data["shapes_seconds"]),
            "profiles": profiles,
        }


def serve(args: argparse.Namespace) -> None:
    """For --baseline: one look on the capture per line read from stdin, one JSON line out."""
    replay = Replay(args.capture[0])
    for line in sys.stdin:
        print(json.dumps(replay.once(line.strip() == "profile")), flush=True)


class Baseline:
    """:class:`Replay` on the package of a git revision, in a child process that waits while
    this one runs (one look computing at a time)."""

    def __init__(self, tree: str, capture_path: Path) -> None:
        command = [sys.executable, str(Path(__file__).resolve()), "time", "--serve",
                   "--capture", str(capture_path.resolve())]
        self.child = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      text=True, cwd=tree, env=dict(os.environ, PYTHONPATH=tree))

    def once(self, profile: bool) -> dict:
        self.child.stdin.write("profile\n" if profile else "look\n")
        self.child.stdin.flush()
        return json.loads(self.child.stdout.readline())

    def close(self) -> None:
        self.child.stdin.close()
        self.child.wait()


def _combined(runs: list[dict]) -> dict:
    """The last run's results with the median and least seconds per stage over all runs."""
    combined = dict(runs[-1], profiles=runs[0]["profiles"])
    for kind in ("median", "least"):
        reduce = np.median if kind == "median" else np.min
        combined[kind] = {stage: {clock: float(reduce([r["seconds"][stage][clock] for r in runs]))
                                  for clock in ("wall", "cpu")} for stage in STAGES}
    return combined


def _table(columns: dict[str, dict]) -> str:
    names = list(columns)
    lines = ["| stage | " + " | ".join(f"{n} wall s | {n} CPU s | {n} least CPU s"
                                        for n in names) + " |",
             "|---|" + "---|---|---|" * len(names)]
    for stage in [*STAGES, "**look**"]:
        parts = STAGES if stage == "**look**" else [stage]
        cells = [f"{sum(c['median'][s]['wall'] for s in parts):.3f} | "
                 f"{sum(c['median'][s]['cpu'] for s in parts):.3f} | "
                 f"{sum(c['least'][s]['cpu'] for s in parts):.3f}" for c in columns.values()]
        lines.append(f"| {stage} | " + " | ".join(cells) + " |")
    for n, c in columns.items():
        lines.append(f"\n{n}: sizes {c['sizes']}, hand shift {np.round(c['hand_shift_mm'], 2)}"
                     f" mm, ADD-S {c['add_s_mm']:.2f} mm")
    return "\n".join(lines)


def time_look(args: argparse.Namespace) -> None:
    """Replay each capture, interleaved with --baseline's replay of it; per capture the stage
    table, then one summary row per capture."""
    if args.serve:
        serve(args)
        return
    from handover_drake.localization.model import MeshDistanceModel, surface_samples
    from handover_drake.localization.views import add_s

    root = Path(__file__).resolve().parent.parent
    summary = []
    with tempfile.TemporaryDirectory() as tree:
        if args.baseline:
            archive = subprocess.run(["git", "-C", str(root), "archive", args.baseline,
                                      "handover_drake", "models"],
                                     check=True, capture_output=True).stdout
            subprocess.run(["tar", "-x", "-C", tree], input=archive, check=True)
        for path in args.capture:
            mine = Replay(path)
            runners = {args.baseline: Baseline(tree, path)} if args.baseline else {}
            runners["this tree"] = mine
            runs: dict[str, list[dict]] = {name: [] for name in runners}
            for repeat in range(args.repeats):
                for name, runner in runners.items():
                    runs[name].append(runner.once(args.profile and repeat == 0))
            for runner in runners.values():
                if isinstance(runner, Baseline):
                    runner.close()
            columns = {name: _combined(r) for name, r in runs.items()}
            for name, column in columns.items():
                for stage, text in column["profiles"].items():
                    print(f"--- {path} {name}: {stage} (cProfile, by own time) ---\n{text}")
            capture = columns["this tree"]
            print(f"### {path} ({mine.scenario.object})\n{_table(columns)}\nat the capture "
                  f"(wall, not replayed): rendering {capture['render_seconds_at_capture']:.3f} s,"
                  f" hand shapes {capture['shapes_seconds_at_capture']:.3f} s\n")
            estimates = [np.asarray(c["X_H1O"]) for c in columns.values()]
            between = add_s(MeshDistanceModel(mine.mesh), surface_samples(mine.mesh),
                            estimates[-1], estimates[0])
            row = [mine.scenario.object]
            for part in (STAGES[:3], STAGES[3:]):
                row += [f"{sum(c['median'][s]['cpu'] for s in part):.3f}"
                        for c in columns.values()]
            row += [f"{c['add_s_mm']:.3f}" for c in columns.values()]
            row.append(f"{1000 * between:.4f}" if args.baseline else "")
            summary.append("| " + " | ".join(row) + " |")
    names = list(columns)
    print("| object | " + " | ".join(f"perception CPU s {n}" for n in names) + " | "
          + " | ".join(f"localization CPU s {n}" for n in names) + " | "
          + " | ".join(f"ADD-S mm {n}" for n in names) + " | estimates apart (ADD-S mm) |")
    print("|---" * (3 * len(names) + 2) + "|")
    print("\n".join(summary))
    print(f"{args.repeats} repeats interleaved, medians; perception: acquisition, registration "
          f"and filter (not the rendering); load average {os.getloadavg()[0]:.2f} "
          f"{os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    grab = commands.add_parser("capture", help="run the handover to its first look and save it")
    grab.add_argument("--scenario", help="scenario file (default: the default scenario)")
    grab.add_argument("--seed", type=int, help="scenario seed (default: the file's)")
    grab.add_argument("--object", help="registered object (default: the scenario's)")
    grab.add_argument("--out", type=Path, default=Path("out/look.npz"))
    grab.set_defaults(func=capture)
    timing = commands.add_parser("time", help="replay a captured look, timed per stage")
    timing.add_argument("--capture", type=Path, nargs="+", default=[Path("out/look.npz")],
                        help="captures to replay (--serve: the first)")
    timing.add_argument("--repeats", type=int, default=5)
    timing.add_argument("--profile", action="store_true", help="cProfile each stage")
    timing.add_argument("--baseline", help="also replay on this git revision's package")
    timing.add_argument("--serve", action="store_true",
                        help="(for --baseline) one look per stdin line, as JSON")
    timing.set_defaults(func=time_look)
    args = parser.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
