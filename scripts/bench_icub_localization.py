"""In-hand localization under the icub noise profile (issue 22): where its error comes from.

For each object and seed, the handover under the profile runs to its first look
(scripts/profile_look.py capture, cached in --captures), and the look is replayed as the
Diagram computes it: acquisition, hand registration, hand filter, then the scenario's MUPF
given the camera's origin (the InHandLocalizer's call), and the supervisor's gate. The
error is split in two, each as ADD-S (mm):

- cloud: the estimate against where the object truly is in the cloud's own frame, i.e.
  the true X_CO carried by the same believed transforms and registration shift that carried
  the points (the part a localization can fix; ADD-S is the same in the camera frame);
- H1: the estimate against the simulator's X_H1O, the figure the campaigns report; it adds
  what the camera calibration left after the registration (frame: that part alone, the
  cloud's truth against the simulator's; its rotation, and its offset at the hand's origin).

The gate's verdict is the supervisor's (handover.system), and the confusion counts good
(H1 error at most --good mm) and bad (more than --bad mm) estimates accepted or rejected.

    PYTHONPATH=$PWD .venv/bin/python scripts/bench_icub_localization.py \
        [--objects ...] [--seeds 1 2 3] [--captures out/icub_looks] [--out out/icub_loc.md]
"""

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ICUB = Path(__file__).resolve().parent.parent / "handover_drake/experiments/icub.scenario.yaml"
PROFILE_LOOK = Path(__file__).resolve().parent / "profile_look.py"


