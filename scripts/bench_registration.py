"""How much of the camera-to-arm calibration error the hand registration removes.

For each object and seed: the station at home with the realistic calibration error only
(experiments/realistic.scenario.yaml's calibration_translation_std and
calibration_rotation_std, drawn from the seed), one acquisition and registration
(`registration_case`). With --gaze the head first turns as the handover's GAZE stage turns
it, to look at the object's nominal place in the first hand. The error is where the cloud
puts the first hand's origin, from the drawn X_CCb; the residual is that error minus the
registration's shift. Times are wall clock of register_cloud alone. Prints a markdown
table and writes it to out/bench_registration.md.

Run: .venv/bin/python scripts/bench_registration.py [--seeds 5] [--gaze] [--objects ...]
"""

import argparse
import os
import statistics
import time
from pathlib import Path

import numpy as np

from handover_drake.apps.cloud import registration_case
from handover_drake.experiments.campaign import REALISTIC_SCENARIO
from handover_drake.objects import registered_objects
from handover_drake.perception.registration import register_cloud
from handover_drake.scenario import NoiseConfig, load_scenario

TAIL = 0.005
"""m: a residual beyond this is counted (the localization's 5 mm ADD-S mark)."""


def one(name: str, seed: int, gaze: bool = False) -> tuple[float, float, float]:
    """Calibration error at the hand, residual after registration (m), registration wall (s)."""
    realistic = load_scenario(REALISTIC_SCENARIO).noise
    scenario = load_scenario(object=name, seed=seed)
    scenario.noise = NoiseConfig(
        calibration_translation_std=realistic.calibration_translation_std,
        calibration_rotation_std=realistic.calibration_rotation_std,
    )
    case = registration_case(scenario, gaze)
    start = time.perf_counter()
    registered = register_cloud(case.cloud, case.shapes, scenario.perception.registration)
    seconds = time.perf_counter() - start
    residual = float(np.linalg.norm(case.seen_at - registered.hand_shift))
    return float(np.linalg.norm(case.seen_at)), residual, seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--gaze", action="store_true",
                        help="turn the head to look at the object first, as GAZE does")
    parser.add_argument("--objects", nargs="+", default=registered_objects())
    parser.add_argument("--out", type=Path, default=Path("out/bench_registration.md"))
    args = parser.parse_args()
    head = "gazing at the object" if args.gaze else "at home"
    rows = [
        f"Hand registration, left hand at home, head {head}, realistic calibration error, "
        f"seeds 0-{args.seeds - 1}, {os.cpu_count()} cores "
        f"(load average {os.getloadavg()[0]:.1f})",
        "",
        "| object | error at the hand, median (max) (mm) | residual, median (max) (mm) | "
        f"residual > {1000 * TAIL:.0f} mm | median wall (s) |",
        "|---|---|---|---|---|",
    ]
    for name in args.objects:
        errors, residuals, walls = zip(
            *(one(name, seed, args.gaze) for seed in range(args.seeds)), strict=True)
        rows.append(
            f"| {name} | {1000 * statistics.median(errors):.1f} ({1000 * max(errors):.1f}) | "
            f"{1000 * statistics.median(residuals):.1f} ({1000 * max(residuals):.1f}) | "
            f"{sum(r > TAIL for r in residuals)} of {len(residuals)} | "
            f"{statistics.median(walls):.2f} |"
        )
        print(rows[-1], flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(rows) + "\n")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
