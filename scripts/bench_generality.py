"""Everyday objects from their meshes alone: make them, then synthesize their grasps.

Makes 22 object meshes of YCB-like sizes and masses (docs/references.md, "Grasp synthesis
from a mesh"): boxes of several aspect ratios (some flat), tall and short cylinders, a mug
with a handle, a bottle with a neck, an L-shaped tool, round fruit, and two objects wider
than the hand. Each mesh is turned by a random rotation and moved by a random offset of up
to 5 cm (seeded), so that no frame follows a convention, and written as STL, PLY or OBJ in
turn with an object YAML in the documented schema (objects.ObjectSpec; no symmetry, as the
frame is arbitrary) into OUT_DIR.

Then, per object: the one-line reason it cannot be handed over, if any
(synthesis.cannot_hand_over); otherwise the grasps synthesized for each hand
(synthesis.synthesize: its seeds and the candidates left), and for each first hand the
first grasp chosen (first_grasp.choose_first_grasp) with the number of the other hand's
candidates that pass the pose selection's screens before IK with it
(first_grasp.screened_counts); wall times of both (time.perf_counter). The 1-minute load
average is printed before and after: other processes slow the times down.

With --handover, each object that can be handed over then runs the full handover, one
`handover run --object FILE --grasp auto --first-hand HAND --json` process at a time (never
in parallel), with each first hand of --first-hands and each noise of --noise: "none" (the
default scenario) and "realistic" (handover_drake/experiments/realistic.scenario.yaml, the
campaigns' noise, --seed N + trial). Per run: success, the failure reason, the second
hand's candidates synthesized / through the screens at the auto first grasp (as in the
first table), the pose selection's wall time
in the run and the run's wall time; then per noise the successes with the Wilson 95 %
interval (experiments.stats.wilson_interval).

With --selection-times, first the pose selection's wall time (PoseSelection.seconds, the
best of 3 selects after a first one) for the sugar box and the chips can held laterally in
the left hand, with the paper's candidates and with the synthesized set (goals: 0.1 s for
the paper's 8, 0.3 s for the synthesized sets), with the 1-minute load average.

With --save DIR, each handover run's JSON (selected candidate, second grasps, history) is
written to DIR/OBJECT_HAND_NOISE.json for diagnosis. With --reuse DIR (the --save of another
code base, same seed), a run that needed no retry there is first simulated for REUSE_UNTIL
seconds here: when its pose selection picks the same candidate, the rest of the simulation
is the same and the saved result is reused (marked in the table); else it runs whole.
--runs-only skips the synthesis table (the objects that cannot be handed over are still
refused first).

Usage: .venv/bin/python scripts/bench_generality.py OUT_DIR [--seed 0] [--only OBJECT ...]
       [--runs-only] [--handover [--first-hands left right] [--noise none realistic]
       [--save DIR] [--reuse DIR]] [--selection-times]
"""

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from handover_drake.experiments.stats import wilson_interval
from handover_drake.objects import load_object
from handover_drake.pose_selection.config import PoseSelectionConfig
from handover_drake.pose_selection.engine import PoseSelectionEngine
from handover_drake.pose_selection.first_grasp import choose_first_grasp, first_grasps
from handover_drake.pose_selection.synthesis import (
    SynthesisConfig,
    cannot_hand_over,
    synthesize,
)
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.hands import HandConfig
from handover_drake.station.placement import object_pose_in_hand

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = {"none": REPO / "models/scenarios/default.scenario.yaml",
             "realistic": REPO / "handover_drake/experiments/realistic.scenario.yaml"}

FORMATS = ("stl", "ply", "obj")
MAX_OFFSET = 0.05  # m, of the mesh frame from the object


def box(x: float, y: float, z: float) -> Callable[[], trimesh.Trimesh]:
    return lambda: trimesh.creation.box((x, y, z))


def cylinder(radius: float, height: float) -> Callable[[], trimesh.Trimesh]:
    return lambda: trimesh.creation.cylinder(radius=radius, height=height, sections=48)


def revolved(profile: list[tuple[float, float]]) -> Callable[[], trimesh.Trimesh]:
    """A solid of revolution about z from (radius, z) points, bottom axis to top axis."""
    return lambda: trimesh.creation.revolve(np.array(profile), sections=48)


def mug() -> trimesh.Trimesh:
    """A 72 mm cup 90 mm tall with 5 mm walls and a 6 mm base, and a C-shaped handle."""
    cup = revolved([(0.0, 0.0), (0.036, 0.0), (0.036, 0.09), (0.031, 0.09), (0.031, 0.006),
                    (0.0, 0.006)])()
    bars = [((0.034, 0.065), (0.02, 0.03)), ((0.034, 0.065), (0.06, 0.07)),
            ((0.055, 0.065), (0.02, 0.07))]
    handle = [trimesh.creation.box(
        (x[1] - x[0], 0.012, z[1] - z[0]),
        trimesh.transformations.translation_matrix((np.mean(x), 0.0, np.mean(z))))
        for x, z in bars]
    return trimesh.util.concatenate([cup, *handle])


