"""Time the whole pose selection (avoidance + Ipopt per candidate + ranking) against Table 2.

For each object: a warm engine (plant and candidates loaded), the lateral
in-hand pose of the first (left) hand, arms at home; the median and the best
of `--repeats` calls of PoseSelectionEngine.select (wall clock,
time.perf_counter) and the median process CPU time; then the same with
solve_rejected=True (Eq. 9 solved for all N candidates, as the paper does),
which is the figure to set against Table 2.

Usage: .venv/bin/python scripts/bench_pose_selection.py [--repeats 7]
"""

import argparse
import time

import numpy as np

from handover_drake.objects import load_object
from handover_drake.pose_selection.system import PoseSelectionConfig, PoseSelectionEngine
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.hands import HandConfig
from handover_drake.station.placement import object_pose_in_hand

TABLE_2 = {  # seconds, Vezzani et al. 2017
    "sugar_box": 3.10,
    "chocolate_pudding_box": 3.10,
    "mustard_bottle": 3.10,
    "little_cup": 7.02,
    "chips_can": 9.45,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    print("| object | N | solved | feasible | paper (s) | median (s) | best (s) | CPU (s) "
          "| all N solved (s) | speed-up (all solved) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, paper in TABLE_2.items():
        model = load_object(name)
        engine = PoseSelectionEngine(model, "left")
        X_H1O = object_pose_in_hand(model, HandConfig(), "left", "lateral")
        walls, cpus = [], []
        for _ in range(args.repeats):
            cpu = time.process_time()
            selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
            cpus.append(time.process_time() - cpu)
            walls.append(selection.seconds)
        median = float(np.median(walls))
        every = PoseSelectionEngine(model, "left", PoseSelectionConfig(solve_rejected=True))
        all_walls = [
            every.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"]).seconds
            for _ in range(args.repeats)
        ]
        all_median = float(np.median(all_walls))
        solved = sum(c.solved for c in selection.candidates)
        feasible = sum(c.feasible for c in selection.candidates)
        print(f"| {name} | {len(selection.candidates)} | {solved} | {feasible} | {paper:.2f} | "
              f"{median:.3f} | {min(walls):.3f} | {float(np.median(cpus)):.3f} | "
              f"{all_median:.3f} | {paper / all_median:.0f}x |")


if __name__ == "__main__":
    main()
