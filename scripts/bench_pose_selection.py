"""Time the whole pose selection (avoidance + Ipopt per candidate + ranking + waypoint IK).

First, the goals of issue 20 per object, held laterally in the first hand (--first-hand,
default left), arms at home: the paper's annotated set and the synthesized set
(PoseSelectionConfig(candidates="synth"), every grasp synthesized, the first hand screened
at that lateral grasp by the selection, as `handover select-pose --candidates synth` does).
For each: the candidates, how many Ipopt solved Eq. 9 for, the selected candidate, the
Eq. 9 cost ||I - R||_F^2 at its pose and at its approach waypoint, and the median and best
wall time (PoseSelection.seconds) and the median process CPU time of `--repeats` calls
after a first, untimed one. Goals: 0.1 s for the paper's 8 candidates, 0.3 s for the
synthesized sets of the sugar box and the chips can.

Then (unless --goals-only) the paper's sets against Table 2: first as it runs (the
avoidance rejects candidates before Eq. 9 is solved), then with solve_rejected=True (Eq. 9
solved for all N candidates, as the paper does), then all N solved with
PoseSelectionConfig(workers=2) (every other candidate in a second process).

With --noise-seeds N, instead: per object and set, the candidates selected for N in-hand
poses perturbed as `handover select-pose --seed 0..N-1` perturbs them, and the mean time.

With --moments, instead: per object, first hand and in-hand grasp (the paper's grasps of
Table 3 with the paper's set; --object-files FILE.yaml ... adds user objects, grasp auto
with the synthesized set), the weight's moment each candidate asks of the second hand's
pinch (N m, the larger of the IK pose and the second arm home for a candidate Ipopt solved,
home alone for the others; the selection run with no limit), the range of the rule's limits
(PoseSelectionEngine.moment_limit, pose_selection.holding), how many candidates ask more
than the former fixed limit (FORMER_LIMIT) and than the rule's, and the pick under each.

With --screen-check, instead: for the synthesized set of each object, every candidate
the Newton pre-solve reaches, the waypoint screen's verdict against Ipopt's own solve of
its approach waypoint (the counts; a screen that drops a waypoint Ipopt solves would
change the selection).

The 1-minute load average is printed before and after: other processes on the machine
slow the figures down.

Usage: .venv/bin/python scripts/bench_pose_selection.py [--repeats 7] [--first-hand left]
       [--objects sugar_box chips_can] [--goals-only] [--noise-seeds N] [--screen-check]
       [--moments [--object-files FILE.yaml ...]]
"""

import argparse
import os
import time
from collections import Counter

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from handover_drake.cli.select_pose import LOCALIZATION_NOISE
from handover_drake.experiments.campaign import PAPER_GRASPS
from handover_drake.grasp.controllers import GRAVITY
from handover_drake.objects import load_object
from handover_drake.pose_selection.config import PoseSelectionConfig
from handover_drake.pose_selection.engine import PoseSelectionEngine, _LazyIk
from handover_drake.pose_selection.first_grasp import first_hand_grasp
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
SYNTH_GOAL = {"sugar_box": 0.3, "chips_can": 0.3}  # s, issue 20
FORMER_LIMIT = {"mustard_bottle": 0.22}
"""N m: the fixed weight-moment limits before pose_selection.holding, per object (its
candidate file's); 0.27 for every other object."""


def engines(names: list[str], first_hand: str, sources: tuple[str, ...] = ("paper", "synth")):
    """(name, source, X_H1O, engine) per object and candidate source: an engine for the
    object held laterally in `first_hand`, its candidates from `source`."""
    for name in names:
        model = load_object(name)
        X_H1O = object_pose_in_hand(model, HandConfig(), first_hand, "lateral")
        for source in sources:
            yield name, source, X_H1O, PoseSelectionEngine(
                model, first_hand, PoseSelectionConfig(candidates=source))


