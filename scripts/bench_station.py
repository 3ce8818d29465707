"""Real-time factor of the station holding an object (issue 2).

For each object: build the station, close the first hand on the object with
the simple finger closing of `handover sim`, simulate DURATION seconds and
time the simulator's AdvanceTo (wall clock, build excluded), and the process's CPU time
of the whole call (build included), which other work on the machine does not inflate.
Prints a markdown table and writes it to out/bench_station.md.

Run: .venv/bin/python scripts/bench_station.py [--duration 5]
"""

import argparse
import os
import time
from pathlib import Path

from handover_drake.objects import registered_objects
from handover_drake.scenario import load_scenario
from handover_drake.station.sim import simulate_station


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--out", type=Path, default=Path("out/bench_station.md"))
    args = parser.parse_args()
    rows = [
        f"Station real-time factor, {args.duration:g} s simulated with the object held "
        f"(left hand, lateral grasp, 2 ms SAP, default contact model, {os.cpu_count()} cores)",
        "",
        "| object | wall (s) | real-time factor | CPU with build (s) | moved in hand (mm) | held |",
        "|---|---|---|---|---|---|",
    ]
    for name in registered_objects():
        cpu = time.process_time()
        result = simulate_station(load_scenario(object=name), args.duration)
        cpu = time.process_time() - cpu
        rows.append(
            f"| {name} | {result.wall_seconds:.2f} | {result.real_time_factor:.2f} | {cpu:.1f} | "
            f"{result.displacement_mm:.1f} | {'no' if result.fell else 'yes'} |"
        )
        print(rows[-1], flush=True)
    table = "\n".join(rows) + "\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table)
    print(table)


if __name__ == "__main__":
    main()