def capture(directory: Path, name: str, seed: int, scenario: Path) -> Path | None:
    """The look's capture of `name` at `seed` under `scenario`, made once; None when the
    handover never looks (its first grasp failed)."""
    path = directory / f"{scenario.stem}_{name}_{seed}.npz"
    missing = path.with_suffix(".none")
    if not path.is_file() and not missing.is_file():
        directory.mkdir(parents=True, exist_ok=True)
        done = subprocess.run([sys.executable, str(PROFILE_LOOK), "capture", "--scenario",
                               str(scenario), "--seed", str(seed), "--object", name, "--out",
                               str(path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        if done.returncode:
            missing.touch()
    return path if path.is_file() else None


def replay(path: Path, scenario_path: Path | None = None) -> dict:
    """One capture's look: the errors (m), the localizer's and the gate's distances (m), the
    gate's verdict and the cloud's noise scale."""
    from pydrake.math import RigidTransform, RotationMatrix

    from handover_drake.handover.pipeline import camera_origin
    from handover_drake.localization.gate import judge
    from handover_drake.localization.model import MeshDistanceModel, surface_samples
    from handover_drake.localization.mupf import MemoryUnscentedParticleFilter, split_finite
    from handover_drake.localization.views import add_s
    from handover_drake.objects import load_object
    from handover_drake.perception.acquisition import acquire
    from handover_drake.perception.cloud_filter import filter_cloud
    from handover_drake.perception.registration import register_cloud
    from handover_drake.scenario import load_scenario
    from handover_drake.station.hand_shapes import HandShapes
    from handover_drake.station.icub import controlled_joints
    from handover_drake.station.noise import draw_noise

    data = np.load(path)
    scenario = load_scenario(str(scenario_path or data["scenario"]), seed=int(data["seed"]),
                             object=str(data["object"]))

    def shapes(name: str) -> HandShapes:
        fields = ("box_poses", "box_half_extents", "capsule_starts", "capsule_ends",
                  "capsule_radii", "sphere_centers", "sphere_radii")
        return HandShapes(frame=str(data[f"{name}.frame"]),
                          **{f: data[f"{name}.{f}"] for f in fields})

    perception = scenario.perception
    mesh = load_object(scenario.object).mesh
    model = MeshDistanceModel(mesh)
    samples = surface_samples(mesh)
    cloud = acquire(data["xyzs"].T, data["rgbs"].T, data["X_WC"], data["X_WH1"],
                    perception.acquisition)
    clock = time.process_time()
    cloud = register_cloud(cloud, shapes("registration_shapes"), perception.registration)
    registration_cpu = time.process_time() - clock
    cloud = filter_cloud(cloud, perception.cloud_filter, scenario.first_hand,
                         shapes("filter_shapes"))
    if not cloud.ok:
        return {"object": scenario.object, "seed": scenario.seed, "failure": cloud.reason}
    points = split_finite(cloud.points)[0]
    free = shapes("free_space") if scenario.localization.free_space else None
    X_WCb, X_WH1 = RigidTransform(data["X_WC"]), RigidTransform(data["X_WH1"])
    viewpoint = camera_origin(cloud, X_WCb, X_WH1)
    mupf = MemoryUnscentedParticleFilter(model, scenario.localization)
    found = mupf.localize(points, np.random.default_rng(scenario.seed), None, free, viewpoint)
    X_CCb = draw_noise(scenario.noise, scenario.seed, controlled_joints()).X_CCb
    # A camera point p_C is put at X_reg X_H1W X_WCb p_C in the cloud (X_reg the
    # registration's motion); the object truly is at X_CO = X_CCb X_CbW X_WH1 X_H1O_true.
    X_reg = RigidTransform(RotationMatrix(cloud.hand_rotation), cloud.hand_shift)
    X_cloud_C = X_reg @ X_WH1.inverse() @ X_WCb
    X_CO = X_CCb @ X_WCb.inverse() @ X_WH1 @ RigidTransform(data["X_H1O_true"])
    X_cloud_O = (X_cloud_C @ X_CO).GetAsMatrix4()
    E = data["X_H1O_true"] @ np.linalg.inv(X_cloud_O)  # cloud frame -> true H1
    gate = scenario.perception_gate
    verdict = judge(found.mean_distance, cloud.points, found.X_CO, model,
                    gate.max_mean_distance, gate.noise_ratio, cloud.indices,
                    scenario.camera.width)
    return {
        "object": scenario.object,
        "seed": scenario.seed,
        "cloud": add_s(model, samples, found.X_CO, X_cloud_O),
        "h1": add_s(model, samples, found.X_CO, data["X_H1O_true"]),
        "frame": add_s(model, samples, X_cloud_O, data["X_H1O_true"]),
        "mean_distance": found.mean_distance,
        "fit": verdict.fit_distance,
        "limit": verdict.limit,
        "noise": verdict.noise,
        "accepted": verdict.ok,
        "points": len(points),
        "shift_mm": 1000 * np.linalg.norm(cloud.hand_shift),
        "registered": not cloud.registration_note,
        "registration_cpu": registration_cpu,
        "note": cloud.registration_note,
        "rotation_deg": float(np.degrees(RotationMatrix(E[:3, :3]).ToAngleAxis().angle())),
        "at_hand_mm": 1000 * float(np.linalg.norm(E[:3, 3])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=None, help="default: all registered")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--scenario", type=Path, default=ICUB)
    parser.add_argument("--replay-scenario", type=Path, default=None,
                        help="replay the looks with this scenario's perception, localization "
                        "and gate (default: the captured one)")
    parser.add_argument("--captures", type=Path, default=Path("out/icub_looks"))
    parser.add_argument("--good", type=float, default=10.0, help="good: H1 ADD-S at most (mm)")
    parser.add_argument("--bad", type=float, default=10.0, help="bad: H1 ADD-S above (mm)")
    parser.add_argument("--out", type=Path, default=Path("out/icub_localization.md"))
    args = parser.parse_args()
    from handover_drake.objects import registered_objects

    names = args.objects or registered_objects()
    unknown = sorted(set(names) - set(registered_objects()))
    if unknown:
        parser.error(f"--objects: unknown {', '.join(unknown)}; give registered names "
                     f"({', '.join(registered_objects())})")
    rows, results = [], []
    for name in names:
        for seed in args.seeds:
            path = capture(args.captures, name, seed, args.scenario)
            if path is None:
                rows.append(f"| {name} | {seed} | no look (the first grasp failed) |")
                print(rows[-1], flush=True)
                continue
            r = replay(path, args.replay_scenario)
            if "failure" in r:
                rows.append(f"| {name} | {seed} | no cloud: {r['failure']} |")
                print(rows[-1], flush=True)
                continue
            results.append(r)
            note = "" if r["registered"] else " (failed)"
            line = (f"| {name} | {seed} | {r['points']} | {r['shift_mm']:.1f}{note} | "
                    f"{r['registration_cpu']:.2f} | {1000 * r['cloud']:.2f} | "
                    f"{1000 * r['frame']:.2f} | {r['rotation_deg']:.1f} | {r['at_hand_mm']:.1f} | "
                    f"{1000 * r['h1']:.2f} | "
                    f"{1000 * r['mean_distance']:.2f} | {1000 * r['fit']:.2f} | "
                    f"{1000 * r['noise']:.2f} | {1000 * r['limit']:.2f} | "
                    f"{'accept' if r['accepted'] else 'reject'} |")
            rows.append(line)
            print(line, r["note"], flush=True)
    if not results:
        sys.exit("no look was localized (every handover's first grasp failed or gave no cloud)")
    h1 = np.array([r["h1"] for r in results]) * 1000
    accepted = np.array([r["accepted"] for r in results])
    good, bad = h1 <= args.good, h1 > args.bad
    summary = [
        f"| **median** | | | | {np.median([r['registration_cpu'] for r in results]):.2f} | "
        f"{1000 * np.median([r['cloud'] for r in results]):.2f} | "
        f"{1000 * np.median([r['frame'] for r in results]):.2f} | "
        f"{np.median([r['rotation_deg'] for r in results]):.1f} | "
        f"{np.median([r['at_hand_mm'] for r in results]):.1f} | {np.median(h1):.2f} | "
        f"{1000 * np.median([r['mean_distance'] for r in results]):.2f} | "
        f"{1000 * np.median([r['fit'] for r in results]):.2f} | "
        f"{1000 * np.median([r['noise'] for r in results]):.2f} | | "
        f"{int(accepted.sum())} of {len(results)} accepted |",
    ]
    confusion = [
        f"| gate | accepted, good (H1 <= {args.good:g} mm) | accepted, bad (> {args.bad:g} mm) "
        "| rejected, good | rejected, bad |",
        "|---|---|---|---|---|",
        f"| {args.scenario.stem} | {int((accepted & good).sum())} | {int((accepted & bad).sum())} "
        f"| {int((~accepted & good).sum())} | {int((~accepted & bad).sum())} |",
    ]
    table = "\n".join([
        f"Captures of {args.scenario.name}, replayed with "
        f"{(args.replay_scenario or args.scenario).name}; seeds "
        f"{' '.join(map(str, args.seeds))}; ADD-S mm; load average {os.getloadavg()[0]:.1f}.",
        "",
        "| object | seed | cloud points | hand shift mm | registration CPU s "
        "| error in the cloud | frame error | frame rotation deg | frame offset at hand mm "
        "| error in H1 | localizer mean distance mm | gate fit mm | cloud noise mm "
        "| gate limit mm | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        *rows, *summary, "", *confusion])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table + "\n")
    print(table)


if __name__ == "__main__":
    main()
