"""Benchmark the hand filters of paper Sec. 3.2 on the simulated station.

For each of the five objects (left hand, lateral grasp, home posture) one
cloud is acquired; the colour filter (Eq. 2) and the kinematic filter then run
on that same cloud. Precision and recall of object points use the simulator's
label image; the reference is the object's points inside the coarse box.
"grey recall" is the recall on the object points whose own saturation is <= mu
(the grey bands). Time per cloud: median wall time of `filter_cloud` (coarse
box + hand filter; hand shapes already computed) over --repeats runs.

The second table injects a rigid kinematic error on the hand shapes (exact
translation / rotation, seeded directions) and reports precision and recall
of the kinematic filter, mean and worst over objects and seeds, per margin.

    .venv/bin/python scripts/bench_filters.py [--out bench.md]
"""

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

import numpy as np

from handover_drake.apps.cloud import CloudRun, run_cloud, score
from handover_drake.objects import registered_objects
from handover_drake.perception.cloud_filter import filter_cloud
from handover_drake.perception.color import saturation
from handover_drake.perception.filters import coarse_box_filter
from handover_drake.scenario import load_scenario

TRANSLATIONS_MM = (0, 2, 5, 10, 20)
ROTATIONS_DEG = (2, 5, 10)
MARGINS_MM = (5, 15)


def grey_recall(run: CloudRun, filtered, config) -> float:
    """Recall on the object points inside the coarse box with saturation <= mu."""
    box = config.coarse.box(run.first_hand)
    inside = run.raw.subset(coarse_box_filter(run.raw.points, box))
    grey = (run.labels[inside.indices] == run.object_label) & (
        saturation(inside.colors) <= config.saturation.mu
    )
    return float(np.isin(inside.indices[grey], filtered.indices).mean())


def method_rows(name: str, repeats: int) -> tuple[list[str], CloudRun]:
    scenario = load_scenario(object=name)
    scenario.perception.cloud_filter.method = "kinematic"
    run = run_cloud(scenario)
    rows = []
    for method in ("color", "kinematic"):
        config = dataclasses.replace(scenario.perception.cloud_filter, method=method)
        seconds = []
        for _ in range(repeats):
            start = time.perf_counter()
            filtered = filter_cloud(run.raw, config, run.first_hand, run.shapes)
            seconds.append(time.perf_counter() - start)
        scenario.perception.cloud_filter = config
        coarse, scores = score(run.raw, filtered, scenario, run.labels, run.object_label)
        rows.append(
            f"| {name} | {method} | {len(run.raw)} | {coarse} | {scores.object_reference} | "
            f"{scores.kept} | {scores.kept - scores.object_kept} | {scores.precision:.4f} | "
            f"{scores.recall:.4f} | {grey_recall(run, filtered, config):.3f} | "
            f"{1000 * statistics.median(seconds):.0f} |"
        )
    return rows, run


def sweep_rows(runs: list[CloudRun], seeds: int) -> list[str]:
    errors = [(t, 0) for t in TRANSLATIONS_MM] + [(0, r) for r in ROTATIONS_DEG]
    rows = []
    for translation_mm, rotation_deg in errors:
        cells = [f"| {translation_mm} | {rotation_deg} |"]
        for margin_mm in MARGINS_MM:
            precision, recall = [], []
            for run in runs:
                scenario = load_scenario(object=run.object)
                config = scenario.perception.cloud_filter
                config.method = "kinematic"
                config.kinematic.margin = margin_mm / 1000
                config.kinematic.error_translation = translation_mm / 1000
                config.kinematic.error_rotation = np.radians(rotation_deg)
                for seed in range(seeds):
                    config.kinematic.error_seed = seed
                    filtered = filter_cloud(run.raw, config, run.first_hand, run.shapes)
                    _, scores = score(run.raw, filtered, scenario, run.labels, run.object_label)
                    precision.append(scores.precision)
                    recall.append(scores.recall)
            cells.append(
                f" {np.mean(precision):.4f} ({np.min(precision):.4f}) | "
                f"{np.mean(recall):.4f} ({np.min(recall):.4f}) |"
            )
        rows.append("".join(cells))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="also write the markdown tables here")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per filter")
    parser.add_argument("--seeds", type=int, default=5, help="error directions per level")
    args = parser.parse_args()
    lines = [
        "| object | filter | raw | coarse | object in box | kept | non-object kept | "
        "precision | recall | grey recall | ms / cloud |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    runs = []
    for name in registered_objects():
        rows, run = method_rows(name, args.repeats)
        lines += rows
        runs.append(run)
    header = "| error (mm) | error (deg) |" + "".join(
        f" precision, margin {m} mm | recall, margin {m} mm |" for m in MARGINS_MM
    )
    lines += [
        "",
        f"Kinematic filter with an injected hand-pose error: mean (worst) over "
        f"{len(runs)} objects x {args.seeds} seeds.",
        "",
        header,
        "|---|---|" + "---|---|" * len(MARGINS_MM),
        *sweep_rows(runs, args.seeds),
    ]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out is not None:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