def l_tool() -> trimesh.Trimesh:
    """A 160 mm bar 20 x 30 mm with a 90 mm head across its end (a square, a wrench)."""
    bar = trimesh.creation.box((0.02, 0.03, 0.16))
    head = trimesh.creation.box(
        (0.02, 0.09, 0.03), trimesh.transformations.translation_matrix((0.0, 0.03, 0.065)))
    return trimesh.util.concatenate([bar, head])


def fruit(radius: float, stretch: float = 1.0) -> Callable[[], trimesh.Trimesh]:
    def make() -> trimesh.Trimesh:
        sphere = trimesh.creation.icosphere(subdivisions=3, radius=radius)
        sphere.apply_scale((1.0, 1.0, stretch))
        return sphere

    return make


@dataclasses.dataclass
class Everyday:
    name: str
    shape: str
    mesh: Callable[[], trimesh.Trimesh]
    mass: float  # kg
    friction: float = 0.8
    rgba: tuple = (0.7, 0.5, 0.3, 1.0)


OBJECTS = [
    Everyday("cracker_box", "box 1:2.6:3.5", box(0.06, 0.158, 0.21), 0.411),
    Everyday("sugar_pack", "box 1:2.3:4.6", box(0.038, 0.089, 0.175), 0.514),
    Everyday("pudding_box", "box 1:3.1:2.5", box(0.035, 0.11, 0.089), 0.187),
    Everyday("gelatin_box", "flat box", box(0.028, 0.085, 0.073), 0.097),
    Everyday("tea_carton", "box 1:1.8:3.6", box(0.042, 0.075, 0.15), 0.15),
    Everyday("cd_case", "flat box", box(0.012, 0.125, 0.142), 0.11, 0.5),
    Everyday("foam_brick", "box 1:1.5:1", box(0.05, 0.075, 0.05), 0.028, 1.0),
    Everyday("meat_can", "box 1:1.9:1.6", box(0.05, 0.097, 0.082), 0.37),
    Everyday("cube_block", "cube", box(0.05, 0.05, 0.05), 0.09),
    Everyday("chips_tube", "tall cylinder", cylinder(0.0375, 0.25), 0.205),
    Everyday("soup_can", "cylinder", cylinder(0.033, 0.101), 0.349),
    Everyday("tuna_can", "short wide cylinder", cylinder(0.0425, 0.033), 0.171),
    Everyday("spray_can", "tall cylinder", cylinder(0.026, 0.2), 0.3),
    Everyday("marker", "thin cylinder", cylinder(0.009, 0.12), 0.016),
    Everyday("jam_jar", "short cylinder", cylinder(0.03, 0.07), 0.2, 0.6),
    Everyday("mug", "mug with handle", mug, 0.118),
    Everyday("bottle", "bottle with neck", revolved([
        (0.0, 0.0), (0.03, 0.0), (0.03, 0.14), (0.012, 0.17), (0.012, 0.2), (0.0, 0.2)]), 0.45),
    Everyday("l_square", "L-shaped tool", l_tool, 0.2),
    Everyday("plum", "small round fruit", fruit(0.03), 0.1, 0.6),
    Everyday("lemon", "elongated fruit", fruit(0.027, 1.25), 0.029, 0.6),
    Everyday("coffee_can", "wide cylinder", cylinder(0.051, 0.14), 0.414),
    Everyday("wood_block", "wide box", box(0.085, 0.085, 0.2), 0.729),
]