def goals_table(names: list[str], first_hand: str, repeats: int) -> None:
    """The issue 20 table (module docstring): paper and synthesized sets per object."""
    print("| object | candidates | N | Ipopt solves | selected | Eq. 9 cost at the pose "
          "| at the waypoint | median (s) | best (s) | CPU (s) | goal (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, source, X_H1O, engine in engines(names, first_hand):
        engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])  # warm
        selection, median, best, cpu = timed(engine, X_H1O, repeats)
        n = len(selection.candidates)
        goal = SYNTH_GOAL.get(name) if source == "synth" else GOAL.get(n)
        chosen = selection.candidates[selection.selected] if selection.selected >= 0 else None
        print(f"| {name} | {source} | {n} | {sum(c.solved for c in selection.candidates)} "
              f"| {chosen.name if chosen else 'none'} "
              f"| {chosen.orientation_error if chosen else float('nan'):.2e} "
              f"| {selection.waypoint_orientation_error:.2e} "
              f"| {median:.3f} | {best:.3f} | {cpu:.3f} "
              f"| {'-' if goal is None else f'{goal:.1f}'} |")


def timed(engine: PoseSelectionEngine, X_H1O, repeats: int):
    walls, cpus = [], []
    for _ in range(repeats):
        cpu = time.process_time()
        selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
        cpus.append(time.process_time() - cpu)
        walls.append(selection.seconds)
    return selection, float(np.median(walls)), min(walls), float(np.median(cpus))


def noisy_picks(names: list[str], first_hand: str, seeds: int) -> None:
    """The selections under the select-pose --seed perturbations (module docstring)."""
    sigma_p, sigma_r = LOCALIZATION_NOISE
    print("| object | candidates | selected for seeds 0.. | mean (s) |")
    print("|---|---|---|---|")
    for name, source, X_grasp, engine in engines(names, first_hand):
        picks, seconds = [], []
        for seed in range(seeds):
            rng = np.random.default_rng(seed)
            X_H1O = RigidTransform(RollPitchYaw(rng.normal(0.0, sigma_r, 3)),
                                   rng.normal(0.0, sigma_p, 3)) @ X_grasp
            selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
            picks.append(selection.candidates[selection.selected].name
                         if selection.selected >= 0 else "none")
            seconds.append(selection.seconds)
        print(f"| {name} | {source} | {' '.join(picks)} | {np.mean(seconds):.3f} |")


def moments_table(names: list[str], files: list[str]) -> None:
    """The weight's moments against the former and the rule's limits (module docstring)."""
    print("| object | first hand | grasp | set | N | moments asked (N m) | rule's limits (N m) "
          "| over the former limit | over the rule's | pick, former limit | pick, rule |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    rows = [(load_object(name), grasp) for name in names for grasp in PAPER_GRASPS[name]]
    rows += [(load_object(path), "auto") for path in files]
    for model, grasp in rows:
        for hand in ("left", "right"):
            X_H1O = (first_hand_grasp(model, hand)[0] if grasp == "auto"
                     else object_pose_in_hand(model, HandConfig(), hand, grasp))
            engine = PoseSelectionEngine(model, hand, PoseSelectionConfig(
                candidates="synth" if grasp == "auto" else "paper"))
            rule = engine.moment_limit.copy()
            former = np.full_like(rule, FORMER_LIMIT.get(model.name, 0.27))
            picks = {}
            for label, limit in (("none", np.inf), ("former", former), ("rule", rule)):
                engine.moment_limit = np.broadcast_to(limit, rule.shape).copy()
                selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
                picks[label] = (selection.candidates[selection.selected].name
                                if selection.selected >= 0 else "none")
                if label == "none":
                    unlimited = selection
            engine.moment_limit = rule
            q_home = engine.chain.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])
            weight = model.spec.mass * GRAVITY
            asked = weight * np.abs(engine.home_moment_arms(q_home))
            for r in unlimited.candidates:
                if r.solved and np.isfinite(asked[r.index]):
                    asked[r.index] = weight * engine.gravity_moment_arm(r.index, [r.q, q_home])
            seen = np.isfinite(asked)
            print(f"| {model.name} | {hand} | {grasp} | {'synth' if grasp == 'auto' else 'paper'} "
                  f"| {len(rule)} | {np.min(asked[seen]):.3f}-{np.max(asked[seen]):.3f} "
                  f"| {np.nanmin(rule):.3f}-{np.nanmax(rule):.3f} "
                  f"| {int(np.sum(asked[seen] > former[seen]))} "
                  f"| {int(np.sum(asked[seen] > rule[seen]))} | {picks['former']} "
                  f"| {picks['rule']} |", flush=True)


