"""The localizer's free space on the station's own clouds: vision alone against vision with
the first hand's palm and the space behind it (localization.mupf, station.hands.behind_palm).

For each object and in-hand grasp of Tables 1 and 3, the campaign's first --trials trials (its
seeds, realistic noise, stabilization on) run until the first acquisition is localized. The
cloud the localizer got is then localized again, with the scenario's filter settings and
seed, with and without the free space. Per cell: the ADD-S against the true pose, and how
deep (mm) the estimate and the true pose reach into the free space. Prints a markdown table
and writes it to out/bench_free_space.md.

Run: .venv/bin/python scripts/bench_free_space.py [--trials 3] [--workers 2]
"""

import argparse
import concurrent.futures
import os
from pathlib import Path

import numpy as np

from handover_drake.experiments.campaign import PAPER_GRASPS, REALISTIC_SCENARIO, TrialSpec


def first_acquisition(spec: TrialSpec) -> dict:
    """The localizer's cloud and the true X_H1O at the trial's first pose selection, and the
    distances of both estimates."""
    from pydrake.systems.analysis import Simulator

    from handover_drake.grasp.gmm import DEFAULT_GMM, GraspGMM
    from handover_drake.grasp.wiring import set_grasp_start
    from handover_drake.handover.pipeline import build_handover
    from handover_drake.localization.model import MeshDistanceModel, surface_samples
    from handover_drake.localization.mupf import MemoryUnscentedParticleFilter
    from handover_drake.localization.views import add_s
    from handover_drake.scenario import load_scenario

    scenario = load_scenario(
        REALISTIC_SCENARIO, object=spec.object, grasp=spec.grasp, seed=spec.seed
    )
    setup = build_handover(scenario, gmm=GraspGMM.load(DEFAULT_GMM))
    simulator = Simulator(setup.diagram)
    root = simulator.get_mutable_context()
    set_grasp_start(setup.station, setup.station.plant.GetMyMutableContextFromRoot(root), 0.0)
    simulator.Initialize()
    t, state = 0.0, setup.supervisor_state(root)
    while t < 10.0 and (state.perception is None or "selection" not in state.perception.record):
        t += 0.1
        simulator.AdvanceTo(t)
        state = setup.supervisor_state(root)
    if state.perception is None:
        return {"spec": spec, "reason": f"no acquisition by {t:.1f} s ({state.stage.name})"}
    localizer = setup.localizer
    cloud = np.asarray(localizer.GetInputPort("cloud").Eval(
        localizer.GetMyContextFromRoot(root))).reshape(-1, 3)
    cloud = cloud[np.isfinite(cloud).all(axis=1)]
    X_true = state.perception.record["X_H1O_true"].GetAsMatrix4()
    model = setup.station.object_model
    distances = MeshDistanceModel(model.mesh)
    mupf = MemoryUnscentedParticleFilter(distances, scenario.localization)
    samples = surface_samples(model.mesh)
    space = localizer.free_space

    def depth(X: np.ndarray) -> float:
        return space.penetration(samples @ X[:3, :3].T + X[:3, 3])

    row = {"spec": spec, "reason": "", "truth_depth": depth(X_true)}
    for name, hand in (("vision", None), ("free_space", space)):
        X = mupf.localize(cloud, np.random.default_rng(scenario.seed), None, hand).X_CO
        row[f"{name}_add_s"] = add_s(distances, samples, X, X_true)
        row[f"{name}_depth"] = depth(X)
    return row


def cell_row(rows: list[dict]) -> str:
    def stat(key: str) -> str:
        values = 1000 * np.array([r[key] for r in rows])
        return f"{np.median(values):.1f} / {values.max():.1f}"

    spec = rows[0]["spec"]
    return (f"| {spec.object} | {spec.grasp} | {len(rows)} | {stat('vision_add_s')} | "
            f"{stat('free_space_add_s')} | {stat('vision_depth')} | {stat('free_space_depth')} | "
            f"{stat('truth_depth')} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=3, help="trials per cell (default 3)")
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    parser.add_argument("--out", type=Path, default=Path("out/bench_free_space.md"))
    args = parser.parse_args()
    if args.trials < 1 or args.workers < 1:
        parser.error("--trials and --workers must be at least 1")
    specs = [TrialSpec(obj, grasp, "a", True, k)
             for obj, grasps in PAPER_GRASPS.items() for grasp in grasps
             for k in range(args.trials)]
    load = os.getloadavg()[0]
    with concurrent.futures.ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(first_acquisition, specs))
    lines = [
        f"The free space on the station's clouds: realistic noise, the campaign's first "
        f"{args.trials} seeds per cell, {args.workers} workers (load average {load:.1f} at "
        "start). Median / largest, mm.",
        "",
        "| object | grasp | trials | ADD-S, vision | ADD-S, free space | depth, vision | "
        "depth, free space | depth, true pose |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for obj, grasps in PAPER_GRASPS.items():
        for grasp in grasps:
            rows = [r for r in results if (r["spec"].object, r["spec"].grasp) == (obj, grasp)]
            done = [r for r in rows if not r["reason"]]
            lines.append(cell_row(done) if done else f"| {obj} | {grasp} | 0 | - | - | - | - | - |")
            lines += [f"  {r['spec'].object} {r['spec'].grasp} seed {r['spec'].seed}: "
                      f"{r['reason']}" for r in rows if r["reason"]]
    table = "\n".join(lines) + "\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table)
    print(table)


if __name__ == "__main__":
    main()