def write_objects(out_dir: Path, rng: np.random.Generator) -> list[Path]:
    """Each object's mesh in a random frame and its YAML; returns the YAML paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, obj in enumerate(OBJECTS):
        mesh = obj.mesh()
        mesh.apply_translation(-mesh.bounds.mean(axis=0))
        X = np.eye(4)
        X[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        X[:3, 3] = rng.uniform(-MAX_OFFSET, MAX_OFFSET, 3)
        mesh.apply_transform(X)
        mesh_file = f"{obj.name}.{FORMATS[k % len(FORMATS)]}"
        mesh.export(out_dir / mesh_file)
        rgba = ", ".join(f"{c:g}" for c in obj.rgba)
        path = out_dir / f"{obj.name}.yaml"
        path.write_text(
            f"# {obj.shape}; written by scripts/bench_generality.py (random frame)\n"
            f"name: {obj.name}\nmesh: {mesh_file}\nmass: {obj.mass}\n"
            f"friction: {obj.friction}\nrgba: [{rgba}]\n")
        paths.append(path)
    return paths


def candidate_counts(model, first_hand: str) -> str:
    """The second hand's candidates synthesized / through the pose selection's screens
    before IK at the auto first grasp ("-" when there is none)."""
    engine = PoseSelectionEngine(model, first_hand, PoseSelectionConfig(candidates="synth"))
    first = first_grasps(model, first_hand, engine.config.hand, engine.config.avoidance,
                         SynthesisConfig())
    index, counts = choose_first_grasp(engine, first)
    return f"{len(engine.candidates.candidates)} / {counts[index] if index >= 0 else '-'}"


def run_handover(path: Path, first_hand: str, noise: str, seed: int,
                 max_time: float | None = None) -> dict:
    """One `handover run --json` in its own process (waited for), `max_time` simulated seconds
    at most (None: the whole run): its JSON, or the exit code and the last line of stderr
    when it printed none."""
    command = [sys.executable, "-m", "handover_drake.cli", "run", "--scenario",
               str(SCENARIOS[noise]), "--object", str(path), "--grasp", "auto",
               "--first-hand", first_hand, "--seed", str(seed), "--json"]
    if max_time is not None:
        command += ["--max-time", str(max_time)]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, cwd=REPO)
    wall = time.perf_counter() - start
    try:
        result = json.loads(done.stdout)
    except json.JSONDecodeError:
        lines = done.stderr.strip().splitlines() or [""]
        result = {"success": False, "failure_reason": f"exit {done.returncode}: {lines[-1]}"}
    result["bench_wall"] = wall
    return result


REUSE_UNTIL = 3.0
"""Simulated seconds a --reuse run is simulated to learn its first pose selection (the
first look ends near 2.3 s)."""


def reused_or_run(path: Path, first_hand: str, noise: str, seed: int,
                  saved: Path | None) -> dict:
    """The run's JSON: with a saved run of the same case in `saved` that needed no retry,
    this code's first REUSE_UNTIL seconds, and when its selection picks the saved run's
    candidate the rest is the same simulation, so the saved result stands ("reused": True);
    otherwise (or without `saved`) the whole run."""
    file = None if saved is None else saved / f"{path.stem}_{first_hand}_{noise}.json"
    if file is not None and file.exists():
        before = json.loads(file.read_text())
        if not before.get("retries") and before.get("selected_candidate") is not None:
            start = run_handover(path, first_hand, noise, seed, REUSE_UNTIL)
            if start.get("selected_candidate") == before["selected_candidate"]:
                return {**before, "reused": True, "bench_wall": start["bench_wall"]}
    return run_handover(path, first_hand, noise, seed)


def handovers(objects: list[tuple[Everyday, Path]], hands: list[str], noises: list[str],
              seed: int, counted: dict[tuple[str, str], str], save: Path | None = None,
              reuse: Path | None = None) -> None:
    """The handover table and the success counts per noise (module docstring); `counted`:
    :func:`candidate_counts` by object name and first hand; each run's JSON into
    save/OBJECT_HAND_NOISE.json when `save` is given, saved runs in `reuse` reused where
    the pick is the same (:func:`reused_or_run`)."""
    print(f"\nload average (1 min) before the handovers: {os.getloadavg()[0]:.2f}")
    print("| object | first hand | noise | success | failure | candidates synthesized / "
          "screened | selection (s) | run wall (s) |")
    print("|---|---|---|---|---|---|---|---|")
    tally = {noise: [0, 0] for noise in noises}
    for trial, (obj, path) in enumerate(objects):
        for hand in hands:
            counts = counted[obj.name, hand]
            for noise in noises:
                result = reused_or_run(path, hand, noise, seed + trial, reuse)
                reused = " (same pick: reused)" if result.get("reused") else ""
                if save is not None:
                    save.mkdir(parents=True, exist_ok=True)
                    (save / f"{obj.name}_{hand}_{noise}.json").write_text(json.dumps(result))
                selection = (result.get("stage_seconds") or {}).get("pose_selection_wall")
                tally[noise][0] += bool(result["success"])
                tally[noise][1] += 1
                print(f"| {obj.name} | {hand} | {noise} | {'yes' if result['success'] else 'no'}"
                      f" | {result['failure_reason'] or '-'} | {counts} | "
                      f"{'-' if selection is None else f'{selection:.2f}'} | "
                      f"{result['bench_wall']:.0f}{reused} |",
                      flush=True)
    print("\n| noise | successes | Wilson 95 % |\n|---|---|---|")
    for noise, (wins, runs) in tally.items():
        low, high = wilson_interval(wins, runs)
        print(f"| {noise} | {wins} / {runs} | {100 * low:.0f}-{100 * high:.0f} % |")
    print(f"load average (1 min) after the handovers: {os.getloadavg()[0]:.2f}")


def selection_times() -> None:
    """The selection-time table (module docstring)."""
    print(f"load average (1 min) before: {os.getloadavg()[0]:.2f}")
    print("| object | candidates | in the set | Ipopt solves | selected | seconds (best of 3) |")
    print("|---|---|---|---|---|---|")
    for name in ("sugar_box", "chips_can"):
        model = load_object(name)
        X_H1O = object_pose_in_hand(model, HandConfig(), "left", "lateral")
        for source in ("paper", "synth"):
            engine = PoseSelectionEngine(model, "left", PoseSelectionConfig(candidates=source))
            runs = [engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
                    for _ in range(4)]
            last = runs[-1]
            picked = last.candidates[last.selected].name if last.selected >= 0 else "none"
            print(f"| {name} | {source} | {len(last.candidates)} | "
                  f"{sum(c.solved for c in last.candidates)} | {picked} | "
                  f"{min(r.seconds for r in runs[1:]):.3f} |")
    print(f"load average (1 min) after: {os.getloadavg()[0]:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", type=Path)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", nargs="*", default=None)
    parser.add_argument("--handover", action="store_true",
                        help="then run the full handover of each object (sequentially)")
    parser.add_argument("--first-hands", nargs="+", choices=("left", "right"),
                        default=["left", "right"])
    parser.add_argument("--noise", nargs="+", choices=tuple(SCENARIOS), default=["none"])
    parser.add_argument("--save", type=Path, default=None,
                        help="write each handover run's JSON into this directory")
    parser.add_argument("--reuse", type=Path, default=None,
                        help="a --save directory of another code base: a run picking the same "
                             "candidate there reuses its result")
    parser.add_argument("--runs-only", action="store_true",
                        help="skip the synthesis table (its candidate counts print as -)")
    parser.add_argument("--selection-times", action="store_true",
                        help="first print the pose selection's times (module docstring)")
    args = parser.parse_args()
    if args.selection_times:
        selection_times()
    paths = write_objects(args.out_dir, np.random.default_rng(args.seed))
    print(f"load average (1 min) before: {os.getloadavg()[0]:.2f}, cores: {os.cpu_count()}")
    print("| object | shape | extents (mm) | mass (g) | mesh | seeds per hand | candidates "
          "L / R | second synthesized / screened at the chosen first grasp: left first; right "
          "first | synthesis L + R (s) | first-grasp choice (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    handed = 0
    runnable: list[tuple[Everyday, Path]] = []
    counted: dict[tuple[str, str], str] = {}
    for obj, path in zip(OBJECTS, paths, strict=True):
        if args.only and obj.name not in args.only:
            continue
        model = load_object(path)
        extents = "x".join(f"{1000 * e:.0f}" for e in sorted(model.mesh.bounding_box_oriented
                                                             .primitive.extents))
        row = f"| {obj.name} | {obj.shape} | {extents} | {1000 * obj.mass:.0f} | " \
              f"{model.mesh_path.suffix[1:]} |"
        reason = cannot_hand_over(model)
        if reason:
            print(f"{row} - | - | cannot be handed over: {reason.split(': ', 1)[1]} | - | - |")
            continue
        if args.runs_only:
            runnable.append((obj, path))
            counted.update({(obj.name, first): "-" for first in ("left", "right")})
            continue
        start = time.perf_counter()
        result = {side: synthesize(model, side) for side in ("left", "right")}
        synthesis = time.perf_counter() - start
        sizes = [len(result[side].candidates.candidates) for side in ("left", "right")]
        start = time.perf_counter()
        clear = [candidate_counts(model, first) if all(sizes) else "-"
                 for first in ("left", "right")]
        counted.update({(obj.name, first): c for first, c in zip(("left", "right"), clear,
                                                                  strict=True)})
        choice = time.perf_counter() - start
        handed += all(sizes)
        if all(sizes):
            runnable.append((obj, path))
        print(f"{row} {result['left'].counts['seeds']} | {sizes[0]} / {sizes[1]} | "
              f"{'; '.join(clear)} | {synthesis:.1f} | {choice:.1f} |")
    print(f"\nobjects with grasps for both hands: {handed} of "
          f"{len(args.only) if args.only else len(OBJECTS)}")
    print(f"load average (1 min) after: {os.getloadavg()[0]:.2f}")
    if args.handover:
        handovers(runnable, args.first_hands, args.noise, args.seed, counted, args.save,
                  args.reuse)


if __name__ == "__main__":
    main()
