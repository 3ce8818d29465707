"""Time the whole pose selection (avoidance + Ipopt per candidate + ranking + waypoint IK).

For each object: a warm engine (plant, candidates and their touching angles
loaded), the lateral in-hand pose of the first hand (--first-hand, default
left), arms at home; the median and the best of `--repeats` calls of
PoseSelectionEngine.select (wall clock, time.perf_counter) and the median
process CPU time, first as it runs (the avoidance rejects candidates before
Eq. 9 is solved), then with solve_rejected=True (Eq. 9 solved for all N
candidates, as the paper does: the figure to set against Table 2). Both
include the avoidance, the ranking and the waypoint solve of the selected
candidate. Last, all N solved again with PoseSelectionConfig(workers=2)
(every other candidate in a second process; identical results). The
1-minute load average is printed before and after: other processes on the
machine slow the figures down.

Goal (issue 6): at most 0.1 s for 8 candidates and 0.3 s for 24 on 2 cores.

Usage: .venv/bin/python scripts/bench_pose_selection.py [--repeats 7] [--first-hand left]
"""

import argparse
import os
import time

import numpy as np

from handover_drake.objects import load_object
from handover_drake.pose_selection.config import PoseSelectionConfig
from handover_drake.pose_selection.engine import PoseSelectionEngine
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
GOAL = {8: 0.1, 24: 0.3}


def timed(engine: PoseSelectionEngine, X_H1O, repeats: int):
    walls, cpus = [], []
    for _ in range(repeats):
        cpu = time.process_time()
        selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        cpus.append(time.process_time() - cpu)
        walls.append(selection.seconds)
    return selection, float(np.median(walls)), min(walls), float(np.median(cpus))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--first-hand", choices=("left", "right"), default="left")
    args = parser.parse_args()
    print(f"load average (1 min) before: {os.getloadavg()[0]:.2f}, cores: {os.cpu_count()}")
    print("| object | N | rejected | feasible | selected | paper (s) | skip rejected: median (s) "
          "| best (s) | CPU (s) | all N solved: median (s) | best (s) | CPU (s) "
          "| all N, 2 workers: median (s) | best (s) | goal (s) | speed-up (all solved) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, paper in TABLE_2.items():
        model = load_object(name)
        X_H1O = object_pose_in_hand(model, HandConfig(), args.first_hand, "lateral")
        engine = PoseSelectionEngine(model, args.first_hand)
        selection, median, best, cpu = timed(engine, X_H1O, args.repeats)
        every = PoseSelectionEngine(
            model, args.first_hand, PoseSelectionConfig(solve_rejected=True)
        )
        _, all_median, all_best, all_cpu = timed(every, X_H1O, args.repeats)
        pair = PoseSelectionEngine(
            model, args.first_hand, PoseSelectionConfig(solve_rejected=True, workers=2)
        )
        _, pair_median, pair_best, _ = timed(pair, X_H1O, args.repeats)
        n = len(selection.candidates)
        rejected = sum(not c.solved for c in selection.candidates)
        feasible = sum(c.feasible for c in selection.candidates)
        goal = f"{GOAL[n]:.1f}" if n in GOAL else "-"
        print(f"| {name} | {n} | {rejected} | {feasible} | {selection.selected} | {paper:.2f} | "
              f"{median:.3f} | {best:.3f} | {cpu:.3f} | {all_median:.3f} | {all_best:.3f} | "
              f"{all_cpu:.3f} | {pair_median:.3f} | {pair_best:.3f} | {goal} | "
              f"{paper / all_median:.0f}x |")
    print(f"load average (1 min) after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
