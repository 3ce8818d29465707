"""Wall time and real-time factor of a full handover per object (issue 7).

For each object (left to right, lateral grasp, seed 0): one `run_handover`,
timed from the first simulation step to the end of the check (build
excluded). Prints a markdown table and writes it to out/bench_handover.md.

Run: .venv/bin/python scripts/bench_handover.py [--objects sugar_box ...] [--first-hand left]
"""

import argparse
import os
from pathlib import Path

from handover_drake.grasp.gmm import DEFAULT_GMM, GraspGMM
from handover_drake.handover.pipeline import run_handover
from handover_drake.objects import registered_objects
from handover_drake.scenario import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=registered_objects())
    parser.add_argument("--first-hand", default="left", choices=["left", "right"])
    parser.add_argument("--out", type=Path, default=Path("out/bench_handover.md"))
    args = parser.parse_args()
    gmm = GraspGMM.load(DEFAULT_GMM)
    rows = [
        f"Full handover, {args.first_hand} hand first, lateral grasp, seed 0, "
        f"{os.cpu_count()} cores (load average {os.getloadavg()[0]:.1f} at start)",
        "",
        "| object | success | failure | simulated (s) | wall (s) | real-time factor | "
        "localization ADD-S (mm) | perception + localization + selection wall (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in args.objects:
        result = run_handover(load_scenario(object=name, first_hand=args.first_hand, seed=0),
                              gmm=gmm)
        compute = sum(v for k, v in result.stage_seconds.items() if k.endswith("_wall"))
        error = result.localization_error
        rows.append(
            f"| {result.object} | {'yes' if result.success else 'no'} | "
            f"{result.failure_reason or '-'} | "
            f"{result.simulated_seconds:.1f} | {result.wall_seconds:.1f} | "
            f"{result.real_time_factor:.2f} | "
            f"{'-' if error is None else f'{1000 * error:.1f}'} | {compute:.2f} |"
        )
        print(rows[-1], flush=True)
    table = "\n".join(rows) + "\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table)
    print(table)


if __name__ == "__main__":
    main()