def screen_check(names: list[str], first_hand: str) -> None:
    """The waypoint screen against Ipopt's waypoint solves (module docstring)."""
    print("| object | pre-solved | screen keeps, Ipopt solves | keeps, Ipopt fails "
          "| drops, Ipopt fails | drops, Ipopt solves |")
    print("|---|---|---|---|---|---|")
    for name, _, X_H1O, engine in engines(names, first_hand, ("synth",)):
        frames = engine._frames(X_H1O)
        boxes_H1 = engine.first_hand_boxes(X_H1O)
        collide, reaches = engine._avoid(frames, boxes_H1)
        q_home = engine.chain.chain_from_arms(HOME_ARM["first"], HOME_ARM["second"])
        lazy = _LazyIk(engine, X_H1O, frames, boxes_H1, collide, reaches, q_home)
        kept = [r for r in lazy.results if r.feasible]
        counts = Counter(
            (bool(keep), engine._solve_approach(r)[0].converged)
            for r, keep in zip(kept, engine._waypoint_screen(kept), strict=True))
        print(f"| {name} | {len(kept)} | {counts[True, True]} | {counts[True, False]} "
              f"| {counts[False, False]} | {counts[False, True]} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--first-hand", choices=("left", "right"), default="left")
    parser.add_argument("--objects", nargs="+", choices=list(TABLE_2), default=list(TABLE_2))
    parser.add_argument("--goals-only", action="store_true",
                        help="only the issue 20 table (paper and synthesized sets)")
    parser.add_argument("--noise-seeds", type=int, default=0,
                        help="only the selections under perturbed poses (module docstring)")
    parser.add_argument("--screen-check", action="store_true",
                        help="only the waypoint screen against Ipopt (module docstring)")
    parser.add_argument("--moments", action="store_true",
                        help="only the weight's moments against the limits (module docstring)")
    parser.add_argument("--object-files", nargs="+", default=[],
                        help="with --moments, object YAML files too (grasp auto, synth set)")
    args = parser.parse_args()
    print(f"load average (1 min) before: {os.getloadavg()[0]:.2f}, cores: {os.cpu_count()}")
    if args.moments:
        moments_table(args.objects, args.object_files)
        print(f"load average (1 min) after: {os.getloadavg()[0]:.2f}")
        return
    if args.screen_check:
        screen_check(args.objects, args.first_hand)
        return
    if args.noise_seeds:
        noisy_picks(args.objects, args.first_hand, args.noise_seeds)
        print(f"load average (1 min) after: {os.getloadavg()[0]:.2f}")
        return
    goals_table(args.objects, args.first_hand, args.repeats)
    print(f"load average (1 min) after the goals: {os.getloadavg()[0]:.2f}")
    if args.goals_only:
        return
    print("| object | N | rejected | feasible | selected | paper (s) | skip rejected: median (s) "
          "| best (s) | CPU (s) | all N solved: median (s) | best (s) | CPU (s) "
          "| all N, 2 workers: median (s) | best (s) | goal (s) | speed-up (all solved) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in args.objects:
        paper = TABLE_2[name]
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
